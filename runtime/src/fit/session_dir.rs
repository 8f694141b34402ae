//! The session folder: what `talkinghead simulate` writes and `resynth --dir` and `correlate`
//! read. `manifest.tsv` (`utterance corpus text`, a header line first) lists the utterances;
//! per utterance `NAME.json` (phone labels), `NAME.markers.tsv` (QTM markers), `NAME.ema.tsv`
//! (coils), `NAME.truth.tsv` (the simulator's true parameters), `NAME.inner.tsv` (the true inner
//! lips) and `NAME.wav`, each but the labels optional when read; `simulation.json` (the
//! simulator's settings) where the session is simulated. Formats: `docs/recordings.md`.

use std::path::{Path, PathBuf};

use super::recording::{EmaRecording, MarkerRecording};
use super::session::Recording;
use super::simulate::{Simulated, Speaker, EMA_RATE, MARKER_RATE};
use crate::audio::{Audio, WavFormat};
use crate::error::{Error, Result};
use crate::phoneme::{read_file, ReadOptions};
use crate::track::Track;

/// A session's recordings with what a simulated session adds, one entry per utterance in each
/// list.
pub struct SessionFolder {
    /// The recordings.
    pub recs: Vec<Recording>,
    /// The simulator's true parameters per utterance, where a `U.truth.tsv` is there.
    pub truth: Vec<Option<Track>>,
    /// The true inner-lip points, where a `U.inner.tsv` is there (and markers are read).
    pub inner: Vec<Option<MarkerRecording>>,
    /// The audio, where a `U.wav` is there.
    pub audio: Vec<Option<PathBuf>>,
    /// The simulated marker noise (RMS, mm), from a simulated session's simulation.json.
    pub marker_noise: Option<f64>,
}

/// Reads the session folder `dir` (markers and inner lips only `with_markers`).
pub fn read(dir: &Path, with_markers: bool) -> Result<SessionFolder> {
    let mp = dir.join("manifest.tsv");
    let text = std::fs::read_to_string(&mp).map_err(|e| Error::io(&mp, e))?;
    let mut l = SessionFolder {
        recs: Vec::new(),
        truth: Vec::new(),
        inner: Vec::new(),
        audio: Vec::new(),
        marker_noise: None,
    };
    let sp = dir.join("simulation.json");
    if sp.exists() {
        let text = std::fs::read_to_string(&sp).map_err(|e| Error::io(&sp, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: sp.clone(),
            message: e.to_string(),
        })?;
        l.marker_noise = v["marker_noise_rms_mm"].as_f64();
    }
    for (li, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 2 {
            return Err(Error::Parse {
                path: mp.clone(),
                message: format!("line {}: expected utterance and corpus", li + 1),
            });
        }
        let base = dir.join(f[0]);
        let labels = read_file(&base.with_extension("json"), None, &ReadOptions::default())?;
        let ep = base.with_extension("ema.tsv");
        let kp = base.with_extension("markers.tsv");
        l.recs.push(Recording {
            name: f[0].to_string(),
            corpus: f[1].to_string(),
            markers: if with_markers && kp.exists() {
                Some(MarkerRecording::read(&kp)?)
            } else {
                None
            },
            ema: if ep.exists() {
                Some(EmaRecording::read(&ep)?)
            } else {
                None
            },
            labels,
        });
        let tp = base.with_extension("truth.tsv");
        l.truth.push(if tp.exists() {
            Some(Track::read(&tp)?)
        } else {
            None
        });
        let wav = base.with_extension("wav");
        l.audio.push(wav.exists().then_some(wav));
        let ip = base.with_extension("inner.tsv");
        l.inner.push(if ip.exists() && with_markers {
            Some(MarkerRecording::read(&ip)?)
        } else {
            None
        });
    }
    Ok(l)
}

/// Writes one simulated utterance `name` into `dir`: its audio, markers, coils, truth, inner
/// lips and labels.
pub fn write_utterance(dir: &Path, name: &str, audio: &Audio, sim: &Simulated) -> Result<()> {
    let base = dir.join(name);
    audio.write(&base.with_extension("wav"), WavFormat::Int16)?;
    sim.markers.write(&base.with_extension("markers.tsv"))?;
    sim.ema.write(&base.with_extension("ema.tsv"))?;
    sim.truth.write(&base.with_extension("truth.tsv"))?;
    sim.inner.write(&base.with_extension("inner.tsv"))?;
    let lp = base.with_extension("json");
    std::fs::write(&lp, crate::phoneme::json::to_json(&sim.labels))
        .map_err(|e| Error::io(&lp, e))?;
    Ok(())
}

/// The manifest's text of the utterances `(name, corpus, text)`.
pub fn manifest(utterances: &[(&str, &str, &str)]) -> String {
    let mut manifest = String::from("utterance\tcorpus\ttext\n");
    for (name, corpus, text) in utterances {
        manifest.push_str(&format!("{name}\t{corpus}\t{text}\n"));
    }
    manifest
}

/// Writes `dir/manifest.tsv` and `dir/simulation.json` (the simulator's settings: `seed`, the
/// speaker's, eSpeak NG's version).
pub fn write_index(
    dir: &Path,
    utterances: &[(&str, &str, &str)],
    speaker: &Speaker,
    seed: u64,
    espeak_ng: &str,
) -> Result<()> {
    let mp = dir.join("manifest.tsv");
    std::fs::write(&mp, manifest(utterances)).map_err(|e| Error::io(&mp, e))?;
    let sim = serde_json::json!({
        "format": "talkinghead-simulation",
        "version": 1,
        "seed": seed,
        "speaker_scale": speaker.scale,
        "warp": speaker.warp_amplitude,
        "head_motion": speaker.head_motion,
        "marker_noise_rms_mm": speaker.marker_noise,
        "coil_noise_rms_mm": speaker.coil_noise,
        "marker_rate_hz": MARKER_RATE,
        "ema_rate_hz": EMA_RATE,
        "espeak_ng": espeak_ng,
        "realistic": speaker.realism.as_ref().map(|r| serde_json::json!({
            "tongue_scale": r.tongue_scale,
            "jaw_pivot_move_up_forward_mm": [r.jaw_pivot_move.0, r.jaw_pivot_move.1],
            "coil_offsets_mm": r.coil_offsets.iter().map(|(n, d)| (n.clone(), serde_json::json!(d))).collect::<serde_json::Map<_, _>>(),
        })),
    });
    let sp = dir.join("simulation.json");
    std::fs::write(&sp, format!("{sim:#}\n")).map_err(|e| Error::io(&sp, e))?;
    Ok(())
}
