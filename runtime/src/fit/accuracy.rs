//! Accuracy of a resynthesis against a simulator's truth: per-parameter correlation, marker
//! residual and the inner-lip error.

use glam::DVec3;

use super::preprocess;
use super::recording::MarkerRecording;
use super::resynth::Resynthesis;
use super::session::{Recording, MOUNT_CUTOFF};
use crate::track::Track;

/// Accuracy against a simulator's truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Accuracy {
    /// Correlation between fitted and true values per parameter (speech frames pooled).
    pub per_parameter: Vec<(String, f64)>,
    /// Mean over the jaw and lip parameters.
    pub face: f64,
    /// Mean over the tongue parameters.
    pub tongue: f64,
    /// Mean face-marker residual, mm.
    pub marker_residual: f64,
    /// Mean error of the estimated inner-lip points, mm (NaN without).
    pub inner_lip_error: f64,
    /// Mean error of the estimated inner-lip points once each point's mean error (a constant
    /// offset, which the virtual markers absorb) is removed: the error of their motion, mm.
    pub inner_lip_motion_error: f64,
}

/// Compares a resynthesis with the truth (`truth[u]`: true parameter track; `inner[u]`: true
/// inner-lip points in the laboratory frame, as written by the simulator).
pub fn accuracy(
    res: &Resynthesis,
    recs: &[Recording],
    truth: &[Track],
    inner: &[Option<MarkerRecording>],
) -> Accuracy {
    let model = &res.session.model;
    let np = model.parameters.len();
    let (mut fit_cols, mut true_cols) = (vec![Vec::new(); np], vec![Vec::new(); np]);
    let (mut rsum, mut rn) = (0.0, 0usize);
    let mut inner_errors: [Vec<DVec3>; 2] = [Vec::new(), Vec::new()];
    for (u, f) in res.fitted.iter().enumerate() {
        let p = &res.prepared[u];
        for i in 0..f.track.len() {
            if !p.speech[i] || i >= truth[u].len() {
                continue;
            }
            for k in 0..np {
                fit_cols[k].push(f64::from(f.track.frame(i)[k]));
                true_cols[k].push(f64::from(truth[u].frame(i)[k]));
            }
            if f.marker_residual[i].is_finite() {
                rsum += f.marker_residual[i];
                rn += 1;
            }
        }
        if let (Some(tr), Some(mk)) = (inner.get(u).and_then(|x| x.as_ref()), &recs[u].markers) {
            let (Some(a), Some(b)) = (
                p.names.iter().position(|n| n == "inner_upper"),
                p.names.iter().position(|n| n == "inner_lower"),
            ) else {
                continue;
            };
            let Ok(idx) = res.session.mount_indices(mk) else {
                continue;
            };
            let refs: Vec<DVec3> = res.session.mount.iter().map(|m| m.1).collect();
            let mut frames: Vec<Vec<Option<DVec3>>> = tr
                .frames
                .iter()
                .zip(&mk.frames)
                .map(|(t, m)| {
                    let mut row: Vec<Option<DVec3>> = idx.iter().map(|&i| m[i]).collect();
                    row.extend(t.iter().copied());
                    row
                })
                .collect();
            let local: Vec<usize> = (0..idx.len()).collect();
            preprocess::normalise_head_motion(&mut frames, &local, &refs, mk.rate, MOUNT_CUTOFF);
            for (i, row) in frames.iter().enumerate() {
                if i >= p.points.len() || !p.speech[i] {
                    continue;
                }
                for (j, (k, col)) in [(idx.len(), a), (idx.len() + 1, b)].into_iter().enumerate() {
                    if let (Some(t), Some(e)) = (row[k], p.points[i][col]) {
                        inner_errors[j].push(e - res.session.to_model.apply(t));
                    }
                }
            }
        }
    }
    // The articulatory parameters (and an imported head's extra shapes), not the expression
    // channels, which resynthesis does not fit.
    let (per_parameter, tongue_flags): (Vec<(String, f64)>, Vec<bool>) = (0..np)
        .filter(|&k| model.parameters[k].group != crate::model::ParamGroup::Expression)
        .map(|k| {
            (
                (
                    model.parameters[k].name.clone(),
                    // A parameter held constant recovers nothing of the truth: 0.
                    crate::analysis::correlation(&fit_cols[k], &true_cols[k]).unwrap_or(0.0),
                ),
                model.parameters[k].group == crate::model::ParamGroup::Tongue,
            )
        })
        .unzip();
    let group_mean = |tongue: bool| {
        let v: Vec<f64> = per_parameter
            .iter()
            .zip(&tongue_flags)
            .filter(|(_, &t)| t == tongue)
            .map(|(c, _)| c.1)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    Accuracy {
        face: group_mean(false),
        tongue: group_mean(true),
        per_parameter,
        marker_residual: if rn > 0 { rsum / rn as f64 } else { f64::NAN },
        inner_lip_error: mean_length(inner_errors.iter().flatten().copied()),
        inner_lip_motion_error: mean_length(inner_errors.iter().flat_map(|e| {
            let mean = e.iter().sum::<DVec3>() / e.len().max(1) as f64;
            e.iter().map(move |v| *v - mean)
        })),
    }
}

fn mean_length(v: impl Iterator<Item = DVec3>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), e| (s + e.length(), n + 1));
    if n > 0 {
        s / n as f64
    } else {
        f64::NAN
    }
}
