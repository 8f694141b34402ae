//! The per-frame fit (section 4.3, eq. 12): which parameters the points can see, and every
//! speech frame of an utterance fitted, warm-started from the one before.

use glam::DVec3;

use super::objective::{Objective, Target, Weights};
use super::optimiser::{Optimiser, Settings};
use super::session::{Prepared, Session};
use super::simulate::MARKER_RATE;
use super::sparse::SparseModel;
use crate::error::Result;
use crate::model::{Model, VirtualMarker};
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

/// A parameter that moves the points by less than this over its range (mm; see
/// [`observable`]) is not fitted: twice the accuracy of the measurements, about 0.5 mm for an
/// EMA coil (Yunusova, Green and Mefferd 2009, J. Speech Lang. Hear. Res. 52, 547–555: the
/// AG500's error within its central volume) and for a motion-capture marker (the simulator's
/// noise RMS is that too).
pub const OBSERVABLE_MM: f64 = 1.0;

/// Which parameters the points can see, among those fitting may move ([`Objective::fitted`]:
/// not the expression channels): those whose range (a tongue parameter's soft interval of eq.
/// 11, which its prior keeps it near; any other's hard limits) moves the points, to first order
/// at the reference pose, by at least [`OBSERVABLE_MM`] (the root-sum-square over all points, a
/// coil's midsagittal components only). The others stay at their reference values: the jaw's
/// lateral shift with coils alone (0.02–0.2 mm per unit: up to 0.4 mm over its range). The test
/// is absolute, not relative to the strongest parameter: the jaw's opening moves 25 face markers
/// and every coil (80–90 mm per unit over all of them), the tongue's components only the three
/// tongue coils (1–12 mm per unit), so a tongue component seen 3 mm by the coils is as
/// observable as any.
pub fn observable(objective: &Objective, y_ref: &[f64], planar: &[bool]) -> Vec<bool> {
    let mut st = super::sparse::SparseState::default();
    objective.sparse.eval(y_ref, true, &mut st);
    let np = y_ref.len();
    (0..np)
        .map(|k| {
            let mut n = 0.0;
            for (i, &pl) in planar.iter().enumerate() {
                let mut d = st.dq.get(i * np + k).copied().unwrap_or_default();
                if pl {
                    d.x = 0.0;
                }
                n += d.length_squared();
            }
            let (lo, hi) = objective
                .ranges
                .get(k)
                .copied()
                .flatten()
                .unwrap_or(objective.hard[k]);
            let fitted = objective.fitted.get(k).copied().unwrap_or(true);
            fitted && n.sqrt() * (hi - lo) >= OBSERVABLE_MM
        })
        .collect()
}

/// `now` ([`observable`] for a session's current attachments) with every parameter `before`
/// marks kept free: a coil re-attached while a parameter was held goes where that parameter
/// moves it least (seed 4 of the realistic simulator: the body coil re-attached 3 mm forward,
/// where `tongue_body_raise` moves it 0.3 mm per unit against 1.9 where the data put it), which
/// would hold the parameter for good; what the session's first attachments could see stays
/// fitted.
pub fn still_observable(mut now: Vec<bool>, before: Option<&[bool]>) -> Vec<bool> {
    if let Some(b) = before {
        for (f, &was) in now.iter_mut().zip(b) {
            *f |= was;
        }
    }
    now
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
    let mut obj = Objective::new(&session.model, sparse, &session.y_ref, weights);
    if !sees_mandible(&session.model, markers) {
        for (k, p) in session.model.parameters.iter().enumerate() {
            if NEEDS_MANDIBLE.contains(&p.name.as_str()) {
                obj.fitted[k] = false;
            }
        }
    }
    obj
}

/// Parameters fitted only where a point follows the mandible as a rigid body (see
/// [`sees_mandible`]): the jaw's forward glide moves the lower lip and the tongue as their own
/// protrusion and advance do, so with only lip and tongue coils the fit spends it on them
/// (measured on the real development utterance without its jaw coil: `jaw_thrust` at a hard
/// limit in 15 % of the frames, `tongue_tip_raise` r 0.60 with the tip coil's height). Held at
/// the reference value, reported as held.
pub const NEEDS_MANDIBLE: [&str; 1] = ["jaw_thrust"];

/// Whether some point follows the mandible: a coil on the lower teeth (jaw or molar coil) or a
/// face marker (the chin and jaw line move with it), anything that is not an EMA coil.
pub fn sees_mandible(model: &Model, markers: &[VirtualMarker]) -> bool {
    let teeth = model.mesh_index("lower_teeth");
    markers
        .iter()
        .any(|m| Some(m.mesh) == teeth || !super::recording::COIL_NAMES.contains(&m.name.as_str()))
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
    use crate::model::{DisplacementField, Model};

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

    /// The objective of `model`'s two linear markers at the zero pose, and that pose.
    fn zero_pose_objective(model: &Model) -> (Objective, Vec<f64>) {
        let markers = linear_markers(model);
        let y = vec![0.0; model.parameters.len()];
        let obj = Objective::new(
            model,
            SparseModel::new(model, &markers),
            &y,
            Weights::default(),
        );
        (obj, y)
    }

    #[test]
    fn observable_sees_what_moves_the_points_and_a_coil_sees_no_lateral_motion() {
        let mut model = linear_model();
        // Parameter 2 moves both triangles sideways (x) and 0.1 up per unit, as the jaw's
        // lateral shift moves its coil: a face marker sees it (3 mm over its range), a
        // midsagittal coil does not (0.28 mm).
        model.displacements.push(DisplacementField {
            name: "side".into(),
            param: 2,
            mesh: 0,
            vertices: (0..6).collect(),
            deltas: vec![Vec3::new(1.5, 0.1, 0.0); 6],
        });
        let (obj, y) = zero_pose_objective(&model);
        let mut want = vec![false; y.len()];
        want[..3].fill(true);
        assert_eq!(observable(&obj, &y, &[false, false]), want);
        want[2] = false;
        assert_eq!(observable(&obj, &y, &[true, true]), want);
        // What the first attachments saw stays fitted.
        let before: Vec<bool> = (0..y.len()).map(|k| k == 2).collect();
        want[2] = true;
        assert_eq!(
            still_observable(observable(&obj, &y, &[true, true]), Some(&before)),
            want
        );
    }

    #[test]
    fn a_tongue_component_far_weaker_than_the_jaw_is_observable_over_its_range() {
        let mut model = linear_model();
        // Parameter 1 (the jaw's opening, say) moves both points 60 mm per unit; the tongue's
        // `tongue_dorsum_raise` (index 8, soft interval [-1, 1]) 0.6 mm: 1 % of it (the old
        // relative test, 2 % of the strongest, held it), 1.7 mm over its interval, above the
        // measurements' accuracy. A tongue component that moves them 0.3 mm (0.85 mm over its
        // interval) is held.
        for (param, dy) in [(1, 60.0), (8, 0.6), (9, 0.3)] {
            model.displacements.push(DisplacementField {
                name: format!("up{param}"),
                param,
                mesh: 0,
                vertices: (0..6).collect(),
                deltas: vec![Vec3::new(0.0, dy, 0.0); 6],
            });
        }
        let (obj, y) = zero_pose_objective(&model);
        let free = observable(&obj, &y, &[true, true]);
        assert!(free[0] && free[1] && free[8], "{free:?}");
        assert!(!free[9] && !free[2], "{free:?}");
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

    #[test]
    fn the_jaw_glide_needs_a_point_on_the_mandible() {
        let model = Model::default_head();
        let on = |name: &str, mesh: &str| VirtualMarker {
            name: name.into(),
            mesh: model.mesh_index(mesh).unwrap(),
            vertices: [0, 1, 2],
            coords: [0.0; 3],
        };
        let lips_and_tongue = vec![
            on("upper_lip", "skin"),
            on("lower_lip", "skin"),
            on("tongue_tip", "tongue"),
            on("tongue_body", "tongue"),
        ];
        assert!(!sees_mandible(&model, &lips_and_tongue));
        let mut with_jaw = lips_and_tongue.clone();
        with_jaw.push(on("lower_incisor", "lower_teeth"));
        assert!(sees_mandible(&model, &with_jaw));
        let mut with_face = lips_and_tongue.clone();
        with_face.push(on("chin", "skin"));
        assert!(sees_mandible(&model, &with_face));
    }
}
