//! `talkinghead train`: fit a mapping to tracks and their labels, report held-out scores.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::train::{train, TrainOptions, Utterance};
use talkinghead::phoneme::Format;
use talkinghead::track::Track;
use talkinghead::{Error, Result};

use crate::params_cmd::{load_mapping, read_labels};
use crate::stdout::outln;

/// Arguments of `train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Folder of track files (.tsv, columns named after mapping parameters).
    #[arg(long)]
    tracks: PathBuf,
    /// Folder of label files with the tracks' file stems (.pho, .lab, .TextGrid, .marks, .json).
    #[arg(long)]
    labels: PathBuf,
    /// Output mapping (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Initial mapping, also the regularisation prior; the embedded default when omitted.
    #[arg(long)]
    initial: Option<PathBuf>,
    /// Hold out every N-th utterance (0: none).
    #[arg(long, default_value_t = 5)]
    holdout_every: usize,
    /// Regularisation weight towards the initial mapping (per unknown, in frames' squared error).
    #[arg(long, default_value_t = 0.1)]
    regularisation: f64,
    /// Levenberg–Marquardt iterations per parameter.
    #[arg(long, default_value_t = 40)]
    iterations: usize,
    /// Fit targets only (keep the initial dominance).
    #[arg(long)]
    targets_only: bool,
    /// Alphabet of the labels (auto, ipa, x-sampa, arpabet, espeak, mocha).
    #[arg(long)]
    symbols: Option<String>,
}

fn list(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    Ok(out)
}

/// Runs `train`.
pub fn run(a: TrainArgs) -> Result<()> {
    let initial = load_mapping(a.initial.as_ref())?;
    let labels = list(&a.labels)?;
    let mut data = Vec::new();
    for path in list(&a.tracks)? {
        if path.extension().and_then(|e| e.to_str()) != Some("tsv") {
            continue;
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let label = labels
            .iter()
            .find(|l| {
                l.file_stem().and_then(|s| s.to_str()) == Some(stem)
                    && Format::from_path(l).is_some()
            })
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: no label file `{stem}.*` in {}",
                    path.display(),
                    a.labels.display()
                ))
            })?;
        data.push(Utterance {
            name: stem.to_string(),
            timeline: read_labels(label, None, a.symbols.as_deref(), None)?,
            track: Track::read(&path)?,
        });
    }
    if data.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no .tsv tracks",
            a.tracks.display()
        )));
    }
    let opts = TrainOptions {
        holdout_every: a.holdout_every,
        regularisation: a.regularisation,
        iterations: a.iterations,
        fit_dominance: !a.targets_only,
    };
    let report = train(&initial, &data, &opts)?;
    std::fs::write(&a.out, report.mapping.to_json()).map_err(|e| Error::io(&a.out, e))?;
    outln!(
        "trained on {} utterances ({} frames), held out {}: {}",
        data.len() - report.held_out.len(),
        report.training_frames,
        report.held_out.len(),
        report.held_out.join(" ")
    );
    outln!(
        "{:<22} {:>10} {:>12} {:>14} {:>8}",
        "parameter",
        "RMSE",
        "correlation",
        "RMSE initial",
        "frames"
    );
    for s in &report.scores {
        outln!(
            "{:<22} {:>10.4} {:>12.4} {:>14.4} {:>8}",
            s.name,
            s.rmse,
            s.correlation,
            s.rmse_initial,
            s.frames
        );
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
