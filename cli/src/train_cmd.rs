//! `talkinghead train`: fit a mapping to tracks and their labels, report held-out scores.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::train::{train, TrainOptions, Utterance};
use talkinghead::phoneme::Format;
use talkinghead::track::Track;
use talkinghead::{Error, Result};

use crate::params_cmd::{load_mapping, LabelArgs};
use crate::stdout::outln;

/// Arguments of `train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Folder of track files (columns named after mapping parameters): what `resynth --out`
    /// writes (`NAME.track.tsv`, with its `report.json`) or `NAME.tsv` files.
    #[arg(long)]
    tracks: PathBuf,
    /// Folder of label files named after the tracks (`NAME.lab`, `.pho`, `.TextGrid`, `.marks`,
    /// `.json`, …).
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
    /// Hold out this utterance (its name: the track's file name without `.track.tsv`); repeat.
    #[arg(long)]
    hold_out: Vec<String>,
    /// Do not train these parameters (comma-separated): they keep the initial mapping's values.
    /// Those that `resynth` held (its `report.json` in the tracks folder) are added.
    #[arg(long, value_delimiter = ',')]
    hold: Vec<String>,
    /// Regularisation weight towards the initial mapping (per unknown, in frames' squared error).
    #[arg(long, default_value_t = 0.1)]
    regularisation: f64,
    /// Levenberg–Marquardt iterations per parameter.
    #[arg(long, default_value_t = 40)]
    iterations: usize,
    /// Fit targets only (keep the initial dominance).
    #[arg(long)]
    targets_only: bool,
    #[command(flatten)]
    label_args: LabelArgs,
}

/// Non-track tables that share a folder with tracks (`resynth` and `simulate` outputs).
const NOT_TRACKS: [&str; 4] = [".residual.tsv", ".ema.tsv", ".markers.tsv", ".inner.tsv"];

/// The tracks of `dir` with their utterance names: the `NAME.track.tsv` files (`resynth`) where
/// there are any, else the `NAME.truth.tsv` files (`simulate`), else every `NAME.tsv` that is not
/// one of [`NOT_TRACKS`].
fn tracks(dir: &Path) -> Result<Vec<(String, PathBuf)>> {
    let files = list(dir)?;
    let with = |suffix: &str| -> Vec<(String, PathBuf)> {
        files
            .iter()
            .filter_map(|p| {
                let n = p.file_name()?.to_str()?;
                if suffix == ".tsv" && NOT_TRACKS.iter().any(|s| n.ends_with(s)) {
                    return None;
                }
                let stem = n.strip_suffix(suffix)?;
                (!stem.is_empty()).then(|| (stem.to_string(), p.clone()))
            })
            .collect()
    };
    for suffix in [".track.tsv", ".truth.tsv"] {
        let found = with(suffix);
        if !found.is_empty() {
            return Ok(found);
        }
    }
    Ok(with(".tsv"))
}

/// The parameters `resynth` held, from `report.json` in the tracks folder (none without one).
fn resynth_held(dir: &Path) -> Result<Vec<String>> {
    let path = dir.join("report.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(Vec::new());
    };
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    if v["format"] != "talkinghead-resynthesis-report" {
        return Ok(Vec::new());
    }
    let Some(list) = v["frozen"].as_array() else {
        return Err(Error::Invalid(format!(
            "{}: no `frozen` list",
            path.display()
        )));
    };
    list.iter()
        .map(|f| {
            f["name"].as_str().map(str::to_string).ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: a `frozen` entry without a name",
                    path.display()
                ))
            })
        })
        .collect()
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
    let any_format = a.label_args.has_format();
    for (stem, path) in tracks(&a.tracks)? {
        let stem = stem.as_str();
        let label = labels
            .iter()
            .find(|l| {
                l.file_stem().and_then(|s| s.to_str()) == Some(stem)
                    && (any_format || Format::from_path(l).is_some())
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
            timeline: a.label_args.read(label)?,
            track: Track::read(&path)?,
        });
    }
    if data.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no tracks (NAME.track.tsv or NAME.tsv)",
            a.tracks.display()
        )));
    }
    let mut hold = a.hold.clone();
    // Only what the mapping has: a fit's report may list parameters of the model the mapping
    // does not drive.
    let mut by_resynth = resynth_held(&a.tracks)?;
    by_resynth.retain(|n| initial.parameters.iter().any(|p| p == n));
    for n in by_resynth.iter().cloned() {
        if !hold.contains(&n) {
            hold.push(n);
        }
    }
    let opts = TrainOptions {
        holdout_every: a.holdout_every,
        regularisation: a.regularisation,
        iterations: a.iterations,
        fit_dominance: !a.targets_only,
        held_out: a.hold_out.clone(),
        hold,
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
    for (n, why) in &report.held {
        let why = if by_resynth.contains(n) && !a.hold.contains(n) {
            "resynth held it (report.json)"
        } else {
            why
        };
        outln!("not trained (kept the initial mapping's values): {n}: {why}");
    }
    if report.in_sample {
        outln!("no utterance held out: the scores below are in-sample (the training utterances)");
    }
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
