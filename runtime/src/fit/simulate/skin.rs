//! The realistic speaker's skin stretch: the face markers off the lips and chin that the
//! model's skin rig leaves still (the cheeks, the nose tip, the nostrils) move with the
//! articulation, as real skin does. The skin is an elastic sheet anchored to the skull far from
//! the mouth and dragged by the moving lips and jaw: a marker moves by a smooth, distance-weighted
//! mean of the motion of the lip and chin markers near it (so jaw opening pulls the cheeks
//! down, lip rounding pulls them in and forward, the upper lip drags the nose tip), falling off
//! with its distance from the mouth, times a speaker-specific amplitude and a per-marker gain.
//! The head-reference markers ([`HEAD_REFERENCE`]: forehead, nose bridge, brows) stay rigid.
//! The fitting model has no such field: for it, this motion is the speaker's own.

use glam::DVec3;

use super::OUTER_LIP;

/// Face markers used as the head reference (forehead, nose bridge, brows): moved by the head
/// alone (and the noise), never by articulation.
pub const HEAD_REFERENCE: [&str; 4] = ["nasion", "forehead", "brow_left", "brow_right"];

/// The markers whose motion drags the skin around them: the eight outer-lip markers
/// ([`OUTER_LIP`]) and these three on the chin (each moved by the model's own deformation).
pub const CHIN: [&str; 3] = ["chin", "chin_left", "chin_right"];

fn is_source(name: &str) -> bool {
    OUTER_LIP.contains(&name) || CHIN.contains(&name)
}

/// Width of the Gaussian that weights the sources' motion by their distance from a marker, mm.
pub const STRETCH_WIDTH: f64 = 25.0;
/// Length over which the drag falls off with a marker's distance from the nearest source, mm.
pub const STRETCH_FALLOFF: f64 = 25.0;

/// A speaker's skin-stretch field over its face markers.
#[derive(Debug, Clone, PartialEq)]
pub struct SkinStretch {
    /// The speaker's amplitude (drawn in 0.8..1.2; each marker its own gain in 0.8..1.25).
    pub amplitude: f64,
    /// Per face marker (in the speaker's order): the sources (indices into the face markers)
    /// and the weight of each one's displacement; empty for a source or a reference marker.
    pub weights: Vec<Vec<(usize, f64)>>,
}

impl SkinStretch {
    /// The field over face markers `names` at rest positions `rest` (model frame, mm), with
    /// the speaker's `amplitude` and per-marker `gain(k)`.
    pub fn new(
        names: &[String],
        rest: &[DVec3],
        amplitude: f64,
        mut gain: impl FnMut(usize) -> f64,
    ) -> SkinStretch {
        let sources: Vec<usize> = (0..names.len()).filter(|&k| is_source(&names[k])).collect();
        let weights = (0..names.len())
            .map(|k| {
                let n = names[k].as_str();
                if sources.contains(&k) || HEAD_REFERENCE.contains(&n) || sources.is_empty() {
                    return Vec::new();
                }
                let d: Vec<f64> = sources
                    .iter()
                    .map(|&j| (rest[k] - rest[j]).length())
                    .collect();
                let nearest = d.iter().copied().fold(f64::INFINITY, f64::min);
                let w: Vec<f64> = d
                    .iter()
                    .map(|&d| (-(d * d) / (2.0 * STRETCH_WIDTH * STRETCH_WIDTH)).exp())
                    .collect();
                let sum: f64 = w.iter().sum::<f64>().max(1e-12);
                let scale = amplitude * gain(k) * (-nearest / STRETCH_FALLOFF).exp() / sum;
                sources
                    .iter()
                    .zip(&w)
                    .map(|(&j, &w)| (j, w * scale))
                    .collect()
            })
            .collect();
        SkinStretch { amplitude, weights }
    }

    /// Adds the stretch to `moved` (the face markers' deformed positions, model frame) given
    /// their rest positions.
    pub fn apply(&self, rest: &[DVec3], moved: &mut [DVec3]) {
        let delta: Vec<DVec3> = rest
            .iter()
            .zip(moved.iter())
            .map(|(r, m)| *m - *r)
            .collect();
        for (k, w) in self.weights.iter().enumerate() {
            if let Some(m) = moved.get_mut(k) {
                *m += w.iter().map(|&(j, w)| delta[j] * w).sum::<DVec3>();
            }
        }
    }
}
