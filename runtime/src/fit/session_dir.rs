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
        "warp_shape": { "weights": speaker.warp_shape.0, "shift_mm": speaker.warp_shape.1 },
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
            "coil_sites_rest_mm": speaker.coil_rest_sites().into_iter().map(|(n, p)| (n, serde_json::json!([p.x, p.y, p.z]))).collect::<serde_json::Map<_, _>>(),
            "coil_sites_model_mm": speaker.coil_model_sites().into_iter().map(|(n, p)| (n, serde_json::json!([p.x, p.y, p.z]))).collect::<serde_json::Map<_, _>>(),
        })),
    });
    let sp = dir.join("simulation.json");
    std::fs::write(&sp, format!("{sim:#}\n")).map_err(|e| Error::io(&sp, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phoneme::{Segment, Timeline};
    use glam::DVec3;

    /// A folder written here (manifest, labels, coils, simulation.json) reads back; what an
    /// utterance lacks is `None`, and a bad manifest line is an error naming the line.
    #[test]
    fn a_session_folder_reads_back() {
        let dir = std::env::temp_dir().join(format!("th-session-dir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let labels = Timeline::from_segments([
            Segment::new("_", 0.0, 0.2),
            Segment::new("a", 0.2, 0.4),
            Segment::new("_", 0.4, 0.6),
        ])
        .unwrap();
        std::fs::write(dir.join("u1.json"), crate::phoneme::json::to_json(&labels)).unwrap();
        let ema = EmaRecording {
            names: vec!["tongue_tip".into()],
            times: vec![0.0, 0.005, 0.01],
            coils: vec![vec![Some(DVec3::new(1.0, 2.0, 0.0)); 3]],
            has_z: false,
        };
        ema.write(&dir.join("u1.ema.tsv")).unwrap();
        std::fs::write(dir.join("manifest.tsv"), manifest(&[("u1", "vcv", "a")])).unwrap();
        std::fs::write(
            dir.join("simulation.json"),
            "{\"marker_noise_rms_mm\": 0.25}\n",
        )
        .unwrap();
        let s = read(&dir, true).unwrap();
        assert_eq!(s.recs.len(), 1);
        assert_eq!(
            (s.recs[0].name.as_str(), s.recs[0].corpus.as_str()),
            ("u1", "vcv")
        );
        assert!(s.recs[0].markers.is_none());
        assert_eq!(s.recs[0].ema.as_ref().map(|e| e.times.len()), Some(3));
        assert_eq!(s.recs[0].labels.segments().len(), 3);
        assert!(s.truth[0].is_none() && s.inner[0].is_none() && s.audio[0].is_none());
        assert_eq!(s.marker_noise, Some(0.25));
        std::fs::write(dir.join("manifest.tsv"), "utterance\tcorpus\ttext\nu1\n").unwrap();
        let e = read(&dir, true).err().unwrap().to_string();
        assert!(e.contains("manifest.tsv") && e.contains("line 2"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
