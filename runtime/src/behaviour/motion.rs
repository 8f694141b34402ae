//! Head motion and brows: idle sway as pink (1/f) noise of about 1–2° RMS, nods on prominent
//! syllables and at phrase ends, a tilt now and then at phrase ends (Hadar et al. 1983: head
//! movements cluster at stressed syllables and junctures; Graf et al. 2002), and brow raises
//! on some accents and on a question's end (Cavé et al. 1996; Granström & House 2005). A
//! nod's depth follows the syllable's loudness when the cues were weighed by the audio
//! ([`super::Cues::weigh_by_energy`]).

use super::cues::{CueKind, Cues};
use super::rng::{pink, time_key, Rng};

/// RMS of the idle sway, degrees: yaw, pitch, roll.
pub const SWAY_RMS_DEG: [f64; 3] = [1.5, 1.0, 0.7];
/// Lowest sway frequency, Hz (five octaves up to 1.6 Hz).
const SWAY_F0: f64 = 0.05;
/// Shortest time between nods on accents, seconds.
const NOD_REFRACTORY_S: f64 = 0.6;
/// Nod length, seconds (down and back).
const NOD_S: f64 = 0.45;
/// Shortest time between brow raises on accents, seconds (raises are sparing).
const BROW_REFRACTORY_S: f64 = 1.5;

/// A raised-cosine bump over `[0, len]` with peak 1.
fn bump(t: f64, start: f64, len: f64) -> f64 {
    let u = (t - start) / len;
    if (0.0..1.0).contains(&u) {
        (std::f64::consts::PI * u).sin().powi(2)
    } else {
        0.0
    }
}

/// The idle sway at `t`, degrees (yaw, pitch, roll).
pub fn sway(seed: u64, t: f64) -> [f64; 3] {
    let mut o = [0.0; 3];
    for (k, v) in o.iter_mut().enumerate() {
        *v = SWAY_RMS_DEG[k] * pink(seed, 0x50 + k as u64, t, SWAY_F0, 5);
    }
    o
}

/// Whether an accent cue at `c` is the first within `refractory` seconds (a pure function of
/// the cues before it).
fn first_in(cues: &Cues, c: f64, refractory: f64, strong: f32) -> bool {
    !cues.between(c - refractory, c).iter().any(|x| {
        x.t < c && matches!(x.kind, CueKind::Accent { strength, .. } if strength >= strong)
    })
}

/// A head gesture: degrees (signed for a tilt) and length, seconds.
type Bump = (f64, f64);

/// What a cue does to the head: a nod (depth in degrees, length in seconds) and a tilt
/// (signed degrees, length), each drawn from the cue's own hash.
fn gesture(seed: u64, cues: &Cues, c: &super::cues::Cue) -> (Option<Bump>, Option<Bump>) {
    let mut rng = Rng::new(seed, 0x4E, time_key(c.t));
    match c.kind {
        CueKind::Accent { strength, energy } => {
            let p = (0.4 + 0.3 * f64::from(strength - 1.0)).min(0.8);
            let nod = (first_in(cues, c.t, NOD_REFRACTORY_S, 0.0) && rng.chance(p))
                .then(|| (rng.range(1.5, 3.0) * f64::from(energy), NOD_S));
            (nod, None)
        }
        CueKind::TurnEnd => {
            let nod = rng.chance(0.6).then(|| (rng.range(2.5, 4.0), 0.6));
            let tilt = rng.chance(0.3).then(|| {
                let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
                (side * rng.range(1.5, 3.0), 0.9)
            });
            (nod, tilt)
        }
        _ => (None, None),
    }
}

/// The nods and tilts at `t`, degrees (pitch, roll; a nod is chin down: negative pitch).
pub fn nods(seed: u64, t: f64, cues: &Cues) -> [f64; 2] {
    let mut o = [0.0; 2];
    for c in cues.between(t - 1.0, t) {
        let (nod, tilt) = gesture(seed, cues, c);
        if let Some((deg, len)) = nod {
            o[0] -= deg * bump(t, c.t, len);
        }
        if let Some((deg, len)) = tilt {
            o[1] += deg * bump(t, c.t, len);
        }
    }
    o
}

/// Number of nods the cues give (for the statistics): accents and turn ends that nod.
pub fn nod_count(seed: u64, cues: &Cues) -> usize {
    cues.cues()
        .iter()
        .filter(|c| gesture(seed, cues, c).0.is_some())
        .count()
}

/// The brow raise at `t` in [0, 1] (inner and outer together).
pub fn brows(seed: u64, t: f64, cues: &Cues) -> f64 {
    let mut v: f64 = 0.0;
    for c in cues.between(t - 1.5, t + 0.6) {
        match c.kind {
            CueKind::Accent { strength, .. } if strength >= 1.5 && c.t <= t => {
                let mut rng = Rng::new(seed, 0xB7, time_key(c.t));
                if first_in(cues, c.t, BROW_REFRACTORY_S, 1.5) && rng.chance(0.5) {
                    v = v.max(rng.range(0.3, 0.5) * bump(t, c.t, 0.5));
                }
            }
            CueKind::QuestionEnd => {
                // Rises over the last 0.6 s of the question, holds 0.3 s, falls over 0.5 s.
                let rise = ((t - (c.t - 0.6)) / 0.6).clamp(0.0, 1.0);
                let fall = 1.0 - ((t - (c.t + 0.3)) / 0.5).clamp(0.0, 1.0);
                v = v.max(0.45 * rise * fall);
            }
            _ => {}
        }
    }
    v
}
