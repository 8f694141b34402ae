//! Behaviour generators: what makes a face alive over speech or alone — blinks
//! ([`blink`]), gaze with saccades and aversion ([`gaze`]), idle head sway, nods and brow
//! raises ([`motion`]), and moods ([`mood`]) — read from the speech's [`cues`].
//!
//! A [`Behaviour`] is a layer of a head (applied after the source's blend, before the user's
//! layers and the source's constraints; see [`crate::pipeline::Stack::params_with`]). Its
//! value at `t` is a pure function of the seed, the settings, the mood and gaze timelines
//! and the cues known up to `t` plus the look-ahead: frames may be evaluated in any order and
//! in parallel, and the same seed gives the same frames. Events are planned in fixed chunks
//! of time, each from its own hash of `(seed, chunk)` ([`rng`]), so that no state is carried
//! from frame to frame.
//!
//! Parameters are addressed by name; a model that lacks some (an imported head) is driven
//! where it can be, and [`Behaviour::missing`] lists the rest. See docs/behaviour.md for the
//! statistics and their sources.

pub mod blink;
pub mod cues;
pub mod events;
pub mod gaze;
pub mod mood;
pub mod motion;
pub mod rng;
pub mod stats;

pub use cues::{Cue, CueKind, Cues};
pub use events::read_events;
pub use gaze::GazeTarget;
pub use mood::{Mood, MoodTarget, Moods, PRESETS};

use crate::error::{Error, Result};
use crate::model::Model;

/// Which generators run, and the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Settings {
    /// Seed of every random draw.
    pub seed: u64,
    /// Blinks.
    pub blink: bool,
    /// Gaze: fixation on the target, saccades, aversion (off: the eyes are left alone).
    pub gaze: bool,
    /// Idle sway, nods and tilts.
    pub head_motion: bool,
    /// Brow raises on accents and questions.
    pub brows: bool,
}

impl Settings {
    /// Every generator off (moods and a set gaze target only), seed 0.
    pub const NONE: Settings = Settings {
        seed: 0,
        blink: false,
        gaze: false,
        head_motion: false,
        brows: false,
    };
}

impl Default for Settings {
    /// Every generator on, seed 0.
    fn default() -> Settings {
        Settings {
            seed: 0,
            blink: true,
            gaze: true,
            head_motion: true,
            brows: true,
        }
    }
}

/// Indices of the expression parameters the generators drive (None where the model lacks
/// one).
#[derive(Debug, Clone, Copy, Default)]
struct Channels {
    blink: [Option<usize>; 2],
    eye: [Option<usize>; 3],
    head: [Option<usize>; 3],
    brow: [Option<usize>; 2],
}

/// Degrees per unit of `eye_yaw`, `eye_pitch`, `head_yaw`, `head_pitch`, `head_roll`.
const EYE_DEG: [f64; 2] = [30.0, 25.0];
const HEAD_DEG: [f64; 3] = [30.0, 20.0, 15.0];

/// A gaze change: from `t` seconds the eyes go to `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct GazeChange {
    t: f64,
    target: GazeTarget,
}

/// Most gaze changes kept.
const MAX_GAZE_CHANGES: usize = 4096;

/// The behaviour layer of a head: generators, moods and the gaze target.
#[derive(Debug, Clone)]
pub struct Behaviour {
    settings: Settings,
    ch: Channels,
    /// Valid interval of each parameter (for clamping what the layer touches).
    limits: Vec<(f32, f32)>,
    moods: Moods,
    gaze: Vec<GazeChange>,
    camera: [f64; 3],
    missing: Vec<String>,
}

impl Behaviour {
    /// A behaviour layer for `model` with `settings`; looking at the camera, no mood.
    pub fn new(model: &Model, settings: Settings) -> Behaviour {
        let idx = |n: &str| model.parameters.iter().position(|p| p.name == n);
        let ch = Channels {
            blink: [idx("eye_blink_left"), idx("eye_blink_right")],
            eye: [idx("eye_yaw"), idx("eye_pitch"), idx("eye_vergence")],
            head: [idx("head_yaw"), idx("head_pitch"), idx("head_roll")],
            brow: [idx("brow_inner_raise"), idx("brow_outer_raise")],
        };
        let missing = crate::model::EXPRESSION_PARAMETERS
            .iter()
            .filter(|n| idx(n).is_none())
            .map(|n| n.to_string())
            .collect();
        Behaviour {
            settings,
            ch,
            limits: model.parameters.iter().map(|p| (p.min, p.max)).collect(),
            moods: Moods::default(),
            gaze: Vec::new(),
            camera: gaze::CAMERA_MM,
            missing,
        }
    }

    /// The settings.
    pub fn settings(&self) -> Settings {
        self.settings
    }

    /// Changes the settings (seed, generators).
    pub fn set_settings(&mut self, settings: Settings) {
        self.settings = settings;
    }

    /// Expression parameters the model lacks (the generators skip them).
    pub fn missing(&self) -> &[String] {
        &self.missing
    }

    /// Sets `mood` at `intensity` in [0, 1] from `t` seconds, fading in over `fade` seconds
    /// (changes in time order). Returns the mood's parameters the model lacks (skipped).
    pub fn set_mood(
        &mut self,
        model: &Model,
        mood: &Mood,
        intensity: f32,
        t: f64,
        fade: f64,
    ) -> Result<Vec<String>> {
        let target = mood.target(model, intensity)?;
        let missing = target.missing.clone();
        self.moods.set(target, t, fade)?;
        Ok(missing)
    }

    /// The eyes go to `target` from `t` seconds (changes in time order).
    pub fn set_gaze(&mut self, target: GazeTarget, t: f64) -> Result<()> {
        if !t.is_finite() {
            return Err(Error::Invalid(format!(
                "gaze change at {t} s: not a finite time"
            )));
        }
        if let Some(last) = self.gaze.last() {
            if t < last.t {
                return Err(Error::Invalid(format!(
                    "gaze change at {t} s is before the previous one at {} s",
                    last.t
                )));
            }
        }
        if self.gaze.len() >= MAX_GAZE_CHANGES {
            self.gaze.remove(0);
        }
        self.gaze.push(GazeChange { t, target });
        Ok(())
    }

    /// Where [`GazeTarget::Camera`] is, millimetres from the midpoint between the eyes.
    pub fn set_camera(&mut self, camera: [f64; 3]) -> Result<()> {
        if !camera.iter().all(|c| c.is_finite()) || camera[2] <= 0.0 {
            return Err(Error::Invalid(format!(
                "camera position {camera:?} mm must be finite and in front of the face (z > 0)"
            )));
        }
        self.camera = camera;
        Ok(())
    }

    /// The gaze direction and distance at `t`: (yaw°, pitch°, mm), moving between targets
    /// along the main sequence.
    fn target_at(&self, t: f64) -> (f64, f64, f64) {
        let j = self.gaze.partition_point(|g| g.t <= t);
        let dir = |g: Option<&GazeChange>| {
            g.map_or(GazeTarget::Camera, |g| g.target)
                .direction(self.camera)
        };
        let to = dir(j.checked_sub(1).and_then(|i| self.gaze.get(i)));
        if j == 0 {
            return to;
        }
        let from = dir(j.checked_sub(2).and_then(|i| self.gaze.get(i)));
        let amp = (to.0 - from.0).hypot(to.1 - from.1);
        let x = ((t - self.gaze[j - 1].t) / gaze::saccade_duration(amp)).clamp(0.0, 1.0);
        let s = x * x * (3.0 - 2.0 * x);
        (
            from.0 + (to.0 - from.0) * s,
            from.1 + (to.1 - from.1) * s,
            from.2 + (to.2 - from.2) * s,
        )
    }

    /// Adds the behaviour at `t` to `out` (model order), reading the speech's `cues`.
    pub fn apply(&self, t: f64, cues: &Cues, out: &mut [f32]) {
        let seed = self.settings.seed;
        let add = |out: &mut [f32], i: Option<usize>, v: f64| {
            if let Some(y) = i.and_then(|i| out.get_mut(i)) {
                *y += v as f32;
            }
        };
        self.moods.apply(t, out);
        if self.settings.head_motion {
            let s = motion::sway(seed, t);
            let n = motion::nods(seed, t, cues);
            let deg = [s[0], s[1] + n[0], s[2] + n[1]];
            for k in 0..3 {
                add(out, self.ch.head[k], deg[k] / HEAD_DEG[k]);
            }
        }
        if self.settings.brows {
            let b = motion::brows(seed, t, cues);
            add(out, self.ch.brow[0], b);
            add(out, self.ch.brow[1], b * 0.8);
        }
        let mut av = Vec::new();
        if self.settings.gaze {
            gaze::aversions(seed, t, cues, &mut av);
        }
        if self.settings.blink {
            let starts: Vec<f64> = av.iter().map(|a| a.start).collect();
            let mut scratch = Vec::new();
            let lid = blink::lid(seed, t, cues, &starts, &mut scratch);
            add(out, self.ch.blink[0], lid);
            add(out, self.ch.blink[1], lid);
        }
        // A gaze target set by the caller is held even with the generator off (then without
        // saccades or aversion).
        if self.settings.gaze || !self.gaze.is_empty() {
            let (yaw, pitch, dist) = self.target_at(t);
            let o = if self.settings.gaze {
                gaze::offset(seed, t, &av)
            } else {
                [0.0; 2]
            };
            // The eyes hold the target against the head's rotation (the vestibulo-ocular
            // reflex): the head's angles so far are subtracted.
            let head = |k: usize| {
                self.ch.head[k]
                    .and_then(|i| out.get(i))
                    .map_or(0.0, |&v| f64::from(v) * HEAD_DEG[k])
            };
            let eye_yaw = (yaw + o[0] - head(0)) / EYE_DEG[0];
            let eye_pitch = (pitch + o[1] - head(1)) / EYE_DEG[1];
            add(out, self.ch.eye[0], eye_yaw);
            add(out, self.ch.eye[1], eye_pitch);
            add(out, self.ch.eye[2], 100.0 / dist);
        }
        // Keep what the layer drives inside the parameters' valid intervals.
        let ch = &self.ch;
        let driven = ch
            .blink
            .iter()
            .chain(&ch.eye)
            .chain(&ch.head)
            .chain(&ch.brow)
            .flatten()
            .copied()
            .chain(self.moods.touched.iter().copied());
        for i in driven {
            if let (Some(y), Some(&(lo, hi))) = (out.get_mut(i), self.limits.get(i)) {
                *y = y.clamp(lo, hi);
            }
        }
    }
}

#[cfg(test)]
mod tests;
