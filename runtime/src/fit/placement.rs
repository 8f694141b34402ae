//! The EMA placement and the speaker's differences from the model: the EMA's midsagittal
//! placement at alignment, and its search with the jaw pivot, the motion gains and the tongue's
//! scale (coils attached from the data).

use glam::DVec3;

use super::attach::{
    coil_site_candidates, point_landmark, point_mesh, refine_coils, virtual_markers,
};
use super::frames::{fit_utterance, objective, observable, optimiser, Fitted};
use super::objective::Weights;
use super::preprocess::Midsagittal;
use super::recording::EmaRecording;
use super::session::{frame_index, scale_model, Prepared, Recording, Session};
use crate::error::Result;
use crate::model::Model;
use crate::model::VirtualMarker;

/// The model with its tongue scaled by `k` about its root vertex (a per-session tongue
/// length: the speaker's tongue is longer or shorter than the model's).
pub fn scale_tongue(model: &Model, k: f32) -> Model {
    let mut m = model.clone();
    let Some(t) = m.tongue else {
        return m;
    };
    let c = m.meshes[t.mesh].positions[t.root_vertex as usize];
    for p in &mut m.meshes[t.mesh].positions {
        *p = c + (*p - c) * k;
    }
    for f in m.displacements.iter_mut().filter(|f| f.mesh == t.mesh) {
        for d in &mut f.deltas {
            *d *= k;
        }
    }
    m
}

/// The model with the pivot of every rotation driven by `jaw_open` moved by `(0, dy, dz)` mm
/// (the speaker's condyle is not where the model's is).
pub fn move_jaw_pivot(model: &Model, dy: f32, dz: f32) -> Model {
    let mut m = model.clone();
    let Ok(k) = m.param_index("jaw_open") else {
        return m;
    };
    for j in &mut m.joints {
        for mo in &mut j.motions {
            if let crate::model::Motion::Rotation { param, pivot, .. } = mo {
                if *param == k {
                    pivot.y += dy;
                    pivot.z += dz;
                }
            }
        }
    }
    m
}

/// The model with the displacement fields of every parameter of `group` scaled by `k` (the
/// speaker's lips or tongue move further per unit than the model's).
pub fn scale_group(model: &Model, group: crate::model::ParamGroup, k: f32) -> Model {
    let mut m = model.clone();
    let params: Vec<usize> = (0..m.parameters.len())
        .filter(|&i| m.parameters[i].group == group)
        .collect();
    for f in m
        .displacements
        .iter_mut()
        .filter(|f| params.contains(&f.param))
    {
        for d in &mut f.deltas {
            *d *= k;
        }
    }
    m
}

/// Gains of the lip and of the tongue displacement fields [`search_placement`] tries.
pub const MOTION_GAINS: [f64; 7] = [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0];

/// Moves of the jaw pivot (mm, up and forward) [`search_placement`] tries.
pub const JAW_PIVOT_MOVES: [f64; 7] = [-12.0, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0];

/// `place` rotated by `angle` radians about the model point `c` (midsagittal `y`, `z`).
fn rotate_place(place: Midsagittal, angle: f64, c: DVec3) -> Midsagittal {
    let (s, co) = angle.sin_cos();
    let (z, y) = (place.tz - c.z, place.ty - c.y);
    Midsagittal {
        angle: place.angle + angle,
        tz: co * z - s * y + c.z,
        ty: s * z + co * y + c.y,
    }
}

/// Rotations (degrees) of the EMA placement [`search_placement`] tries in its first round.
pub const PLACEMENT_ANGLES: [f64; 9] = [-16.0, -12.0, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0, 16.0];

/// Tongue scales [`search_placement`] tries.
pub const TONGUE_SCALES: [f64; 9] = [0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2];

/// Finer steps (degrees) about the best rotation [`search_placement`] tries after each sweep.
const FINE_ANGLES: [f64; 6] = [-6.0, -3.0, -1.5, 1.5, 3.0, 6.0];

/// One quantity [`search_placement`] estimates, with its Gaussian prior: the speaker differs
/// from the model by about `sd` (one standard deviation) around `mean`.
#[derive(Debug, Clone, Copy)]
pub struct Prior {
    /// Name (as in the report).
    pub name: &'static str,
    /// Unit of the value ("" for a ratio).
    pub unit: &'static str,
    /// Prior mean (the model's own value).
    pub mean: f64,
    /// Prior standard deviation.
    pub sd: f64,
    /// The search's range: its smallest and largest candidate.
    pub range: (f64, f64),
    /// Why this width.
    pub why: &'static str,
}

/// The priors of [`search_placement`]'s quantities, in [`PlacementEstimate::values`] order.
/// Widths are anatomical arguments, not fitted (docs/recordings.md):
pub const PRIORS: [Prior; 6] = [
    Prior {
        name: "rotation",
        unit: "deg",
        mean: 0.0,
        sd: 6.0,
        range: (-16.0, 16.0),
        why: "the head-fixed reference coils place the EMA; with one reference coil its axes are \
              the occlusal plane's, whose angle to the Frankfort plane varies about ±5° among adults",
    },
    Prior {
        name: "tongue_scale",
        unit: "",
        mean: 1.0,
        sd: 0.1,
        range: (0.8, 1.2),
        why: "adult tongue (and oral cavity) length differs by about ±10 % between speakers, \
              most of it between women and men",
    },
    Prior {
        name: "jaw_pivot_up",
        unit: "mm",
        mean: 0.0,
        sd: 5.0,
        range: (-12.0, 12.0),
        why: "the condyle's place relative to the incisors differs by a few mm between adults, and \
              the condyle's forward glide in speech moves the effective pivot by a few mm more",
    },
    Prior {
        name: "jaw_pivot_forward",
        unit: "mm",
        mean: 0.0,
        sd: 5.0,
        range: (-12.0, 12.0),
        why: "as for jaw_pivot_up",
    },
    Prior {
        name: "lip_gain",
        unit: "",
        mean: 1.0,
        sd: 0.25,
        range: (0.5, 2.0),
        why: "the model's lips move 4-9 mm per unit of a lip parameter, the span of real lip coil \
              excursions in speech (a few mm to about 10 mm): a speaker's lips should not need \
              more than a quarter more or less",
    },
    Prior {
        name: "tongue_gain",
        unit: "",
        mean: 1.0,
        sd: 0.25,
        range: (0.5, 2.0),
        why: "the model's tongue points move 5-12 mm per unit, as real tongue coils do between \
              vowels; the tongue's size is the tongue scale's business",
    },
];

/// Millimetres of [`placement_score`] per squared prior standard deviation (the MAP estimate's
/// prior term, `PRIOR_COST · Σ zᵢ²`): moving a quantity by 2 sd must buy 0.2 mm of mean coil
/// residual. A design choice, not fitted.
pub const PRIOR_COST: f64 = 0.05;

/// What [`search_placement`] estimated, with how far each quantity moved from its prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementEstimate {
    /// In [`PRIORS`] order: the EMA placement's rotation about the upper incisor (degrees), the
    /// tongue scale, the jaw pivot's move up and forward (mm), the lip and the tongue gains.
    pub values: [f64; 6],
    /// The score (mm), the prior term included.
    pub score: f64,
    /// The prior term of the score, mm.
    pub prior_cost: f64,
}

impl PlacementEstimate {
    /// How far each value moved from its prior mean, in prior standard deviations.
    pub fn moved_sd(&self) -> [f64; 6] {
        std::array::from_fn(|i| (self.values[i] - PRIORS[i].mean) / PRIORS[i].sd)
    }

    /// Which values sit at an edge of the search's range (the data wanted more than the range
    /// allows, or the prior could not hold it).
    pub fn at_edge(&self) -> [bool; 6] {
        std::array::from_fn(|i| {
            let (lo, hi) = PRIORS[i].range;
            let v = self.values[i];
            v <= lo + 1e-9 || v >= hi - 1e-9
        })
    }

    /// Warnings: a value at its range's edge, or more than 2 prior standard deviations out.
    pub fn warnings(&self) -> Vec<String> {
        let (z, edge) = (self.moved_sd(), self.at_edge());
        let mut out = Vec::new();
        for (i, p) in PRIORS.iter().enumerate() {
            if edge[i] {
                out.push(format!(
                    "placement search: {} = {:.2}{} sits at the edge of its range [{}, {}]: \
                     the data ask for more than the search allows (check the coil placement \
                     and the channel mapping)",
                    p.name, self.values[i], p.unit, p.range.0, p.range.1
                ));
            } else if z[i].abs() > 2.0 {
                out.push(format!(
                    "placement search: {} = {:.2}{} is {:+.1} prior standard deviations from {}",
                    p.name, self.values[i], p.unit, z[i], p.mean
                ));
            }
        }
        out
    }

    /// The prior term for `values`, mm.
    pub fn prior_cost_of(values: &[f64; 6]) -> f64 {
        PRIOR_COST
            * values
                .iter()
                .zip(&PRIORS)
                .map(|(v, p)| ((v - p.mean) / p.sd).powi(2))
                .sum::<f64>()
    }
}

/// Millimetres of score per unit fraction of frames at a hard limit (not the neutral one), in
/// [`search_placement`]'s score.
pub const SATURATION_COST: f64 = 10.0;

/// How well a session fits with its current placement and tongue: the mean over the coils of
/// their mean residual (mm) plus [`SATURATION_COST`] times the summed fraction of frames at a
/// hard limit other than a neutral one, after `rounds` rounds of coil refinement, on about
/// `max_frames` frames.
fn placement_score(
    session: &Session,
    recs: &[Recording],
    weights: Weights,
    rounds: usize,
    max_frames: usize,
) -> Result<f64> {
    let mut prepared = recs
        .iter()
        .map(|r| session.prepare(r))
        .collect::<Result<Vec<_>>>()?;
    thin(&mut prepared, max_frames);
    let r = session.reference.0;
    let mut markers = virtual_markers(session, &prepared[r])?;
    let mut fitted = Vec::new();
    for pass in 0..=rounds {
        if pass > 0 {
            markers = refine_coils(session, &prepared, &fitted, &markers);
        }
        fitted = fit_all(session, &prepared, &markers, weights)?;
    }
    let coils = coil_score(&prepared[r].planar, &fitted);
    let model = &session.model;
    let (mut sat, mut frames) = (0.0, 0usize);
    for (p, f) in prepared.iter().zip(&fitted) {
        for (i, _) in p
            .speech
            .iter()
            .enumerate()
            .take(f.track.len())
            .filter(|(_, &s)| s)
        {
            frames += 1;
            for (&v, q) in f.track.frame(i).iter().zip(&model.parameters) {
                let tol = 1e-3 * (q.hard_max - q.hard_min);
                if (v <= q.hard_min + tol && q.hard_min != q.neutral)
                    || (v >= q.hard_max - tol && q.hard_max != q.neutral)
                {
                    sat += 1.0;
                }
            }
        }
    }
    Ok(coils + SATURATION_COST * sat / frames.max(1) as f64)
}

/// Keeps about `max_frames` of the speech frames of `prepared` (every n-th).
fn thin(prepared: &mut [Prepared], max_frames: usize) {
    let total: usize = prepared
        .iter()
        .map(|p| p.speech.iter().filter(|&&s| s).count())
        .sum();
    let step = total.div_ceil(max_frames.max(1)).max(1);
    for p in prepared {
        for (n, s) in p.speech.iter_mut().filter(|s| **s).enumerate() {
            *s = n % step == 0;
        }
    }
}

/// Every utterance fitted with `markers`.
fn fit_all(
    session: &Session,
    prepared: &[Prepared],
    markers: &[VirtualMarker],
    weights: Weights,
) -> Result<Vec<Fitted>> {
    let obj = objective(session, markers, weights);
    let free = observable(&obj, &session.y_ref, &prepared[session.reference.0].planar);
    let mut opt = optimiser();
    prepared
        .iter()
        .map(|p| fit_utterance(session, &obj, &mut opt, p, &free, || {}))
        .collect()
}

/// The coils' part of a search score: the mean over the coils of their mean residual (mm),
/// plus twice every coil's excess over 1.8 mm.
fn coil_score(planar: &[bool], fitted: &[Fitted]) -> f64 {
    let (mut res, mut nc, mut over) = (0.0, 0usize, 0.0);
    for (k, _) in planar.iter().enumerate().filter(|(_, &p)| p) {
        let (s, c) = fitted.iter().fold((0.0, 0usize), |a, f| {
            (a.0 + f.per_point[k].0, a.1 + f.per_point[k].1)
        });
        if c > 0 {
            res += s / c as f64;
            over += (s / c as f64 - 1.8).max(0.0);
            nc += 1;
        }
    }
    res / nc.max(1) as f64 + 2.0 * over
}

/// Frames [`search_coil_sites`] fits each candidate on.
pub const COIL_SEARCH_FRAMES: usize = 200;

/// The multi-start search for the tongue coils' sites: for each tongue coil in turn, every
/// re-attachment [`coil_site_candidates`] offers along its midsagittal strip (a 1-D search
/// over the tongue's length, from the fitted motion), the session refitted with it (about
/// [`COIL_SEARCH_FRAMES`] frames of every utterance), and the one whose coils fit best
/// ([`coil_score`]) kept. Two sweeps over the coils. A coil refined from one start settles
/// where the fit made for its wrong site agrees with it; refitting each candidate does not.
pub fn search_coil_sites(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
    weights: Weights,
) -> Result<Vec<VirtualMarker>> {
    let mut sub = prepared.to_vec();
    thin(&mut sub, COIL_SEARCH_FRAMES);
    let planar = &prepared[session.reference.0].planar;
    let mut best = markers.to_vec();
    let mut cands = coil_site_candidates(session, prepared, fitted, &best);
    let mut best_fit = fit_all(session, &sub, &best, weights)?;
    let mut best_score = coil_score(planar, &best_fit);
    for sweep in 0..2 {
        if sweep > 0 {
            cands = coil_site_candidates(session, &sub, &best_fit, &best);
        }
        for (k, list) in cands.iter().enumerate() {
            for c in list {
                let mut t = best.clone();
                t[k] = c.clone();
                let f = fit_all(session, &sub, &t, weights)?;
                let sc = coil_score(planar, &f);
                if sc < best_score {
                    (best, best_fit, best_score) = (t, f, sc);
                }
            }
        }
    }
    Ok(best)
}

/// Estimates, for a session with coils attached from the data, the rotation of the EMA
/// placement about the upper incisor (EMA alone: the EMA's axes need not be the model's), the
/// jaw pivot ([`JAW_PIVOT_MOVES`]), the lip (EMA alone) and tongue motion gains
/// ([`MOTION_GAINS`]) and the tongue's scale ([`TONGUE_SCALES`]): the MAP estimate, the
/// combination with the least [`placement_score`] plus the prior term
/// ([`PlacementEstimate::prior_cost_of`], [`PRIORS`]), by coordinate descent (the angles, then
/// two sweeps over the others and finer angles). Returns the session with them applied.
pub fn search_placement(
    session: Session,
    recs: &[Recording],
    weights: Weights,
    rounds: usize,
) -> Result<Session> {
    let Some(base) = session.ema_place else {
        return Ok(session);
    };
    let model0 = session.model.clone();
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut pose = model0.rest_pose();
    model0.deform(&yf, &mut pose);
    let centre = model0
        .landmark("upper_incisor_tip")
        .map(|at| {
            let mut p = model0.position(&pose, at).as_dvec3();
            p.x = 0.0;
            p
        })
        .unwrap_or(DVec3::ZERO);
    // With markers every candidate fits the 25 face points too: fewer frames.
    let markers = recs.iter().any(|r| r.markers.is_some());
    let frames = if markers { 200 } else { 600 };
    // [angle, tongue scale, pivot dy, pivot dz, lip gain, tongue gain]
    let with = |v: &[f64; 6]| -> Session {
        let mut s = session.clone();
        s.ema_place = Some(rotate_place(base, v[0].to_radians(), centre));
        let mut m = if v[1] != 1.0 {
            scale_tongue(&model0, v[1] as f32)
        } else {
            model0.clone()
        };
        if v[2] != 0.0 || v[3] != 0.0 {
            m = move_jaw_pivot(&m, v[2] as f32, v[3] as f32);
        }
        if v[4] != 1.0 {
            m = scale_group(&m, crate::model::ParamGroup::Lips, v[4] as f32);
        }
        if v[5] != 1.0 {
            m = scale_group(&m, crate::model::ParamGroup::Tongue, v[5] as f32);
        }
        s.model = m;
        s.tongue_scale = v[1];
        s.jaw_pivot_move = (v[2], v[3]);
        s.motion_gains = (v[4], v[5]);
        s
    };
    let neutral = PRIORS.map(|p| p.mean);
    let mut best = (f64::INFINITY, neutral);
    let try_one = |v: [f64; 6], best: &mut (f64, [f64; 6])| -> Result<()> {
        let sc = placement_score(&with(&v), recs, weights, rounds, frames)?
            + PlacementEstimate::prior_cost_of(&v);
        if sc < best.0 {
            *best = (sc, v);
        }
        Ok(())
    };
    let set = |b: [f64; 6], i: usize, x: f64| {
        let mut v = b;
        v[i] = x;
        v
    };
    // With markers the placement comes from the upper-lip coil's marker and the lips are seen
    // by the markers: only the jaw pivot, the tongue's gain and its scale are searched.
    let angles: &[f64] = if markers { &[0.0] } else { &PLACEMENT_ANGLES };
    for &a in angles {
        try_one(set(neutral, 0, a), &mut best)?;
    }
    // Two sweeps of coordinate descent: pivot, gains, tongue scale, finer angles.
    for _ in 0..2 {
        let b = best.1;
        for dy in JAW_PIVOT_MOVES {
            for dz in JAW_PIVOT_MOVES {
                try_one(set(set(b, 2, dy), 3, dz), &mut best)?;
            }
        }
        if !markers {
            let b = best.1;
            for g in MOTION_GAINS {
                try_one(set(b, 4, g), &mut best)?;
            }
        }
        let b = best.1;
        for g in MOTION_GAINS {
            try_one(set(b, 5, g), &mut best)?;
        }
        let b = best.1;
        for k in TONGUE_SCALES {
            try_one(set(b, 1, k), &mut best)?;
        }
        if !markers {
            let b = best.1;
            let (lo, hi) = PRIORS[0].range;
            for d in FINE_ANGLES {
                let a = b[0] + d;
                if (lo..=hi).contains(&a) {
                    try_one(set(b, 0, a), &mut best)?;
                }
            }
        }
    }
    let mut s = with(&best.1);
    s.placement_search = Some(PlacementEstimate {
        values: best.1,
        score: best.0,
        prior_cost: PlacementEstimate::prior_cost_of(&best.1),
    });
    Ok(s)
}

/// Places the EMA for coils attached from the data ([`Attach::Data`](super::Attach::Data)):
/// the coils' sites are unknown, so only the head-fixed reference coils place it (see the
/// comment inside); sets `session.ema_place`.
pub(super) fn place_from_references(
    session: &mut Session,
    ema: &EmaRecording,
    yf: &[f32],
    t_ref: f64,
) {
    // The coils' sites are unknown: only the head-fixed reference coils place the EMA
    // (the upper incisor on the incisal edge, the nose bridge on the nasion), and with
    // markers the upper-lip coil on its marker. One reference coil: the EMA's axes are
    // kept (a head-corrected recording's x is about the occlusal plane's).
    let mut pose = session.model.rest_pose();
    session.model.deform(yf, &mut pose);
    let mid = |n: &str| {
        session.model.landmark(n).map(|at| {
            let mut p = session.model.position(&pose, at).as_dvec3();
            p.x = 0.0;
            p
        })
    };
    let mean_of = |coil: &str| -> Option<DVec3> {
        let c = ema.index(coil)?;
        let v: Vec<DVec3> = ema.coils[c].iter().flatten().copied().collect();
        (!v.is_empty()).then(|| v.iter().sum::<DVec3>() / v.len() as f64)
    };
    let mut from = Vec::new();
    let mut to = Vec::new();
    for (coil, site) in [
        ("upper_incisor", "upper_incisor_tip"),
        ("nose_bridge", "nasion"),
    ] {
        if let (Some(e), Some(m)) = (mean_of(coil), mid(site)) {
            from.push(e);
            to.push(m);
        }
    }
    session.ema_place = match from.len() {
        0 => None,
        1 => {
            let zero = Midsagittal {
                angle: 0.0,
                ty: 0.0,
                tz: 0.0,
            };
            let q = zero.apply(from[0]);
            Some(Midsagittal {
                angle: 0.0,
                ty: to[0].y - q.y,
                tz: to[0].z - q.z,
            })
        }
        _ => Midsagittal::fit(&from, &to),
    };
    if session.ema_place.is_none() {
        // No reference coil: the coils' centroid on their sites' centroid.
        let ci = frame_index(&ema.times, t_ref);
        let (mut e, mut m) = (Vec::new(), Vec::new());
        for (c, name) in ema.names.iter().enumerate() {
            if let (Some(v), Some(q)) = (
                ema.coils[c].get(ci).copied().flatten(),
                mid(point_landmark(name)),
            ) {
                e.push(v);
                m.push(q);
            }
        }
        let ce = e.iter().sum::<DVec3>() / e.len().max(1) as f64;
        let cm = m.iter().sum::<DVec3>() / m.len().max(1) as f64;
        session.ema_place = Some(Midsagittal {
            angle: 0.0,
            ty: cm.y - ce.y,
            tz: cm.z - ce.x,
        });
    }
}

/// Places the EMA for coils at their landmarks: the upper-incisor coil on its site over every
/// frame, the lower-incisor (and without markers the upper-lip) coil on its site at the
/// reference frame, and with markers the upper-lip coil on its marker; without markers the
/// model is first scaled by the coils' spread. Sets `session.ema_place` (and maybe the scale).
pub(super) fn place_at_landmarks(
    session: &mut Session,
    model: &Model,
    rec: &Recording,
    ema: &EmaRecording,
    yf: &[f32],
    t_ref: f64,
) -> Result<()> {
    if rec.markers.is_none() {
        // No markers, so no ICP: the model is scaled by the spread of the coils at the
        // reference frame against that of their sites on the model.
        let mut pose = model.rest_pose();
        model.deform(yf, &mut pose);
        let ci = frame_index(&ema.times, t_ref);
        let (mut e, mut m) = (Vec::new(), Vec::new());
        for (c, name) in ema.names.iter().enumerate() {
            let site = point_mesh(model, name).and_then(|mesh| {
                model
                    .landmark(point_landmark(name))
                    .filter(|at| at.mesh == mesh)
            });
            if let (Some(at), Some(v)) = (site, ema.coils[c].get(ci).copied().flatten()) {
                let mut q = model.position(&pose, at).as_dvec3();
                q.x = 0.0;
                e.push(v);
                m.push(q);
            }
        }
        let spread = |p: &[DVec3]| {
            let c = p.iter().sum::<DVec3>() / p.len().max(1) as f64;
            p.iter().map(|v| (*v - c).length_squared()).sum::<f64>()
        };
        if e.len() >= 3 && spread(&m) > 1.0 {
            let k = (spread(&e) / spread(&m)).sqrt();
            if k.is_finite() && (0.5..2.0).contains(&k) {
                session.scale = k;
                session.model = scale_model(model, k as f32);
            }
        }
    }
    let mut pose = session.model.rest_pose();
    session.model.deform(yf, &mut pose);
    let mut from = Vec::new();
    let mut to = Vec::new();
    let mid = |n: &str| {
        session.model.landmark(n).map(|at| {
            let mut p = session.model.position(&pose, at).as_dvec3();
            p.x = 0.0;
            p
        })
    };
    let ci = frame_index(&ema.times, t_ref);
    if let (Some(c), Some(p)) = (ema.index("upper_incisor"), mid("upper_incisor_tip")) {
        for v in ema.coils[c].iter().flatten() {
            from.push(*v);
            to.push(p);
        }
    }
    let n_ui = from.len().max(1);
    let mut at_reference = vec![("lower_incisor", "lower_incisor_tip")];
    if rec.markers.is_none() {
        // Without the upper-lip marker, the coil meets the lip's site there too.
        at_reference.push(("upper_lip", "upper_lip_outer_mid"));
    }
    for (coil, site) in at_reference {
        if let (Some(c), Some(p)) = (ema.index(coil), mid(site)) {
            if let Some(v) = ema.coils[c][ci] {
                for _ in 0..n_ui {
                    from.push(v);
                    to.push(p);
                }
            }
        }
    }
    if let (Some(mk), Some(c)) = (&rec.markers, ema.index("upper_lip")) {
        let mi = mk
            .index("upper_lip")
            .or_else(|| mk.index("upper_lip_outer_mid"));
        if let Some(mi) = mi {
            for (i, row) in session.head_normalised(mk)?.iter().enumerate() {
                let t = mk.time(i);
                let ei = frame_index(&ema.times, t);
                if let (Some(p), Some(e)) = (row[mi], ema.coils[c][ei]) {
                    let mut q = session.to_model.apply(p);
                    q.x = 0.0;
                    from.push(e);
                    to.push(q);
                }
            }
        }
    }
    session.ema_place = Midsagittal::fit(&from, &to);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::optimiser::tests::linear_model;
    use crate::model::ParamGroup;

    #[test]
    fn a_rotated_placement_rotates_every_placed_point_about_the_centre() {
        let place = Midsagittal {
            angle: 0.3,
            ty: -4.0,
            tz: 7.0,
        };
        let c = DVec3::new(0.0, 12.0, -30.0);
        let a = 10f64.to_radians();
        let r = rotate_place(place, a, c);
        for e in [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(15.0, -3.0, 0.0),
            DVec3::new(-40.0, 22.0, 0.0),
        ] {
            let q = place.apply(e);
            let (s, co) = a.sin_cos();
            let (z, y) = (q.z - c.z, q.y - c.y);
            let want = DVec3::new(0.0, s * z + co * y + c.y, co * z - s * y + c.z);
            assert!(
                (r.apply(e) - want).length() < 1e-9,
                "{} vs {want}",
                r.apply(e)
            );
        }
    }

    #[test]
    fn the_estimate_reports_its_moves_in_prior_sds_and_its_edges() {
        let mut v = PRIORS.map(|p| p.mean);
        v[2] = PRIORS[2].mean + 2.2 * PRIORS[2].sd;
        v[4] = PRIORS[4].range.1;
        let e = PlacementEstimate {
            values: v,
            score: 1.0,
            prior_cost: PlacementEstimate::prior_cost_of(&v),
        };
        let z = e.moved_sd();
        assert!((z[2] - 2.2).abs() < 1e-12 && z[0] == 0.0 && z[1] == 0.0);
        assert_eq!(e.at_edge(), [false, false, false, false, true, false]);
        let w = e.warnings();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].contains("jaw_pivot_up") && w[0].contains("+2.2"),
            "{w:?}"
        );
        assert!(w[1].contains("lip_gain") && w[1].contains("edge"), "{w:?}");
        let want = PRIOR_COST * (2.2f64.powi(2) + ((v[4] - 1.0) / PRIORS[4].sd).powi(2));
        assert!((e.prior_cost - want).abs() < 1e-12);
        // Every grid lies inside its prior's stated range, and the range's ends are on it.
        for (grid, p) in [
            (&TONGUE_SCALES[..], PRIORS[1]),
            (&JAW_PIVOT_MOVES[..], PRIORS[2]),
            (&MOTION_GAINS[..], PRIORS[4]),
            (&PLACEMENT_ANGLES[..], PRIORS[0]),
        ] {
            assert_eq!((grid[0], grid[grid.len() - 1]), p.range, "{}", p.name);
        }
    }

    #[test]
    fn scale_group_scales_only_that_groups_fields() {
        let mut model = linear_model();
        model.parameters[1].group = ParamGroup::Lips;
        let group = model.parameters[0].group;
        let scaled = scale_group(&model, group, 2.5);
        for (a, b) in model.displacements.iter().zip(&scaled.displacements) {
            let k = if model.parameters[a.param].group == group {
                2.5
            } else {
                1.0
            };
            for (da, db) in a.deltas.iter().zip(&b.deltas) {
                assert!((*da * k - *db).length() < 1e-6);
            }
        }
        assert_ne!(
            model.parameters[1].group, group,
            "the test needs two groups"
        );
        assert_eq!(scale_group(&model, ParamGroup::Tongue, 3.0), model);
    }
}
