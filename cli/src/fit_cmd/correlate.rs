//! `talkinghead correlate`: the paper's Table 1 over a session folder.

use std::path::PathBuf;

use crate::stdout::out;
use clap::Args;
use talkinghead::analysis::{format_table, table_row};
use talkinghead::fit::{correlation_rows, session_dir, Session};
use talkinghead::{Model, Result};

/// Arguments of `correlate`.
#[derive(Args)]
pub struct CorrelateArgs {
    /// A session folder with manifest.tsv (utterance, corpus) and the recordings.
    #[arg(long)]
    dir: PathBuf,
}

/// Runs `correlate`.
pub fn correlate_cmd(a: CorrelateArgs) -> Result<()> {
    let loaded = session_dir::read(&a.dir, true)?;
    let model = Model::default_head();
    let session = Session::align(&model, &loaded.recs, None)?;
    let mut corpora: Vec<String> = Vec::new();
    for r in &loaded.recs {
        if !corpora.contains(&r.corpus) {
            corpora.push(r.corpus.clone());
        }
    }
    let mut all = (Vec::new(), Vec::new());
    let mut rows = Vec::new();
    let coils: Vec<String> = talkinghead::fit::CORRELATION_COILS
        .iter()
        .map(|s| s.to_string())
        .collect();
    for c in &corpora {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for r in loaded.recs.iter().filter(|r| &r.corpus == c) {
            let p = session.prepare(r)?;
            let (x, y) = correlation_rows(&p);
            xs.extend(x);
            ys.extend(y);
        }
        all.0.extend(xs.iter().cloned());
        all.1.extend(ys.iter().cloned());
        rows.push(table_row(c, &xs, &ys, &coils)?);
    }
    if corpora.len() > 1 {
        rows.push(table_row("all", &all.0, &all.1, &coils)?);
    }
    out!("{}", format_table(&rows));
    Ok(())
}
