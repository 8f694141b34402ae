//! Moods: named expression presets (values of expression parameters at full intensity),
//! the user's own from JSON, and a timeline of mood changes with intensity and fade.
//!
//! A mood file:
//!
//! ```json
//! { "format": "talkinghead-mood", "version": 1, "name": "smug",
//!   "params": { "smile": 0.4, "brow_outer_raise": 0.2, "head_roll": 0.1 } }
//! ```
//!
//! Moods drive *expression* parameters only (the group `expression`): a mood never moves the
//! jaw, lips or tongue, so that speech keeps its articulation, and the mapping's constraints
//! (closure for /p b m/, contact for /f v/) are applied after every layer anyway.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::model::{Model, ParamGroup};

/// The `format` of a mood file.
pub const FORMAT: &str = "talkinghead-mood";
/// Most bytes of a mood file.
const MAX_BYTES: u64 = 1 << 20;
/// Most mood changes a timeline holds (older ones are folded by [`Moods::advance`]).
pub const MAX_CHANGES: usize = 4096;

/// A mood: a name and expression values at full intensity.
#[derive(Debug, Clone, PartialEq)]
pub struct Mood {
    /// Name.
    pub name: String,
    /// `(parameter, value)` pairs, added to the neutral values at full intensity.
    pub params: Vec<(String, f32)>,
}

/// The built-in moods' names.
pub const PRESETS: [&str; 6] = ["neutral", "happy", "sad", "angry", "surprised", "thinking"];

impl Mood {
    /// A built-in mood by name (see [`PRESETS`]).
    pub fn preset(name: &str) -> Option<Mood> {
        let p: &[(&str, f32)] = match name {
            "neutral" => &[],
            "happy" => &[
                ("smile", 0.8),
                ("cheek_raise", 0.5),
                ("brow_inner_raise", 0.1),
                ("head_pitch", 0.05),
            ],
            "sad" => &[
                ("frown", 0.6),
                ("brow_inner_raise", 0.6),
                ("brow_lower", 0.2),
                ("head_pitch", -0.15),
                ("eye_pitch", -0.15),
            ],
            "angry" => &[
                ("brow_lower", 0.8),
                ("frown", 0.3),
                ("nose_wrinkle", 0.3),
                ("head_pitch", -0.05),
            ],
            "surprised" => &[
                ("brow_inner_raise", 0.9),
                ("brow_outer_raise", 0.9),
                ("head_pitch", 0.05),
            ],
            "thinking" => &[
                ("brow_lower", 0.3),
                ("brow_inner_raise", 0.2),
                ("eye_pitch", 0.3),
                ("eye_yaw", 0.25),
                ("head_roll", 0.1),
                ("frown", 0.1),
            ],
            _ => return None,
        };
        Some(Mood {
            name: name.to_string(),
            params: p.iter().map(|&(n, v)| (n.to_string(), v)).collect(),
        })
    }

    /// A preset by name or a mood file (`.json`) by path.
    pub fn named_or_file(s: &str) -> Result<Mood> {
        if let Some(m) = Mood::preset(s) {
            return Ok(m);
        }
        if s.ends_with(".json") {
            return Mood::read(Path::new(s));
        }
        Err(Error::Invalid(format!(
            "mood `{s}`: use one of {} or a mood file NAME.json",
            PRESETS.join(", ")
        )))
    }

    /// Reads a mood file.
    pub fn read(path: &Path) -> Result<Mood> {
        let text = crate::json_file::read_small(path, MAX_BYTES, "a mood file")?;
        Mood::from_json(path, &text)
    }

    /// Parses a mood file's text (`name` names it in errors).
    pub fn from_json(name: &Path, text: &str) -> Result<Mood> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            format: String,
            version: u32,
            name: String,
            params: BTreeMap<String, f32>,
        }
        let f: File = crate::json_file::parse(name, text)?;
        crate::json_file::check_format(name, &f.format, f.version, FORMAT)?;
        for (k, v) in &f.params {
            if !v.is_finite() || v.abs() > 1.0 {
                return Err(Error::parse(
                    name,
                    format!("`{k}` = {v}: mood values lie in [-1, 1]"),
                ));
            }
        }
        Ok(Mood {
            name: f.name,
            params: f.params.into_iter().collect(),
        })
    }
}

/// A mood change: from `t` seconds, over `fade` seconds, to `mood` at `intensity`.
#[derive(Debug, Clone)]
struct Change {
    t: f64,
    fade: f64,
    /// Dense values over the model's parameters (0 where the mood is silent), times the
    /// intensity, minus the previous change's: what this change adds once faded in.
    delta: Vec<f32>,
}

/// The mood timeline of a head: the sum of its changes' crossfades.
#[derive(Debug, Clone, Default)]
pub struct Moods {
    changes: Vec<Change>,
    /// The dense target of the latest change.
    current: Vec<f32>,
    /// Expression parameters the model has (index), for clamping.
    pub(super) touched: Vec<usize>,
}

/// A mood made dense over a model's parameters (see [`Mood::target`]).
#[derive(Debug, Clone)]
pub struct MoodTarget {
    /// The mood's name, for messages.
    name: String,
    /// Values over the model's parameters, times the intensity (0 where the mood is silent).
    values: Vec<f32>,
    /// The indices of the expression parameters the mood sets.
    touched: Vec<usize>,
    /// The mood's parameters the model lacks (skipped).
    pub missing: Vec<String>,
}

impl Mood {
    /// This mood at `intensity` (in [0, 1]) over `model`'s parameters. Parameters the model
    /// lacks are skipped (listed in [`MoodTarget::missing`]); one that is not an expression
    /// parameter is an error (moods leave the articulation to the speech).
    pub fn target(&self, model: &Model, intensity: f32) -> Result<MoodTarget> {
        if !(0.0..=1.0).contains(&intensity) {
            return Err(Error::Invalid(format!(
                "mood `{}` intensity {intensity} must lie in [0, 1]",
                self.name
            )));
        }
        let mut values = vec![0.0f32; model.parameters.len()];
        let mut touched = Vec::new();
        let mut missing = Vec::new();
        for (name, v) in &self.params {
            match model.parameters.iter().position(|p| &p.name == name) {
                Some(i) if model.parameters[i].group == ParamGroup::Expression => {
                    values[i] = v * intensity;
                    touched.push(i);
                }
                Some(_) => {
                    return Err(Error::Invalid(format!(
                        "mood `{}`: `{name}` is not an expression parameter (moods leave the \
                         articulation to the speech)",
                        self.name
                    )))
                }
                None => missing.push(name.clone()),
            }
        }
        Ok(MoodTarget {
            name: self.name.clone(),
            values,
            touched,
            missing,
        })
    }
}

impl Moods {
    /// Crossfades to `target` from `t` seconds over `fade` seconds. Changes come in time
    /// order.
    pub fn set(&mut self, target: MoodTarget, t: f64, fade: f64) -> Result<()> {
        if !(t.is_finite() && fade.is_finite() && fade >= 0.0) {
            return Err(Error::Invalid(format!(
                "mood `{}` at {t} s with fade {fade} s: the time must be finite and the fade >= 0",
                target.name
            )));
        }
        if let Some(last) = self.changes.last() {
            if t < last.t {
                return Err(Error::Invalid(format!(
                    "mood `{}` at {t} s is before the previous change at {} s",
                    target.name, last.t
                )));
            }
        }
        let n = target.values.len();
        self.current.resize(n, 0.0);
        for i in target.touched {
            if !self.touched.contains(&i) {
                self.touched.push(i);
            }
        }
        let delta = target
            .values
            .iter()
            .zip(&self.current)
            .map(|(a, b)| a - b)
            .collect();
        if self.changes.len() >= MAX_CHANGES {
            // Fold the oldest change into the next one (it has long faded in).
            let first = self.changes.remove(0);
            if let Some(next) = self.changes.first_mut() {
                for (d, f) in next.delta.iter_mut().zip(&first.delta) {
                    *d += f;
                }
            }
        }
        self.changes.push(Change { t, fade, delta });
        self.current = target.values;
        Ok(())
    }

    /// Adds the moods' values at `t` to `out`.
    pub fn apply(&self, t: f64, out: &mut [f32]) {
        for c in &self.changes {
            if t < c.t {
                break;
            }
            let w = if c.fade > 0.0 {
                ((t - c.t) / c.fade).min(1.0) as f32
            } else {
                1.0
            };
            for (y, d) in out.iter_mut().zip(&c.delta) {
                *y += w * d;
            }
        }
    }

    /// Whether no mood was ever set.
    pub fn is_empty(&self) -> bool {
        self.changes.is_empty()
    }
}
