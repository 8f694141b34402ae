//! `talkinghead evaluate`: a mapping's prediction for utterances' phone labels against their
//! measured articulography (EMA coil TSV), per channel r, gain, RMSE and lag (see
//! `talkinghead::evaluate` and `docs/evaluate.md`).

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::Evaluator;
use talkinghead::evaluate::{evaluate, means, Options, UtteranceScore, CHANNELS};
use talkinghead::track::Track;
use talkinghead::{Error, Result};

use crate::model_cmd::load_model;
use crate::params_cmd::{load_mapping, note_fallbacks, set_lookahead, LabelArgs};
use crate::plot::{plot, Panel};

/// `println!` that ignores a closed standard output (`evaluate … | head`).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// Arguments of `evaluate`.
#[derive(Args)]
pub struct EvaluateArgs {
    /// EMA recording, in any format `resynth --ema` reads (coil TSV, EST Track, MOCHA ASCII,
    /// Carstens .pos, NDI Wave TSV, XRMB .txy; see docs/recordings.md); one per utterance, in
    /// the order of `--labels`.
    #[arg(long, required = true)]
    ema: Vec<PathBuf>,
    /// The EMA files' format (tsv, est, mocha, pos, wave, txy); from the extension and content
    /// when omitted.
    #[arg(long)]
    ema_format: Option<String>,
    /// Channel-to-coil map of the EMA files (`COIL=X:Y,…` or `COIL=SENSOR,…`; see
    /// docs/recordings.md); the format's default when omitted.
    #[arg(long, default_value = "")]
    channels: String,
    /// Phone labels of the utterance (.lab, .TextGrid, .pho, .json, .marks); one per `--ema`.
    #[arg(long, required = true)]
    labels: Vec<PathBuf>,
    #[command(flatten)]
    label_args: LabelArgs,
    /// Mapping file (JSON); the embedded default mapping when omitted.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// Model file; the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Truncate every segment's influence to this many milliseconds before its onset (the
    /// streaming look-ahead; replaces the mapping's `lookahead_s`), 0 to 2000.
    #[arg(long)]
    lookahead_ms: Option<f64>,
    /// Evaluation grid, samples a second.
    #[arg(long, default_value_t = 200.0)]
    rate_hz: f64,
    /// Largest lag searched either way, milliseconds.
    #[arg(long, default_value_t = 100.0)]
    max_lag_ms: f64,
    /// Write the scores (per utterance and channel, and the means) to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw measured (blue) against predicted after the linear fit (orange), with the phone
    /// labels, into this PNG; with several utterances, one file each (`NAME-2.png`, …).
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn utterance_name(path: &Path) -> String {
    let s = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    s.trim_end_matches(".tsv")
        .trim_end_matches(".ema")
        .to_string()
}

fn plot_path(base: &Path, i: usize, n: usize) -> PathBuf {
    if n == 1 || i == 0 {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map_or_else(|| "evaluate".into(), |s| s.to_string_lossy().into_owned());
    base.with_file_name(format!("{stem}-{}.png", i + 1))
}

/// Runs `evaluate`.
pub fn run(a: EvaluateArgs) -> Result<()> {
    if a.ema.len() != a.labels.len() {
        return Err(Error::Invalid(format!(
            "{} --ema files but {} --labels files: give one label file per recording",
            a.ema.len(),
            a.labels.len()
        )));
    }
    let options = Options {
        rate_hz: a.rate_hz,
        max_lag_s: a.max_lag_ms / 1000.0,
    };
    let mut mapping = load_mapping(a.mapping.as_ref())?;
    set_lookahead(&mut mapping, a.lookahead_ms)?;
    let model = load_model(a.model.as_ref())?;
    let base = Evaluator::new(&mapping, &model)?;
    let mut scores: Vec<UtteranceScore> = Vec::new();
    let mut json_utts = Vec::new();
    out!(
        "mapping: {} (look-ahead {:.0} ms)",
        a.mapping
            .as_ref()
            .map_or_else(|| "default".to_string(), |p| p.display().to_string()),
        base.lookahead() * 1000.0
    );
    let ema_options = talkinghead::fit::EmaOptions {
        format: match &a.ema_format {
            None => None,
            Some(f) => Some(talkinghead::fit::EmaFormat::from_name(f).ok_or_else(|| {
                talkinghead::Error::Invalid(format!(
                    "--ema-format {f}: unknown (tsv, est, mocha, pos, wave, txy)"
                ))
            })?),
        },
        channels: a.channels.clone(),
        ..Default::default()
    };
    let fixes = talkinghead::fit::LayoutFixes {
        units: true,
        axes: a.channels.trim().is_empty(),
    };
    for (i, (ema_path, lab_path)) in a.ema.iter().zip(&a.labels).enumerate() {
        let mut ema = talkinghead::fit::read_ema(ema_path, &ema_options)?;
        let name = ema_path.display().to_string();
        for n in talkinghead::fit::check_layout(&name, &mut ema, &model, fixes) {
            eprintln!("talkinghead: warning: {n}");
        }
        let timeline = a.label_args.read(lab_path)?;
        let ev = base.clone().with_timeline(&timeline);
        note_fallbacks(ev.fallbacks());
        let name = utterance_name(ema_path);
        let score = evaluate(&name, &model, &ev, &timeline, &ema, &options)?;
        out!("\n{name}: speech {:.3}-{:.3} s", score.span.0, score.span.1);
        out!(
            "{:<26} {:>7} {:>7} {:>9} {:>8} {:>8} {:>7}",
            "channel",
            "r",
            "gain",
            "offset mm",
            "RMSE mm",
            "lag ms",
            "r@lag"
        );
        for (k, c) in score.channels.iter().enumerate() {
            match c {
                Some(c) => out!(
                    "{:<26} {:>7.3} {:>7.3} {:>9.2} {:>8.2} {:>+8.1} {:>7.3}",
                    c.channel,
                    c.r,
                    c.gain,
                    c.offset_mm,
                    c.rmse_mm,
                    c.lag_s * 1000.0,
                    c.r_at_lag
                ),
                None => out!("{:<26} (no coils, or a constant side)", CHANNELS[k]),
            }
        }
        if let Some(p) = &a.plot {
            let png = plot_path(p, i, a.ema.len());
            draw(&score, &timeline, &options, &png)?;
            eprintln!("wrote {}", png.display());
        }
        json_utts.push(serde_json::json!({
            "name": name,
            "ema": ema_path.display().to_string(),
            "labels": lab_path.display().to_string(),
            "span_s": [score.span.0, score.span.1],
            "channels": score.channels.iter().flatten().collect::<Vec<_>>(),
        }));
        scores.push(score);
    }
    let m = means(&scores);
    if scores.len() > 1 {
        out!("\nmeans over {} utterances", scores.len());
        out!(
            "{:<26} {:>4} {:>7} {:>7} {:>8} {:>8} {:>9}",
            "channel",
            "n",
            "r",
            "gain",
            "RMSE mm",
            "lag ms",
            "|lag| ms"
        );
        for c in &m {
            out!(
                "{:<26} {:>4} {:>7.3} {:>7.3} {:>8.2} {:>+8.1} {:>9.1}",
                c.channel,
                c.utterances,
                c.r,
                c.gain,
                c.rmse_mm,
                c.lag_s * 1000.0,
                c.abs_lag_s * 1000.0
            );
        }
    }
    if let Some(p) = &a.json {
        let v = serde_json::json!({
            "mapping": a.mapping.as_ref().map(|p| p.display().to_string()),
            "lookahead_s": base.lookahead(),
            "rate_hz": options.rate_hz,
            "max_lag_s": options.max_lag_s,
            "utterances": json_utts,
            "means": m,
        });
        let text = serde_json::to_string_pretty(&v)
            .map_err(|e| Error::Invalid(format!("{}: {e}", p.display())))?;
        std::fs::write(p, text).map_err(|e| Error::io(p, e))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Measured and fitted-predicted curves, one panel a channel.
fn draw(
    score: &UtteranceScore,
    timeline: &talkinghead::Timeline,
    options: &Options,
    png: &Path,
) -> Result<()> {
    let mut names = Vec::new();
    let mut kept = Vec::new();
    for (k, c) in score.channels.iter().enumerate() {
        if let Some(c) = c {
            names.push(format!("{} r {:.2}", CHANNELS[k], c.r));
            names.push(format!("{} fitted", CHANNELS[k]));
            kept.push((k, *c));
        }
    }
    if kept.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no channel to plot",
            png.display()
        )));
    }
    let mut track = Track::new(names, options.rate_hz, score.span.0)?;
    let mut frame = vec![0.0f32; kept.len() * 2];
    for i in 0..score.times.len() {
        for (j, (k, c)) in kept.iter().enumerate() {
            frame[2 * j] = score.measured[*k][i] as f32;
            frame[2 * j + 1] = (c.offset_mm + c.gain * score.predicted[*k][i]) as f32;
        }
        track.push_frame(&frame)?;
    }
    let panels: Vec<Panel> = (0..kept.len())
        .map(|j| {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for i in 0..track.len() {
                for v in &track.frame(i)[2 * j..2 * j + 2] {
                    if v.is_finite() {
                        lo = lo.min(*v);
                        hi = hi.max(*v);
                    }
                }
            }
            if !lo.is_finite() {
                (lo, hi) = (0.0, 1.0);
            }
            Panel {
                column: 2 * j,
                lo,
                hi: hi.max(lo + 0.5),
                overlay: Some(2 * j + 1),
            }
        })
        .collect();
    plot(&track, timeline, &panels, png)
}
