//! `talkinghead params`: phoneme labels → coarticulated parameter track (and measures, plot).

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::{Evaluator, Fallback, Mapping};
use talkinghead::measures::{MeasureSet, MEASURE_NAMES};
use talkinghead::phoneme::{Format, Labels, ReadOptions, SymbolSet, Timeline};
use talkinghead::track::Track;
use talkinghead::{Error, Model, Result};

use crate::model_cmd::load_model;
use crate::plot::{plot, Panel};

/// Arguments of `params`.
#[derive(Args)]
pub struct ParamsArgs {
    /// Label file: .pho, .lab, .TextGrid, .marks (Polly speech marks) or .json.
    #[arg(long)]
    phonemes: PathBuf,
    #[command(flatten)]
    labels: LabelArgs,
    /// Mapping file (JSON); the embedded default mapping when omitted.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// Model file; the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Frames a second.
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Add the articulatory measures (millimetres) of the deformed model to every frame.
    #[arg(long)]
    measures: bool,
    /// Output file: .tsv (track), .csv or .json.
    #[arg(long)]
    out: PathBuf,
    /// Output format when the extension does not say (tsv, csv, json).
    #[arg(long)]
    format: Option<String>,
    /// Also draw the curves with the phone boundaries and labels into this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the mapping used (JSON) to this file, e.g. to start editing the default.
    #[arg(long)]
    save_mapping: Option<PathBuf>,
    /// Truncate every segment's influence to this many milliseconds before its onset (the
    /// streaming look-ahead; replaces the mapping's `lookahead_s`), 0 to 2000.
    #[arg(long)]
    lookahead_ms: Option<f64>,
}

/// Applies `--lookahead-ms` to `mapping`.
pub fn set_lookahead(mapping: &mut Mapping, ms: Option<f64>) -> Result<()> {
    if let Some(ms) = ms {
        if !(ms.is_finite() && (0.0..=2000.0).contains(&ms)) {
            return Err(Error::Invalid(format!(
                "--lookahead-ms {ms} must lie in [0, 2000]"
            )));
        }
        mapping.lookahead_s = Some((ms / 1000.0) as f32);
    }
    Ok(())
}

/// Reads the mapping at `path`, or the embedded default.
pub fn load_mapping(path: Option<&PathBuf>) -> Result<Mapping> {
    match path {
        Some(p) => Mapping::read(p),
        None => Ok(Mapping::default_mapping()),
    }
}

/// How to read a label file: the options `params` and `render` share.
#[derive(Args)]
pub struct LabelArgs {
    /// Format of the label file when its extension does not say (pho, lab, textgrid, polly,
    /// json; the TTS vendors' timings: azure, oculus, words — docs/tts-timing.md).
    #[arg(long, alias = "timing-format")]
    label_format: Option<String>,
    /// Alphabet of the labels (auto, ipa, x-sampa, arpabet, espeak, mocha); the format's own by default.
    #[arg(long)]
    symbols: Option<String>,
    /// TextGrid tier to read (default: `phones` or the first interval tier).
    #[arg(long)]
    tier: Option<String>,
    /// eSpeak NG voice that phonemises word timestamps (`.words.json`; default en).
    #[arg(long)]
    words_voice: Option<String>,
}

impl LabelArgs {
    /// Whether `--label-format` was given (any file name is then a label file).
    pub fn has_format(&self) -> bool {
        self.label_format.is_some()
    }

    /// Reads the label file `path` with these options.
    pub fn read(&self, path: &Path) -> Result<Timeline> {
        self.read_with_words(path).map(|l| l.timeline)
    }

    /// [`LabelArgs::read`], with the words where the file has them (word timestamps).
    pub fn read_with_words(&self, path: &Path) -> Result<Labels> {
        read_labels_with(
            path,
            self.label_format.as_deref(),
            self.symbols.as_deref(),
            self.tier.as_deref(),
            self.words_voice.as_deref(),
        )
    }
}

/// Says on standard error which phones the mapping lacked and what stood in for them.
pub fn note_fallbacks(fallbacks: &[Fallback]) {
    for f in fallbacks {
        eprintln!(
            "talkinghead: note: `{}` is not in the mapping; using `{}`",
            f.symbol, f.used
        );
    }
}

/// Reads a label file with the command-line options.
pub fn read_labels(
    path: &Path,
    format: Option<&str>,
    symbols: Option<&str>,
    tier: Option<&str>,
) -> Result<Timeline> {
    read_labels_with(path, format, symbols, tier, None).map(|l| l.timeline)
}

/// [`read_labels`] with the voice that phonemises word timestamps, and the words.
fn read_labels_with(
    path: &Path,
    format: Option<&str>,
    symbols: Option<&str>,
    tier: Option<&str>,
    voice: Option<&str>,
) -> Result<Labels> {
    let format = match format {
        Some(f) => Some(
            Format::from_name(f)
                .ok_or_else(|| Error::Invalid(format!("unknown label format `{f}`")))?,
        ),
        None => None,
    };
    let symbols = match symbols {
        Some(s) => Some(
            SymbolSet::from_name(s)
                .ok_or_else(|| Error::Invalid(format!("unknown symbol set `{s}`")))?,
        ),
        None => None,
    };
    talkinghead::phoneme::read_labels(
        path,
        format,
        &ReadOptions {
            symbols,
            tier: tier.map(str::to_string),
            voice: voice.map(str::to_string),
        },
    )
}

/// Runs `params`.
pub fn run(a: ParamsArgs) -> Result<()> {
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 10_000.0) {
        return Err(Error::Invalid(format!(
            "--fps {} must lie in (0, 10000]",
            a.fps
        )));
    }
    let mut inputs = vec![a.phonemes.as_path()];
    inputs.extend(a.mapping.iter().chain(a.model.iter()).map(PathBuf::as_path));
    for out in [Some(&a.out), a.plot.as_ref(), a.save_mapping.as_ref()]
        .into_iter()
        .flatten()
    {
        talkinghead::pipeline::refuse_overwrite(out, &inputs)?;
    }
    let timeline = a.labels.read(&a.phonemes)?;
    let mut mapping = load_mapping(a.mapping.as_ref())?;
    set_lookahead(&mut mapping, a.lookahead_ms)?;
    if let Some(p) = &a.save_mapping {
        std::fs::write(p, mapping.to_json()).map_err(|e| Error::io(p, e))?;
    }
    let model = load_model(a.model.as_ref())?;
    let ev = Evaluator::new(&mapping, &model)?.with_timeline(&timeline);
    note_fallbacks(ev.fallbacks());
    for p in ev.unmapped() {
        eprintln!("talkinghead: note: the model has no parameter `{p}`; it is ignored");
    }
    let mut names: Vec<String> = model
        .parameter_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let np = names.len();
    if a.measures {
        names.extend(MEASURE_NAMES.iter().map(|s| s.to_string()));
    }
    let mut track = Track::new(names, a.fps, 0.0)?;
    let frames = (timeline.end() * a.fps + 1e-9).floor() as usize + 1;
    let set = MeasureSet::new(&model);
    let mut pose = model.rest_pose();
    let mut frame = vec![0.0f32; track.names().len()];
    for i in 0..frames {
        let t = i as f64 / a.fps;
        ev.eval(t, &mut frame[..np]);
        if a.measures {
            model.deform(&frame[..np], &mut pose);
            frame[np..].copy_from_slice(&set.measure(&pose).values());
        }
        track.push_frame(&frame)?;
    }
    track.write_as(&a.out, a.format.as_deref())?;
    eprintln!(
        "wrote {} ({} frames at {} fps, {} columns; look-ahead {:.3} s)",
        a.out.display(),
        track.len(),
        a.fps,
        track.names().len(),
        ev.lookahead()
    );
    if let Some(png) = &a.plot {
        let panels = panels(&track, &model, np);
        plot(&track, &timeline, &panels, png)?;
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}

/// One panel a column: parameters over their valid range, measures over their data range.
fn panels(track: &Track, model: &Model, np: usize) -> Vec<Panel> {
    (0..track.names().len())
        .map(|c| {
            if c < np {
                let p = &model.parameters[c];
                Panel {
                    column: c,
                    lo: p.min,
                    hi: p.max,
                    overlay: None,
                }
            } else {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for i in 0..track.len() {
                    let v = track.frame(i)[c];
                    if v.is_finite() {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
                if !lo.is_finite() {
                    (lo, hi) = (0.0, 1.0);
                }
                Panel {
                    column: c,
                    lo: lo.min(0.0),
                    hi: hi.max(lo + 1.0),
                    overlay: None,
                }
            }
        })
        .collect()
}
