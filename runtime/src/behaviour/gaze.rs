//! Gaze: fixation on a target (the camera by default) held against the head's motion (the
//! vestibulo-ocular reflex), small saccades about the target and micro-saccades within a
//! fixation, and gaze aversion at the start of a turn (Kendon 1967; Argyle & Cook 1976:
//! speakers look away as they begin an utterance and back towards its end). Saccades follow
//! the main sequence: duration 21 ms + 2.2 ms per degree (Bahill, Clark & Stark 1975).

use super::cues::{CueKind, Cues};
use super::rng::{time_key, Rng};

/// Length of a planning chunk, seconds.
const CHUNK_S: f64 = 20.0;
/// Median interval between small saccades (a fixation), seconds.
pub const SACCADE_INTERVAL_S: f64 = 0.8;
/// Mean radius of a small saccade's landing point about the target, degrees (capped at
/// [`SACCADE_MAX_DEG`]).
pub const SACCADE_RADIUS_DEG: f64 = 1.5;
/// Largest landing radius about the target, degrees.
pub const SACCADE_MAX_DEG: f64 = 5.0;
/// Median interval between micro-saccades, seconds (1–2 a second).
const MICRO_INTERVAL_S: f64 = 0.6;
/// Largest micro-saccade landing radius, degrees.
const MICRO_MAX_DEG: f64 = 0.4;
/// Probability of a gaze aversion at a turn start.
pub const AVERSION_P: f64 = 0.7;

/// Where the eyes look: a point in millimetres in the head's rest frame, relative to the
/// midpoint between the eyes (x to the subject's left, y up, z forward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GazeTarget {
    /// The camera (the viewer): [`CAMERA_MM`] unless set with [`GazeTarget::Point`].
    Camera,
    /// Away: 20° to the subject's right and 10° down, at a metre (an averted, thinking gaze).
    Away,
    /// A point, millimetres (z > 0: in front of the face).
    Point([f64; 3]),
}

/// The default camera position, millimetres in front of the eyes.
pub const CAMERA_MM: [f64; 3] = [0.0, 0.0, 600.0];

impl GazeTarget {
    /// Direction (yaw left-positive, pitch up-positive; degrees) and distance (mm).
    pub fn direction(&self, camera: [f64; 3]) -> (f64, f64, f64) {
        let p = match *self {
            GazeTarget::Camera => camera,
            GazeTarget::Away => {
                let (y, p) = ((-20.0f64).to_radians(), (-10.0f64).to_radians());
                [
                    1000.0 * p.cos() * y.sin(),
                    1000.0 * p.sin(),
                    1000.0 * p.cos() * y.cos(),
                ]
            }
            GazeTarget::Point(p) => p,
        };
        let h = p[0].hypot(p[2]);
        let d = (h.hypot(p[1])).max(10.0);
        (p[0].atan2(p[2]).to_degrees(), p[1].atan2(h).to_degrees(), d)
    }

    /// Parses `camera`, `away` or `X,Y,Z` (millimetres).
    pub fn parse(s: &str) -> Result<GazeTarget, String> {
        match s.trim() {
            "camera" => Ok(GazeTarget::Camera),
            "away" => Ok(GazeTarget::Away),
            xyz => {
                let v: Vec<f64> = xyz
                    .split(',')
                    .map(|p| p.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("gaze `{s}`: use camera, away or X,Y,Z (millimetres)"))?;
                match v.as_slice() {
                    [x, y, z] if v.iter().all(|c| c.is_finite() && c.abs() < 1e6) => {
                        Ok(GazeTarget::Point([*x, *y, *z]))
                    }
                    _ => Err(format!(
                        "gaze `{s}`: use camera, away or X,Y,Z (three finite millimetre values)"
                    )),
                }
            }
        }
    }
}

/// A fixation: from `t`, the eyes sit at `offset` (yaw, pitch degrees) about the target.
#[derive(Debug, Clone, Copy)]
struct Fixation {
    t: f64,
    offset: [f64; 2],
}

fn landing(rng: &mut Rng, mean: f64, max: f64) -> [f64; 2] {
    let r = rng.exponential(mean).min(max);
    let a = rng.range(0.0, std::f64::consts::TAU);
    [r * a.cos(), r * a.sin()]
}

fn chunk(seed: u64, tag: u64, k: i64, interval: f64, mean: f64, max: f64, out: &mut Vec<Fixation>) {
    let mut rng = Rng::new(seed, tag, k as u64);
    let a = k as f64 * CHUNK_S;
    let mut t = a + rng.uniform() * rng.lognormal(interval, 0.5);
    while t < a + CHUNK_S {
        out.push(Fixation {
            t,
            offset: landing(&mut rng, mean, max),
        });
        t += rng.lognormal(interval, 0.5).max(0.1);
    }
}

/// Main-sequence duration of a saccade of `amp` degrees, seconds.
pub fn saccade_duration(amp: f64) -> f64 {
    0.021 + 0.0022 * amp
}

fn ease(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The offset of a saccade sequence at `t`: the latest fixation, reached from the one before
/// along the main sequence.
fn sequence(seed: u64, tag: u64, t: f64, interval: f64, mean: f64, max: f64) -> [f64; 2] {
    let k = (t / CHUNK_S).floor() as i64;
    let mut fx = Vec::with_capacity(64);
    chunk(seed, tag, k - 1, interval, mean, max, &mut fx);
    chunk(seed, tag, k, interval, mean, max, &mut fx);
    let j = fx.partition_point(|f| f.t <= t);
    if j == 0 {
        return [0.0; 2];
    }
    let to = fx[j - 1];
    let from = if j >= 2 { fx[j - 2].offset } else { [0.0; 2] };
    let amp = (to.offset[0] - from[0]).hypot(to.offset[1] - from[1]);
    let s = ease((t - to.t) / saccade_duration(amp));
    [
        from[0] + (to.offset[0] - from[0]) * s,
        from[1] + (to.offset[1] - from[1]) * s,
    ]
}

/// A gaze aversion: away from `start` to `end` seconds by `offset` degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aversion {
    /// Start, seconds.
    pub start: f64,
    /// End (the look back), seconds.
    pub end: f64,
    /// Yaw and pitch, degrees.
    pub offset: [f64; 2],
}

/// The aversions that may act at `t` (those of the turn starts of the last few seconds).
pub fn aversions(seed: u64, t: f64, cues: &Cues, out: &mut Vec<Aversion>) {
    out.clear();
    for c in cues.between(t - 4.0, t + 0.2) {
        if c.kind != CueKind::TurnStart {
            continue;
        }
        let mut rng = Rng::new(seed, 0x6A, time_key(c.t));
        if !rng.chance(AVERSION_P) {
            continue;
        }
        let start = c.t - 0.1;
        let hold = rng.lognormal(1.2, 0.4).clamp(0.5, 3.0);
        let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
        out.push(Aversion {
            start,
            end: start + hold,
            offset: [side * rng.range(8.0, 15.0), rng.range(-8.0, 6.0)],
        });
    }
}

fn aversion_at(a: &Aversion, t: f64) -> f64 {
    let amp = a.offset[0].hypot(a.offset[1]);
    let d = saccade_duration(amp);
    ease((t - a.start) / d) * (1.0 - ease((t - a.end) / d))
}

/// The gaze offset from the target at `t`, degrees (yaw, pitch): small saccades,
/// micro-saccades and aversions.
pub fn offset(seed: u64, t: f64, aversions: &[Aversion]) -> [f64; 2] {
    let s = sequence(
        seed,
        0x5A,
        t,
        SACCADE_INTERVAL_S,
        SACCADE_RADIUS_DEG,
        SACCADE_MAX_DEG,
    );
    let m = sequence(
        seed,
        0x5B,
        t,
        MICRO_INTERVAL_S,
        MICRO_MAX_DEG / 2.0,
        MICRO_MAX_DEG,
    );
    let mut o = [s[0] + m[0], s[1] + m[1]];
    for a in aversions {
        let w = aversion_at(a, t);
        o[0] += w * a.offset[0];
        o[1] += w * a.offset[1];
    }
    o
}
