//! Inner-lip point estimation (section 4.2, eq. 1–6).
//!
//! The training set `S` is every bilabial frame and as many randomly chosen non-bilabial
//! frames. Targets: in bilabial frames both inner points are the midpoint of the outer ones
//! `o1` (upper) and `o2` (lower) (eq. 1); elsewhere `i1 = o1 − μ/2`, `i2 = o2 + μ/2` with
//! `μ` the mean vector from `o2` to `o1` over the bilabial set (eq. 2). The paper names it
//! `μ_{o2→o1}` ("from o2 to o1", the lips' thickness) but prints `E[o2 − o1]`; only
//! `E[o1 − o2]` makes eq. 2 agree with eq. 1 at closure (the inner points meet halfway), so that
//! is what is used. A linear estimator with a bias column is
//! fitted by least squares from the eight outer-lip points (eq. 3–6) and applied to every frame.

use glam::DVec3;

use super::session::Prepared;
use super::simulate::OUTER_LIP;
use crate::analysis::LinearEstimator;
use crate::error::{Error, Result};

/// The fitted estimator of eq. 6 and what it was trained on.
#[derive(Debug, Clone)]
pub struct InnerLipEstimator {
    /// The estimator from 24 outer coordinates (8 points) to 6 inner ones.
    pub estimator: LinearEstimator,
    /// `μ_{o2→o1} = E[o1 − o2]` over the bilabial frames (eq. 2), millimetres.
    pub mu: DVec3,
    /// Frames in `S_bilabial`.
    pub bilabial_frames: usize,
}

/// A tiny deterministic generator (xorshift64*) for the random frame selection.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// A uniform value in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A standard normal value (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

impl InnerLipEstimator {
    /// Trains the estimator. `outer[i]` are the eight outer-lip points of frame `i` (`o1` upper
    /// midline first, `o2` lower midline second), `bilabial[i]` whether the frame is labelled
    /// bilabial; frames with a gap are skipped.
    pub fn train(outer: &[Option<[DVec3; 8]>], bilabial: &[bool], seed: u64) -> Result<Self> {
        let bil: Vec<usize> = (0..outer.len())
            .filter(|&i| bilabial[i] && outer[i].is_some())
            .collect();
        let mut non: Vec<usize> = (0..outer.len())
            .filter(|&i| !bilabial[i] && outer[i].is_some())
            .collect();
        if bil.len() < 5 || non.len() < bil.len() {
            return Err(Error::Invalid(format!(
                "inner-lip estimation needs bilabial frames and as many others ({} bilabial, {} non-bilabial)",
                bil.len(),
                non.len()
            )));
        }
        let mut rng = Rng::new(seed);
        for i in (1..non.len()).rev() {
            let j = (rng.uniform() * (i + 1) as f64) as usize;
            non.swap(i, j.min(i));
        }
        non.truncate(bil.len());
        let o = |i: usize| outer[i].expect("checked");
        let mu = bil.iter().map(|&i| o(i)[0] - o(i)[1]).sum::<DVec3>() / bil.len() as f64;
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for (&i, is_bil) in bil
            .iter()
            .map(|i| (i, true))
            .chain(non.iter().map(|i| (i, false)))
        {
            let op = o(i);
            let (i1, i2) = if is_bil {
                let m = (op[0] + op[1]) / 2.0; // eq. 1
                (m, m)
            } else {
                (op[0] - mu / 2.0, op[1] + mu / 2.0) // eq. 2
            };
            xs.push(flatten(&op));
            ys.push(vec![i1.x, i1.y, i1.z, i2.x, i2.y, i2.z]);
        }
        let estimator = LinearEstimator::fit(&xs, &ys)?;
        Ok(InnerLipEstimator {
            estimator,
            mu,
            bilabial_frames: bil.len(),
        })
    }

    /// The inner points `(i1, i2)` predicted for one frame's outer points (eq. 5).
    pub fn predict(&self, outer: &[DVec3; 8]) -> (DVec3, DVec3) {
        let y = self.estimator.predict(&flatten(outer));
        (DVec3::new(y[0], y[1], y[2]), DVec3::new(y[3], y[4], y[5]))
    }
}

fn flatten(p: &[DVec3; 8]) -> Vec<f64> {
    p.iter().flat_map(|v| v.to_array()).collect()
}

/// The eight outer-lip points of each frame of `p`, if all are named and present.
pub fn outer_lips(p: &Prepared) -> Vec<Option<[DVec3; 8]>> {
    let idx: Option<Vec<usize>> = OUTER_LIP
        .iter()
        .map(|n| p.names.iter().position(|m| m == n))
        .collect();
    p.points
        .iter()
        .map(|row| {
            let idx = idx.as_ref()?;
            let mut o = [DVec3::ZERO; 8];
            for (k, &i) in idx.iter().enumerate() {
                o[k] = row[i]?;
            }
            Some(o)
        })
        .collect()
}

/// Trains the inner-lip estimator on every utterance's speech frames and appends `inner_upper`
/// and `inner_lower` to each.
pub fn add_inner_lips(prepared: &mut [Prepared], seed: u64) -> Result<InnerLipEstimator> {
    let mut outer = Vec::new();
    let mut bil = Vec::new();
    for p in prepared.iter() {
        for (i, o) in outer_lips(p).into_iter().enumerate() {
            if p.speech[i] {
                outer.push(o);
                bil.push(p.bilabial[i]);
            }
        }
    }
    let est = InnerLipEstimator::train(&outer, &bil, seed)?;
    for p in prepared.iter_mut() {
        let ol = outer_lips(p);
        let at = p.planar.iter().position(|&pl| pl).unwrap_or(p.names.len());
        p.names.insert(at, "inner_upper".into());
        p.names.insert(at + 1, "inner_lower".into());
        p.planar.insert(at, false);
        p.planar.insert(at + 1, false);
        for (row, o) in p.points.iter_mut().zip(ol) {
            let (a, b) = match o {
                Some(o) => {
                    let (a, b) = est.predict(&o);
                    (Some(a), Some(b))
                }
                None => (None, None),
            };
            row.insert(at, a);
            row.insert(at + 1, b);
        }
    }
    Ok(est)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_lips_predict_inner_points_near_the_outer_midpoint() {
        // Outer points move with one opening value; mu is exact (eq. 2) and closed frames
        // predict inner points near the midpoint of o1 and o2 (eq. 1).
        let mut outer = Vec::new();
        let mut bil = Vec::new();
        let mut rng = Rng::new(3);
        for i in 0..200 {
            let open = if i % 4 == 0 {
                0.0
            } else {
                2.0 + 8.0 * rng.uniform()
            };
            let spread = rng.uniform();
            let mut p = [DVec3::ZERO; 8];
            p[0] = DVec3::new(0.0, 5.0 + 0.1 * open, 15.0);
            p[1] = DVec3::new(0.0, -5.0 - open, 14.0);
            for (k, q) in p.iter_mut().enumerate().skip(2) {
                *q = DVec3::new(
                    10.0 * k as f64 + spread,
                    -open * 0.3 * k as f64,
                    8.0 - k as f64,
                );
            }
            outer.push(Some(p));
            bil.push(open == 0.0);
        }
        let est = InnerLipEstimator::train(&outer, &bil, 1).unwrap();
        assert!((est.mu - DVec3::new(0.0, 10.0, 1.0)).length() < 1e-9);
        let closed = outer[0].unwrap();
        let (i1, i2) = est.predict(&closed);
        let mid = (closed[0] + closed[1]) / 2.0;
        assert!(
            (i1 - mid).length() < 1.5 && (i2 - mid).length() < 1.5,
            "{i1} {i2} {mid}"
        );
    }
}
