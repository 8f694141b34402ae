//! Pre-processing (section 4.1): head-motion normalisation (Kabsch on the head-mount markers),
//! the similarity ICP of the model's face surface to the markers at the reference frame, EMA
//! low-pass filtering, resampling, midsagittal placement and alignment, and the removal of
//! silent pauses by the labels.

use glam::{DMat3, DVec3, Vec3};
use nalgebra::Matrix3;

use crate::model::geometry::closest_point_on_triangle;
use crate::phoneme::Timeline;

/// A similarity transform `x ↦ s R x + t` (rotation `R`, scale `s`, translation `t` in mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Rotation.
    pub rotation: DMat3,
    /// Scale (1 for a rigid transform).
    pub scale: f64,
    /// Translation, millimetres.
    pub translation: DVec3,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Similarity = Similarity {
        rotation: DMat3::IDENTITY,
        scale: 1.0,
        translation: DVec3::ZERO,
    };

    /// Applies the transform to a point.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p * self.scale + self.translation
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Similarity {
        let rt = self.rotation.transpose();
        Similarity {
            rotation: rt,
            scale: 1.0 / self.scale,
            translation: -(rt * self.translation) / self.scale,
        }
    }
}

/// The least-squares similarity (Umeyama; with `with_scale = false`, the rigid Kabsch solution)
/// that maps `from[i]` onto `to[i]`. `None` with fewer than three pairs or a degenerate set.
pub fn kabsch(from: &[DVec3], to: &[DVec3], with_scale: bool) -> Option<Similarity> {
    let n = from.len().min(to.len());
    if n < 3 {
        return None;
    }
    let cf = from[..n].iter().copied().sum::<DVec3>() / n as f64;
    let ct = to[..n].iter().copied().sum::<DVec3>() / n as f64;
    let mut cov = Matrix3::<f64>::zeros();
    let mut var = 0.0;
    for i in 0..n {
        let a = from[i] - cf;
        let b = to[i] - ct;
        var += a.length_squared();
        for r in 0..3 {
            for c in 0..3 {
                cov[(r, c)] += b[r] * a[c];
            }
        }
    }
    if var <= 1e-12 {
        return None;
    }
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (u * vt).determinant().signum();
    let dm = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d));
    let r = u * dm * vt;
    let scale = if with_scale {
        (svd.singular_values[0] + svd.singular_values[1] + d * svd.singular_values[2]) / var
    } else {
        1.0
    };
    let rotation = DMat3::from_cols(
        DVec3::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        DVec3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        DVec3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    Some(Similarity {
        rotation,
        scale,
        translation: ct - rotation * cf * scale,
    })
}

/// Head-motion normalisation: for every frame, the rigid transform that maps the head-mount
/// markers (indices `mount`) onto `reference`, applied to all markers of the frame. The mount
/// trajectories are first low-passed at `mount_cutoff` Hz (`rate`: frames per second; head
/// motion is slow, and the noise of three markers would otherwise be levered onto the face);
/// 0 disables the filter. Frames with fewer than three mount markers become all gaps. Returns
/// the number of such frames.
pub fn normalise_head_motion(
    frames: &mut [Vec<Option<DVec3>>],
    mount: &[usize],
    reference: &[DVec3],
    rate: f64,
    mount_cutoff: f64,
) -> usize {
    let mut smooth: Vec<Vec<Option<DVec3>>> = Vec::new();
    for &m in mount {
        let col: Vec<Option<DVec3>> = frames.iter().map(|r| r[m]).collect();
        if mount_cutoff > 0.0 && frames.len() > 8 {
            let taps = ((rate / mount_cutoff) as usize).clamp(2, 60);
            let axis = |a: usize| {
                low_pass(
                    &col.iter().map(|p| p.map(|v| v[a])).collect::<Vec<_>>(),
                    1.0 / rate,
                    mount_cutoff,
                    taps,
                )
            };
            let (x, y, z) = (axis(0), axis(1), axis(2));
            smooth.push(
                (0..col.len())
                    .map(|i| match (col[i], x[i], y[i], z[i]) {
                        (Some(_), Some(x), Some(y), Some(z)) => Some(DVec3::new(x, y, z)),
                        _ => None,
                    })
                    .collect(),
            );
        } else {
            smooth.push(col);
        }
    }
    let mut lost = 0;
    for (i, row) in frames.iter_mut().enumerate() {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (k, col) in smooth.iter().enumerate() {
            if let Some(p) = col[i] {
                a.push(p);
                b.push(reference[k]);
            }
        }
        match kabsch(&a, &b, false) {
            Some(t) => {
                for p in row.iter_mut().flatten() {
                    *p = t.apply(*p);
                }
            }
            None => {
                lost += 1;
                row.iter_mut().for_each(|p| *p = None);
            }
        }
    }
    lost
}

/// Similarity ICP: the transform `T` of the data `points` onto the surface
/// (`positions`, `triangles`) raised by `offset` mm along its normals (a marker's centre sits
/// its radius above the skin), minimising `Σ |T p − closest(T p)|²`, from `start`.
/// `anchors` are pairs (data point, model point) known to correspond (markers placed on
/// landmarks): each adds `|T p − q|²`, which keeps the scale from sliding along a smooth face
/// (points matched to their closest surface points alone leave the scale poorly determined).
/// `max_iterations` bounds the iterations; it stops when the RMS distance changes less than
/// `tolerance` (mm). Returns the transform and the final RMS distance of `points`.
#[allow(clippy::too_many_arguments)]
pub fn similarity_icp(
    points: &[DVec3],
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    offset: f64,
    anchors: &[(DVec3, DVec3)],
    start: Similarity,
    max_iterations: usize,
    tolerance: f64,
) -> (Similarity, f64) {
    let mut t = start;
    let mut last = f64::INFINITY;
    let mut rms = f64::INFINITY;
    for _ in 0..max_iterations {
        let moved: Vec<DVec3> = points.iter().map(|&p| t.apply(p)).collect();
        let closest: Vec<DVec3> = moved
            .iter()
            .map(|&p| {
                let pf = p.as_vec3();
                let mut best = (f32::INFINITY, Vec3::ZERO, Vec3::ZERO);
                for tri in triangles {
                    let [a, b, c] = tri.map(|i| positions[i as usize]);
                    // Cheap reject by the bounding sphere of the triangle.
                    let centre = (a + b + c) / 3.0;
                    let rad = (a - centre)
                        .length()
                        .max((b - centre).length())
                        .max((c - centre).length());
                    let dc = (pf - centre).length() - rad;
                    if dc * dc.abs() > best.0 {
                        continue;
                    }
                    let q = closest_point_on_triangle(pf, a, b, c);
                    let d = (q - pf).length_squared();
                    if d < best.0 {
                        best = (d, q, (b - a).cross(c - a).normalize_or_zero());
                    }
                }
                best.1.as_dvec3() + best.2.as_dvec3() * offset
            })
            .collect();
        rms = (moved
            .iter()
            .zip(&closest)
            .map(|(a, b)| (*a - *b).length_squared())
            .sum::<f64>()
            / moved.len().max(1) as f64)
            .sqrt();
        if (last - rms).abs() < tolerance {
            break;
        }
        last = rms;
        let (mut from, mut to) = (moved, closest);
        for (p, q) in anchors {
            from.push(t.apply(*p));
            to.push(*q);
        }
        if let Some(step) = kabsch(&from, &to, true) {
            t = Similarity {
                rotation: step.rotation * t.rotation,
                scale: step.scale * t.scale,
                translation: step.apply(t.translation),
            };
        }
    }
    (t, rms)
}

/// Low-pass filters a uniformly sampled signal (sample interval `dt` s) with a windowed-sinc
/// (Hann) FIR of cut-off `cutoff` Hz, zero phase, `taps` on each side; gaps (`None`) are
/// interpolated linearly first (kept as gaps where they cannot be).
pub fn low_pass(signal: &[Option<f64>], dt: f64, cutoff: f64, taps: usize) -> Vec<Option<f64>> {
    let filled = fill_gaps(signal);
    let fc = cutoff * dt;
    let kernel: Vec<f64> = (0..=2 * taps)
        .map(|i| {
            let k = i as f64 - taps as f64;
            let sinc = if k == 0.0 {
                2.0 * fc
            } else {
                (2.0 * std::f64::consts::PI * fc * k).sin() / (std::f64::consts::PI * k)
            };
            let w = 0.5 + 0.5 * (std::f64::consts::PI * k / (taps as f64 + 1.0)).cos();
            sinc * w
        })
        .collect();
    let norm: f64 = kernel.iter().sum();
    let n = filled.len();
    (0..n)
        .map(|i| {
            filled[i]?;
            let mut acc = 0.0;
            for (j, &kv) in kernel.iter().enumerate() {
                let idx = (i as isize + j as isize - taps as isize).clamp(0, n as isize - 1);
                acc += kv * filled[idx as usize].or(filled[i])?;
            }
            Some(acc / norm)
        })
        .collect()
}

fn fill_gaps(signal: &[Option<f64>]) -> Vec<Option<f64>> {
    let known: Vec<usize> = (0..signal.len()).filter(|&i| signal[i].is_some()).collect();
    if known.is_empty() {
        return signal.to_vec();
    }
    let mut out = signal.to_vec();
    for w in known.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (va, vb) = (signal[a].unwrap_or(0.0), signal[b].unwrap_or(0.0));
        for (i, o) in out.iter_mut().enumerate().take(b).skip(a + 1) {
            *o = Some(va + (vb - va) * (i - a) as f64 / (b - a) as f64);
        }
    }
    out
}

/// Linear interpolation of `(times, values)` at `t` (`None` outside or next to a gap).
pub fn interpolate(times: &[f64], values: &[Option<f64>], t: f64) -> Option<f64> {
    if times.is_empty() || t < times[0] || t > *times.last()? {
        return None;
    }
    let i = times
        .partition_point(|&x| x <= t)
        .max(1)
        .min(times.len() - 1);
    let (t0, t1) = (times[i - 1], times[i]);
    let (v0, v1) = (values[i - 1]?, values[i]?);
    let a = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    Some(v0 + (v1 - v0) * a)
}

/// A rigid transform of the midsagittal plane: EMA `(x, y)` (x towards the lips, y up) to the
/// model's `(z, y)` at `x = 0`, rotated by `angle` (radians, about the model's x axis) and
/// translated by `(ty, tz)` millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Midsagittal {
    /// Rotation angle, radians.
    pub angle: f64,
    /// Translation along the model's y, mm.
    pub ty: f64,
    /// Translation along the model's z, mm.
    pub tz: f64,
}

impl Midsagittal {
    /// Places an EMA point (`x` forward, `y` up) in the model frame.
    pub fn apply(&self, ema: DVec3) -> DVec3 {
        let (s, c) = self.angle.sin_cos();
        let (z, y) = (ema.x, ema.y);
        DVec3::new(0.0, s * z + c * y + self.ty, c * z - s * y + self.tz)
    }

    /// The 2D Procrustes fit mapping EMA points `from` onto model points `to` (their `y`, `z`).
    /// With one distinct point only a translation is fitted.
    pub fn fit(from: &[DVec3], to: &[DVec3]) -> Option<Midsagittal> {
        let n = from.len().min(to.len());
        if n == 0 {
            return None;
        }
        let cf = from[..n].iter().copied().sum::<DVec3>() / n as f64;
        let ct = to[..n].iter().copied().sum::<DVec3>() / n as f64;
        // Complex-number form: a = (z + i y) of EMA, b = (z + i y) of model.
        let (mut re, mut im, mut var) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (az, ay) = (from[i].x - cf.x, from[i].y - cf.y);
            let (bz, by) = (to[i].z - ct.z, to[i].y - ct.y);
            re += az * bz + ay * by;
            im += az * by - ay * bz;
            var += az * az + ay * ay;
        }
        let angle = if var > 1e-6 { im.atan2(re) } else { 0.0 };
        let m = Midsagittal {
            angle,
            ty: 0.0,
            tz: 0.0,
        };
        let c = m.apply(cf);
        Some(Midsagittal {
            angle,
            ty: ct.y - c.y,
            tz: ct.z - c.z,
        })
    }
}

/// Which frames (at `rate` Hz, `n` frames) lie outside silent pauses of `labels`.
pub fn speech_frames(labels: &Timeline, rate: f64, n: usize) -> Vec<bool> {
    (0..n)
        .map(|i| {
            let t = i as f64 / rate;
            !labels
                .segments()
                .iter()
                .any(|s| s.is_pause() && t >= s.start && t < s.end)
                && t < labels.end()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_a_known_similarity() {
        let rot = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.2, 0.5);
        let truth = Similarity {
            rotation: rot,
            scale: 1.08,
            translation: DVec3::new(5.0, -3.0, 12.0),
        };
        let pts: Vec<DVec3> = (0..6)
            .map(|i| DVec3::new(i as f64, (i * i) as f64 * 0.5, (i as f64).sin() * 4.0))
            .collect();
        let to: Vec<DVec3> = pts.iter().map(|&p| truth.apply(p)).collect();
        let t = kabsch(&pts, &to, true).unwrap();
        assert!((t.scale - 1.08).abs() < 1e-9);
        assert!((t.rotation - rot)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-9));
        let rigid = kabsch(
            &pts,
            &pts.iter().map(|&p| rot * p).collect::<Vec<_>>(),
            false,
        );
        assert!((rigid.unwrap().rotation - rot)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-9));
        let back = truth.inverse().apply(truth.apply(pts[3]));
        assert!((back - pts[3]).length() < 1e-9);
    }

    #[test]
    fn midsagittal_fit_recovers_a_rotation() {
        let m = Midsagittal {
            angle: 0.2,
            ty: 3.0,
            tz: -40.0,
        };
        let from: Vec<DVec3> = (0..5)
            .map(|i| DVec3::new(i as f64 * 3.0, (i as f64).cos() * 5.0, 0.0))
            .collect();
        let to: Vec<DVec3> = from.iter().map(|&p| m.apply(p)).collect();
        let f = Midsagittal::fit(&from, &to).unwrap();
        assert!((f.angle - 0.2).abs() < 1e-9 && (f.ty - 3.0).abs() < 1e-9);
    }

    #[test]
    fn low_pass_keeps_slow_and_removes_fast() {
        let dt = 1.0 / 200.0;
        let sig: Vec<Option<f64>> = (0..400)
            .map(|i| {
                let t = i as f64 * dt;
                Some(
                    (2.0 * std::f64::consts::PI * 2.0 * t).sin()
                        + (2.0 * std::f64::consts::PI * 80.0 * t).sin(),
                )
            })
            .collect();
        let f = low_pass(&sig, dt, 20.0, 40);
        for (i, v) in f.iter().enumerate().skip(60).take(280) {
            let t = i as f64 * dt;
            let slow = (2.0 * std::f64::consts::PI * 2.0 * t).sin();
            assert!((v.unwrap() - slow).abs() < 0.02, "{i}");
        }
    }
}
