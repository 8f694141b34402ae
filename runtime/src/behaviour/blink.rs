//! Blinks: spontaneous blinks as a renewal process whose rate follows the speech (about 17 a
//! minute at rest, 26 in conversation: Bentivoglio et al. 1997), plus blinks cued by the end
//! of a turn and by large gaze shifts (Evinger et al. 1994), each with a fast close and a
//! slower opening (VanderWerf et al. 2003). Independent of the lips.

use super::cues::{CueKind, Cues};
use super::rng::{time_key, Rng};

/// Length of a planning chunk, seconds: the blinks of chunk `k` are a pure function of the
/// seed, `k` and the cues.
const CHUNK_S: f64 = 30.0;
/// Spontaneous blinks a minute at rest and while speaking (before the cued ones).
pub const REST_PER_MIN: f64 = 17.0;
/// While speaking (conversation; the cued blinks at turn ends and gaze shifts come on top).
pub const SPEECH_PER_MIN: f64 = 15.0;
/// Log-standard deviation of the inter-blink interval (a right-skewed distribution).
const INTERVAL_SIGMA: f64 = 0.6;
/// Shortest interval between spontaneous blinks, seconds.
const REFRACTORY_S: f64 = 0.4;
/// Probability of a blink just after a turn ends.
const TURN_END_P: f64 = 0.5;
/// Probability of a blink with a gaze aversion (a large saccade).
pub const GAZE_SHIFT_P: f64 = 0.4;
/// Share of the blink spent closing.
const CLOSE_SHARE: f64 = 0.3;

/// One blink: start, total duration (seconds) and depth (1 = fully closed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blink {
    /// Start, seconds.
    pub t: f64,
    /// Close plus open, seconds.
    pub duration: f64,
    /// Peak closure in [0, 1].
    pub depth: f64,
}

fn shape(rng: &mut Rng, t: f64) -> Blink {
    Blink {
        t,
        duration: rng.lognormal(0.22, 0.2).clamp(0.15, 0.4),
        depth: if rng.chance(0.1) {
            rng.range(0.6, 0.9)
        } else {
            1.0
        },
    }
}

/// The lid closure of `b` at `t`, in [0, 1].
pub fn closure(b: &Blink, t: f64) -> f64 {
    let u = (t - b.t) / b.duration;
    if !(0.0..1.0).contains(&u) {
        return 0.0;
    }
    let s = |x: f64| x * x * (3.0 - 2.0 * x);
    let v = if u < CLOSE_SHARE {
        s(u / CLOSE_SHARE)
    } else {
        let x = (u - CLOSE_SHARE) / (1.0 - CLOSE_SHARE);
        // Ease out: the lid opens fast at first, then slowly.
        (1.0 - x).powi(2) * (1.0 + 2.0 * x)
    };
    v * b.depth
}

/// The spontaneous blinks starting in chunk `k`.
fn spontaneous(seed: u64, k: i64, cues: &Cues, out: &mut Vec<Blink>) {
    let mut rng = Rng::new(seed, 0xB1, k as u64);
    let a = k as f64 * CHUNK_S;
    let b = a + CHUNK_S;
    let interval = |rng: &mut Rng, t: f64| {
        let per_min = if cues.speaking_at(t) {
            SPEECH_PER_MIN
        } else {
            REST_PER_MIN
        };
        let mean = 60.0 / per_min;
        let median = mean / (INTERVAL_SIGMA * INTERVAL_SIGMA / 2.0).exp();
        rng.lognormal(median, INTERVAL_SIGMA).max(REFRACTORY_S)
    };
    // The chunk starts part-way through an interval (its residual).
    let mut t = a + rng.uniform() * interval(&mut rng, a);
    while t < b {
        let blink = shape(&mut rng, t);
        out.push(blink);
        t += interval(&mut rng, t);
    }
}

/// Every blink that may act at `t`: spontaneous ones and those cued by turn ends and by the
/// gaze aversions in `aversions` (their start times).
pub fn blinks_near(seed: u64, t: f64, cues: &Cues, aversions: &[f64], out: &mut Vec<Blink>) {
    out.clear();
    let k = (t / CHUNK_S).floor() as i64;
    spontaneous(seed, k - 1, cues, out);
    spontaneous(seed, k, cues, out);
    out.retain(|b| b.t <= t && t < b.t + b.duration);
    for c in cues.between(t - 1.0, t) {
        if c.kind == CueKind::TurnEnd {
            let mut rng = Rng::new(seed, 0xB2, time_key(c.t));
            if rng.chance(TURN_END_P) {
                let at = c.t + rng.range(0.05, 0.3);
                out.push(shape(&mut rng, at));
            }
        }
    }
    for &a in aversions {
        let mut rng = Rng::new(seed, 0xB3, time_key(a));
        if rng.chance(GAZE_SHIFT_P) {
            out.push(shape(&mut rng, a));
        }
    }
}

/// The lid closure at `t` (the deepest of the blinks acting then).
pub fn lid(seed: u64, t: f64, cues: &Cues, aversions: &[f64], scratch: &mut Vec<Blink>) -> f64 {
    blinks_near(seed, t, cues, aversions, scratch);
    scratch.iter().map(|b| closure(b, t)).fold(0.0, f64::max)
}
