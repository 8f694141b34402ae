//! Behaviour event files: a JSON timeline of mood and gaze changes for the CLI's
//! `--events FILE.json` (and any embedder).
//!
//! ```json
//! { "format": "talkinghead-events", "version": 1,
//!   "events": [
//!     { "t": 0.0, "mood": "happy", "intensity": 0.6, "fade": 0.5 },
//!     { "t": 1.5, "gaze": "away" },
//!     { "t": 2.5, "gaze": [120, -40, 500] },
//!     { "t": 3.0, "gaze": "camera", "mood": "smug.json" }
//!   ] }
//! ```
//!
//! `t` in seconds (events in time order); `mood` a preset or a mood file (a path relative to
//! the event file's folder), `intensity` in [0, 1] (default 1), `fade` seconds (default 0.3);
//! `gaze` `camera`, `away` or a point `[x, y, z]` in millimetres from the midpoint between the
//! eyes (head frame: x to the subject's left, y up, z forward).

use std::path::Path;

use serde::Deserialize;

use super::{Behaviour, GazeTarget, Mood};
use crate::error::{Error, Result};
use crate::model::Model;

/// The `format` of an event file.
pub const FORMAT: &str = "talkinghead-events";
/// Most bytes of an event file.
const MAX_BYTES: u64 = 16 << 20;
/// Default fade of a mood change, seconds.
pub const DEFAULT_FADE_S: f64 = 0.3;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    events: Vec<Event>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Gaze {
    Named(String),
    Point([f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Event {
    t: f64,
    #[serde(default)]
    mood: Option<String>,
    #[serde(default)]
    intensity: Option<f32>,
    #[serde(default)]
    fade: Option<f64>,
    #[serde(default)]
    gaze: Option<Gaze>,
}

/// Reads an event file and puts its changes on `behaviour` for `model`; returns notes on
/// mood parameters the model lacks.
pub fn read_events(path: &Path, model: &Model, behaviour: &mut Behaviour) -> Result<Vec<String>> {
    let text = crate::json_file::read_small(path, MAX_BYTES, "an event file")?;
    let dir = path.parent().unwrap_or(Path::new("."));
    events_from_json(path, &text, dir, model, behaviour)
}

/// Parses an event file's text (`name` in errors; mood files relative to `dir`).
pub fn events_from_json(
    name: &Path,
    text: &str,
    dir: &Path,
    model: &Model,
    behaviour: &mut Behaviour,
) -> Result<Vec<String>> {
    let file: File = crate::json_file::parse(name, text)?;
    crate::json_file::check_format(name, &file.format, file.version, FORMAT)?;
    let mut notes = Vec::new();
    for (i, e) in file.events.iter().enumerate() {
        let at = |m: String| Error::parse(name, format!("event {} (t = {} s): {m}", i + 1, e.t));
        if e.mood.is_none() && e.gaze.is_none() {
            return Err(at("an event needs `mood` or `gaze`".into()));
        }
        if e.mood.is_none() && (e.intensity.is_some() || e.fade.is_some()) {
            return Err(at("`intensity` and `fade` belong to a `mood`".into()));
        }
        if let Some(m) = &e.mood {
            let mood = match Mood::preset(m) {
                Some(p) => p,
                None if m.ends_with(".json") => {
                    Mood::read(&dir.join(m)).map_err(|x| at(x.to_string()))?
                }
                None => {
                    return Err(at(format!(
                        "mood `{m}`: use one of {} or a mood file NAME.json",
                        super::PRESETS.join(", ")
                    )))
                }
            };
            let missing = behaviour
                .set_mood(
                    model,
                    &mood,
                    e.intensity.unwrap_or(1.0),
                    e.t,
                    e.fade.unwrap_or(DEFAULT_FADE_S),
                )
                .map_err(|x| at(x.to_string()))?;
            notes.extend(
                missing
                    .into_iter()
                    .map(|p| format!("mood `{m}`: the model has no `{p}`")),
            );
        }
        if let Some(g) = &e.gaze {
            let target = match g {
                Gaze::Named(s) => GazeTarget::parse(s).map_err(at)?,
                Gaze::Point(p) => {
                    GazeTarget::parse(&format!("{},{},{}", p[0], p[1], p[2])).map_err(at)?
                }
            };
            behaviour
                .set_gaze(target, e.t)
                .map_err(|x| at(x.to_string()))?;
        }
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behaviour::{Cues, Settings};

    #[test]
    fn event_files_change_mood_and_gaze_and_bad_ones_say_where() {
        let model = Model::default_head();
        let gaze_only = Settings {
            gaze: true,
            ..Settings::NONE
        };
        let mut b = Behaviour::new(&model, gaze_only);
        let text = r#"{"format":"talkinghead-events","version":1,"events":[
            {"t":0.5,"mood":"happy","intensity":0.5,"fade":0.0},
            {"t":1.0,"gaze":[600,0,600]}]}"#;
        let notes =
            events_from_json(Path::new("e.json"), text, Path::new("."), &model, &mut b).unwrap();
        assert!(notes.is_empty());
        let smile = model.param_index("smile").unwrap();
        let yaw = model.param_index("eye_yaw").unwrap();
        let at = |t| {
            let mut y = model.neutral_values();
            b.apply(t, &Cues::new(), &mut y);
            y
        };
        assert_eq!(at(0.4)[smile], 0.0);
        assert!((at(0.6)[smile] - 0.4).abs() < 1e-6);
        assert!(at(0.9)[yaw].abs() < 0.3 && at(1.5)[yaw] == 1.0);
        for (bad, word) in [
            (
                r#"{"format":"talkinghead-events","version":1,"events":[{"t":1}]}"#,
                "event 1",
            ),
            (
                r#"{"format":"talkinghead-events","version":1,"events":[{"t":1,"mood":"grumpy"}]}"#,
                "grumpy",
            ),
            (
                r#"{"format":"talkinghead-events","version":1,"events":[{"t":1,"gaze":"up"}]}"#,
                "camera, away",
            ),
            (
                r#"{"format":"talkinghead-events","version":1,"events":[{"t":1,"gaze":"away","fade":1}]}"#,
                "belong",
            ),
            (
                r#"{"format":"talkinghead-events","version":1,"events":[{"t":2,"gaze":"away"},{"t":1,"gaze":"away"}]}"#,
                "event 2",
            ),
            (r#"{"format":"x","version":1,"events":[]}"#, "expected"),
            ("{\n\"format\": 2", "line 2"),
        ] {
            let mut b = Behaviour::new(&model, Settings::default());
            let e = events_from_json(Path::new("e.json"), bad, Path::new("."), &model, &mut b)
                .unwrap_err()
                .to_string();
            assert!(e.contains("e.json") && e.contains(word), "{e}");
        }
    }
}
