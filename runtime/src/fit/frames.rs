//! The per-frame fit (section 4.3, eq. 12): which parameters the points can see, and every
//! speech frame of an utterance fitted, warm-started from the one before.

use glam::DVec3;

use super::objective::{Objective, Target, Weights};
use super::optimiser::{Optimiser, Settings};
use super::session::{Prepared, Session};
use super::simulate::MARKER_RATE;
use super::sparse::SparseModel;
use crate::error::Result;
use crate::model::VirtualMarker;
use crate::track::Track;

/// The fitted trajectory and per-frame residuals of one utterance.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// Parameters at the marker rate.
    pub track: Track,
    /// Mean residual per frame over all points, mm (NaN in pauses).
    pub residual: Vec<f64>,
    /// Mean residual per frame over the measured face markers only, mm (NaN in pauses or
    /// without markers).
    pub marker_residual: Vec<f64>,
    /// Frames fitted.
    pub frames_fitted: usize,
    /// LM iterations over all frames.
    pub iterations: usize,
    /// Model evaluations over all frames (trial steps included).
    pub evaluations: usize,
    /// Per point: the sum of its residuals (mm) and the number of frames it was present.
    pub per_point: Vec<(f64, usize)>,
    /// Per point: the sums of its residual vectors (model minus data, model axes: `x` lateral,
    /// `y` up, `z` forward; a coil's `x` is 0) and of their squared components, over the same
    /// frames as `per_point`: whether a residual is a constant offset or a motion the model
    /// does not make, and along which axis.
    pub per_point_offset: Vec<(DVec3, DVec3)>,
    /// `point_residual[i][k]`: point `k`'s residual at frame `i`, mm (NaN where not fitted or
    /// missing; a coil's midsagittal components only).
    pub point_residual: Vec<Vec<f64>>,
}

/// A parameter whose Jacobian (over all points, a coil's midsagittal components only) is below
/// this fraction of the largest parameter's is not fitted.
pub const OBSERVABLE: f64 = 0.02;

/// Which parameters the points can see at the reference pose (see [`OBSERVABLE`]) among those
/// fitting may move ([`Objective::fitted`]: not the expression channels). The others
/// (the jaw's lateral shift with coils alone, which moves them 0.2 mm per unit against the jaw
/// opening's 34) stay at their reference values.
pub fn observable(objective: &Objective, y_ref: &[f64], planar: &[bool]) -> Vec<bool> {
    let mut st = super::sparse::SparseState::default();
    objective.sparse.eval(y_ref, true, &mut st);
    let np = y_ref.len();
    let norms: Vec<f64> = (0..np)
        .map(|k| {
            let mut n = 0.0;
            for (i, &pl) in planar.iter().enumerate() {
                let mut d = st.dq.get(i * np + k).copied().unwrap_or_default();
                if pl {
                    d.x = 0.0;
                }
                n += d.length_squared();
            }
            n.sqrt()
        })
        .collect();
    // The largest among the fitted parameters only: the expression channels (the head's
    // rotation moves every point far more per unit) must not raise the bar.
    let fitted = |k: usize| objective.fitted.get(k).copied().unwrap_or(true);
    let top = (0..np)
        .filter(|&k| fitted(k))
        .map(|k| norms[k])
        .fold(0.0, f64::max);
    (0..np)
        .map(|k| norms[k] > OBSERVABLE * top && fitted(k))
        .collect()
}

/// Fits every speech frame of `p`, warm-started from the previous frame (from `y_ref` at the
/// start) moved on at its velocity; pause frames hold the last value. Only the parameters
/// `free` marks are fitted (see [`observable`]); the others stay at their reference values.
pub fn fit_utterance(
    session: &Session,
    objective: &Objective,
    optimiser: &mut Optimiser,
    p: &Prepared,
    free: &[bool],
    mut progress: impl FnMut(),
) -> Result<Fitted> {
    let mut track = Track::new(
        session
            .model
            .parameters
            .iter()
            .map(|q| q.name.clone())
            .collect(),
        MARKER_RATE,
        0.0,
    )?;
    let mut y = session.y_ref.clone();
    let mut yf = vec![0.0f32; y.len()];
    let mut residual = Vec::with_capacity(p.points.len());
    let mut marker_residual = Vec::with_capacity(p.points.len());
    let mut targets: Vec<Target> = Vec::new();
    let mut fitted = 0;
    let mut iterations = 0;
    let mut evaluations = 0;
    let mut per_point = vec![(0.0, 0usize); p.names.len()];
    let mut per_point_offset = vec![(DVec3::ZERO, DVec3::ZERO); p.names.len()];
    let mut point_residual = Vec::with_capacity(p.points.len());
    let mut last: Option<Vec<f64>> = None;
    for (i, row) in p.points.iter().enumerate() {
        if !p.speech[i] {
            last = None;
        }
        if p.speech[i] {
            targets.clear();
            targets.extend(
                row.iter()
                    .zip(&p.planar)
                    .map(|(p, &planar)| Target { p: *p, planar }),
            );
            // Warm start: the previous frame's solution moved on at its velocity (when the
            // frame before it was fitted too), within the hard limits.
            let start = y.clone();
            if let Some(prev) = &last {
                for (k, v) in y.iter_mut().enumerate() {
                    let (lo, hi) = objective.hard[k];
                    *v = (2.0 * *v - prev[k]).clamp(lo, hi);
                }
            }
            let r = optimiser.fit_frame(objective, &targets, &mut y, Some(free));
            last = Some(start);
            residual.push(r.mean_residual);
            iterations += r.iterations;
            evaluations += r.evaluations;
            // The face-marker residual against the measured (unfiltered) positions.
            let (mut s, mut n) = (0.0, 0usize);
            for (k, m) in p.measured[i].iter().enumerate() {
                if let Some(m) = m {
                    s += (optimiser.markers()[k] - *m).length();
                    n += 1;
                }
            }
            let mut pr = vec![f64::NAN; p.names.len()];
            for (k, t) in targets.iter().enumerate() {
                if let Some(r) = Objective::residual(optimiser.markers()[k], t) {
                    per_point[k].0 += r.length();
                    per_point[k].1 += 1;
                    per_point_offset[k].0 += r;
                    per_point_offset[k].1 += r * r;
                    pr[k] = r.length();
                }
            }
            point_residual.push(pr);
            marker_residual.push(if n > 0 { s / n as f64 } else { f64::NAN });
            fitted += 1;
            progress();
        } else {
            residual.push(f64::NAN);
            marker_residual.push(f64::NAN);
            point_residual.push(vec![f64::NAN; p.names.len()]);
        }
        for (o, v) in yf.iter_mut().zip(&y) {
            *o = *v as f32;
        }
        track.push_frame(&yf)?;
    }
    Ok(Fitted {
        track,
        residual,
        marker_residual,
        frames_fitted: fitted,
        iterations,
        evaluations,
        per_point,
        per_point_offset,
        point_residual,
    })
}

/// The objective of a session for its virtual markers (`w_vol`, `w_range` from `weights`).
pub fn objective(session: &Session, markers: &[VirtualMarker], weights: Weights) -> Objective {
    let sparse = SparseModel::new(&session.model, markers);
    Objective::new(&session.model, sparse, &session.y_ref, weights)
}

/// A default optimiser.
pub fn optimiser() -> Optimiser {
    Optimiser::new(Settings::default())
}

#[cfg(test)]
pub(crate) mod tests {
    use glam::Vec3;

    use super::*;
    use crate::fit::optimiser::tests::{linear_markers, linear_model};
    use crate::model::DisplacementField;

    /// A fit that is only its track (no residuals).
    pub(crate) fn fitted(track: Track) -> Fitted {
        Fitted {
            frames_fitted: track.len(),
            track,
            residual: Vec::new(),
            marker_residual: Vec::new(),
            iterations: 0,
            evaluations: 0,
            per_point: Vec::new(),
            per_point_offset: Vec::new(),
            point_residual: Vec::new(),
        }
    }

    #[test]
    fn observable_sees_what_moves_the_points_and_a_coil_sees_no_lateral_motion() {
        let mut model = linear_model();
        // Parameter 2 moves both triangles sideways only (x): a face marker sees it, a
        // midsagittal coil does not.
        model.displacements.push(DisplacementField {
            name: "side".into(),
            param: 2,
            mesh: 0,
            vertices: (0..6).collect(),
            deltas: vec![Vec3::new(1.5, 0.0, 0.0); 6],
        });
        let markers = linear_markers(&model);
        let y = vec![0.0; model.parameters.len()];
        let obj = Objective::new(
            &model,
            SparseModel::new(&model, &markers),
            &y,
            Weights::default(),
        );
        let mut want = vec![false; y.len()];
        want[..3].fill(true);
        assert_eq!(observable(&obj, &y, &[false, false]), want);
        want[2] = false;
        assert_eq!(observable(&obj, &y, &[true, true]), want);
    }

    #[test]
    fn the_residual_offsets_say_along_which_axis_a_point_is_missed() {
        // Point b's data are off the model by ±0.8 (1, 0, 1) in turn: a direction neither
        // parameter moves the points in (orthogonal to both Jacobian columns), so the fit
        // stays exact for a and leaves b's offset whole, with mean 0 and RMS 0.8 along x, z.
        let session = crate::fit::attach::tests::session(linear_model());
        let model = &session.model;
        let markers = linear_markers(model);
        let mut pose = model.rest_pose();
        let mut points = Vec::new();
        for i in 0..12 {
            let mut y = vec![0.0f32; model.parameters.len()];
            y[0] = 0.3 * (i as f32 * 0.5).sin();
            y[1] = 0.2 * (i as f32 * 0.3).cos();
            model.deform(&y, &mut pose);
            let off = if i % 2 == 0 { 0.8 } else { -0.8 } * DVec3::new(1.0, 0.0, 1.0);
            points.push(vec![
                Some(markers[0].position(&pose).as_dvec3()),
                Some(markers[1].position(&pose).as_dvec3() + off),
            ]);
        }
        let p = Prepared {
            names: vec!["a".into(), "b".into()],
            planar: vec![false, false],
            measured: vec![Vec::new(); 12],
            speech: vec![true; 12],
            bilabial: vec![false; 12],
            points,
        };
        let obj = objective(&session, &markers, Weights::default());
        let free: Vec<bool> = (0..model.parameters.len()).map(|k| k < 2).collect();
        let f = fit_utterance(&session, &obj, &mut optimiser(), &p, &free, || {}).unwrap();
        let n = f.per_point[1].1 as f64;
        assert_eq!(n, 12.0);
        let (sum, sq) = f.per_point_offset[1];
        let (mean, rms) = (sum / n, (sq / n).map(f64::sqrt));
        assert!(mean.length() < 0.05, "mean {mean}");
        for (got, want) in [(rms.x, 0.8), (rms.y, 0.0), (rms.z, 0.8)] {
            assert!((got - want).abs() < 0.05, "rms {rms}");
        }
        let (sa, qa) = f.per_point_offset[0];
        assert!(sa.length() < 0.1 && qa.length() < 0.1, "a: {sa} {qa}");
    }
}
