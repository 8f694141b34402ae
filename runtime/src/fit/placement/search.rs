//! The searches over a session with coils attached from the data: the tongue coils' sites
//! ([`search_coil_sites`]) and the EMA placement with the speaker's differences
//! ([`search_placement`]).

use glam::DVec3;

use super::estimate::{
    PlacementEstimate, FINE_ANGLES, JAW_PIVOT_MOVES, MOTION_GAINS, PLACEMENT_ANGLES, PRIORS,
    TONGUE_SCALES,
};
use super::speaker::{move_jaw_pivot, rotate_place, scale_group, scale_tongue};
use crate::error::Result;
use crate::fit::attach::{coil_site_candidates, refine_coils, virtual_markers};
use crate::fit::frames::{
    fit_utterance, objective, observable, optimiser, still_observable, Fitted,
};
use crate::fit::objective::Weights;
use crate::fit::session::{Prepared, Recording, Session};
use crate::model::VirtualMarker;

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
    let mut free: Option<Vec<bool>> = None;
    for pass in 0..=rounds {
        if pass > 0 {
            markers = refine_coils(session, &prepared, &fitted, &markers);
        }
        let (f, fr) = fit_all(session, &prepared, &markers, weights, free.as_deref())?;
        (fitted, free) = (f, Some(fr));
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

/// Every utterance fitted with `markers`, and the parameters fitted: those observable with
/// them and those `before` marks ([`still_observable`]).
fn fit_all(
    session: &Session,
    prepared: &[Prepared],
    markers: &[VirtualMarker],
    weights: Weights,
    before: Option<&[bool]>,
) -> Result<(Vec<Fitted>, Vec<bool>)> {
    let obj = objective(session, markers, weights);
    let planar = &prepared[session.reference.0].planar;
    let free = still_observable(observable(&obj, &session.y_ref, planar), before);
    let mut opt = optimiser();
    let fitted = prepared
        .iter()
        .map(|p| fit_utterance(session, &obj, &mut opt, p, &free, || {}))
        .collect::<Result<_>>()?;
    Ok((fitted, free))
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
/// Every candidate is fitted with at least the parameters `free` marks (the session's), so that
/// their scores compare fits of the same parameters.
pub fn search_coil_sites(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
    weights: Weights,
    free: &[bool],
) -> Result<Vec<VirtualMarker>> {
    let mut sub = prepared.to_vec();
    thin(&mut sub, COIL_SEARCH_FRAMES);
    let planar = &prepared[session.reference.0].planar;
    let mut best = markers.to_vec();
    let mut cands = coil_site_candidates(session, prepared, fitted, &best);
    let (mut best_fit, _) = fit_all(session, &sub, &best, weights, Some(free))?;
    let mut best_score = coil_score(planar, &best_fit);
    for sweep in 0..2 {
        if sweep > 0 {
            cands = coil_site_candidates(session, &sub, &best_fit, &best);
        }
        for (k, list) in cands.iter().enumerate() {
            for c in list {
                let mut t = best.clone();
                t[k] = c.clone();
                let (f, _) = fit_all(session, &sub, &t, weights, Some(free))?;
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
/// placement about the upper incisor (EMA alone: the EMA's axes need not be the model's; with
/// markers only in [`FINE_ANGLES`] about the placement the upper-lip marker gave), the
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
    // by the markers: the jaw pivot, the tongue's gain and its scale are searched, and the
    // rotation only in the finer steps about the marker's placement (the lip coil 15 mm from
    // the incisor levers a millimetre of coil-to-marker offset into 3-4 degrees: on the
    // realistic simulator the pairing alone was off by up to 2.9 degrees, which moved the dorsum
    // coil's site 3 mm).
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
        let b = best.1;
        let (lo, hi) = PRIORS[0].range;
        for d in FINE_ANGLES {
            let a = b[0] + d;
            if (lo..=hi).contains(&a) {
                try_one(set(b, 0, a), &mut best)?;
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
