//! Weights of every frame of an utterance, as a track (TSV columns named after the channels)
//! or a JSON file.

use std::path::Path;

use serde_json::json;

use super::{Solver, Standard};
use crate::error::{Error, Result};
use crate::head::Head;
use crate::measures::{MeasureSet, MEASURE_NAMES};
use crate::track::Track;

/// The frames `i / fps`, `i < frames`, of `head`: with `state`, the parameters (with the
/// layers) and the articulatory measures first; then the weights of each of `standards` (ARKit
/// and Oculus channels by their names, Azure as the column `azure_viseme`).
pub fn weight_track(
    head: &Head,
    standards: &[Standard],
    frames: u64,
    fps: f64,
    state: bool,
) -> Result<Track> {
    let model = head.model();
    let np = model.parameters.len();
    let mut names: Vec<String> = Vec::new();
    if state {
        names.extend(model.parameter_names().iter().map(|s| s.to_string()));
        names.extend(MEASURE_NAMES.iter().map(|s| s.to_string()));
    }
    for s in standards {
        names.extend(s.channels().iter().map(|c| c.to_string()));
    }
    let mut track = Track::new(names, fps, 0.0)?;
    let set = MeasureSet::new(model);
    let solver = Solver::new(model);
    let mut pose = model.rest_pose();
    let mut params = vec![0.0f32; np];
    let mut frame: Vec<f32> = Vec::with_capacity(track.names().len());
    let mut w = [0.0f32; 52];
    for i in 0..frames {
        let t = i as f64 / fps;
        head.params_at(t, &mut params)?;
        model.deform(&params, &mut pose);
        frame.clear();
        if state {
            frame.extend_from_slice(&params);
            frame.extend_from_slice(&set.measure(&pose).values());
        }
        let f = solver.features(&params, &pose);
        for s in standards {
            let n = s.channels().len();
            solver.weights_of(*s, &f, &params, &mut w[..n]);
            frame.extend_from_slice(&w[..n]);
        }
        track.push_frame(&frame)?;
    }
    Ok(track)
}

/// Writes `track` as JSON: `{"format": "talkinghead-weights", "version": 1, "fps", "start",
/// "channels": [names], "frames": [[values per channel], …]}`; `azure_viseme` values are
/// integers. Staged: nothing changes under `path` if writing fails.
pub fn write_json(track: &Track, fps: f64, path: &Path) -> Result<()> {
    let azure = track.column("azure_viseme");
    let frames: Vec<serde_json::Value> = (0..track.len())
        .map(|i| {
            let f = track.frame(i);
            serde_json::Value::Array(
                f.iter()
                    .enumerate()
                    .map(|(c, v)| {
                        if Some(c) == azure {
                            json!(*v as i64)
                        } else {
                            json!((*v * 1e5).round() / 1e5)
                        }
                    })
                    .collect(),
            )
        })
        .collect();
    let doc = json!({
        "format": "talkinghead-weights",
        "version": 1,
        "fps": fps,
        "start": track.start(),
        "channels": track.names(),
        "frames": frames,
    });
    let text = serde_json::to_string(&doc)
        .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    crate::pipeline::output::write_atomically(path, |p| {
        std::fs::write(p, text + "\n").map_err(|e| Error::io(p, e))
    })
}

/// Writes the weights to `path`: JSON for `.json`, else the TSV track format.
pub fn write_weights(track: &Track, fps: f64, path: &Path) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        write_json(track, fps, path)
    } else {
        track.write(path)
    }
}
