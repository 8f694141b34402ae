//! The held-out-coil check: the session fitted without one tongue coil ([`without_coil`]), and
//! that coil predicted from the fitted motion ([`predict_held_out`]). With five tongue
//! parameters for three coils' six midsagittal coordinates, small residuals of the coils that
//! were fitted say little; how well the fitted tongue predicts a coil it never saw says whether
//! it moves like the speaker's.

use glam::DVec3;

use super::attach::{refine_coils, virtual_markers};
use super::formats::coil_name;
use super::resynth::Resynthesis;
use super::session::{Prepared, Recording};
use crate::error::{Error, Result};
use crate::model::VirtualMarker;

/// The coils [`without_coil`] may hold out: the tongue's.
pub const HOLD_OUT_COILS: [&str; 4] = ["tongue_tip", "tongue_body", "tongue_dorsum", "tongue_back"];

/// How well the fitted motion predicts a held-out coil.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOut {
    /// The coil.
    pub name: String,
    /// Where it was attached: the one static quantity estimated from its own data, over the
    /// session's fitted motion (which it took no part in), as [`refine_coils`] attaches a coil.
    pub attachment: VirtualMarker,
    /// Its position on the session's model at the model's rest pose divided by the model's
    /// scale (as the report's `rest_position_mm`).
    pub rest_position: DVec3,
    /// Speech frames predicted (the coil present).
    pub frames: usize,
    /// Mean midsagittal distance between the predicted and the measured coil, mm.
    pub mean_error: f64,
    /// RMS of the error (predicted minus measured) along the model's up and forward axes, mm.
    pub rms_up_forward: (f64, f64),
    /// The error's constant part along the same axes, mm.
    pub mean_offset_up_forward: (f64, f64),
    /// Mean distance after the constant part is taken off: the motion the fitted tongue does
    /// not predict, mm.
    pub mean_error_without_offset: f64,
}

/// `recs` with coil `name`'s EMA channel removed (an error when it is not a tongue coil of
/// [`HOLD_OUT_COILS`] or no utterance has it).
/// `name` may be an abbreviation (`TT`, `TB`, `TD`, `T4`, see [`coil_name`]).
pub fn without_coil(recs: &[Recording], name: &str) -> Result<Vec<Recording>> {
    let name = coil_name(name);
    let name = name.as_str();
    if !HOLD_OUT_COILS.contains(&name) {
        return Err(Error::Invalid(format!(
            "--hold-out {name}: expected one of {}",
            HOLD_OUT_COILS.join(", ")
        )));
    }
    let mut found = false;
    let out = recs
        .iter()
        .map(|r| {
            let mut r = r.clone();
            if let Some(e) = &mut r.ema {
                if let Some(c) = e.names.iter().position(|n| n == name) {
                    e.names.remove(c);
                    e.coils.remove(c);
                    found = true;
                }
            }
            r
        })
        .collect();
    if !found {
        return Err(Error::Invalid(format!(
            "--hold-out {name}: no EMA recording has that coil"
        )));
    }
    Ok(out)
}

/// Predicts coil `name` of `full` (the session's recordings with it) from `res`, the fit of the
/// session without it ([`without_coil`]): the coil attached where the fitted motion best
/// follows it over the session (its site along the tongue: the only quantity taken from its
/// data; no gauge shift), then its predicted position in every fitted speech frame against the
/// measured one (midsagittal).
pub fn predict_held_out(res: &Resynthesis, full: &[Recording], name: &str) -> Result<HeldOut> {
    let name = coil_name(name);
    let name = name.as_str();
    let mut session = res.session.clone();
    // The fitted motion as it is: the prediction uses it unshifted, so must the attachment.
    session.phonetic_mean.clear();
    let prepared: Vec<Prepared> = full
        .iter()
        .map(|r| session.prepare(r))
        .collect::<Result<_>>()?;
    let r = session.reference.0;
    let k = prepared[r]
        .names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| Error::Invalid(format!("--hold-out {name}: not in the recordings")))?;
    let initial = virtual_markers(&session, &prepared[r])?;
    let markers: Vec<VirtualMarker> = initial
        .into_iter()
        .map(|m| {
            res.markers
                .iter()
                .find(|f| f.name == m.name)
                .cloned()
                .unwrap_or(m)
        })
        .collect();
    let attachment = refine_coils(&session, &prepared, &res.fitted, &markers).swap_remove(k);
    let model = &session.model;
    let mut pose = model.rest_pose();
    let mut errs: Vec<DVec3> = Vec::new();
    for (p, f) in prepared.iter().zip(&res.fitted) {
        for i in (0..f.track.len()).filter(|&i| p.speech.get(i).copied().unwrap_or(false)) {
            let Some(target) = p.points.get(i).and_then(|row| row[k]) else {
                continue;
            };
            model.deform(f.track.frame(i), &mut pose);
            let mut d = attachment.position(&pose).as_dvec3() - target;
            d.x = 0.0;
            errs.push(d);
        }
    }
    let n = errs.len().max(1) as f64;
    let mean = errs.iter().copied().sum::<DVec3>() / n;
    let sq = errs.iter().map(|d| *d * *d).sum::<DVec3>() / n;
    let yf: Vec<f32> = vec![0.0; model.parameters.len()];
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    Ok(HeldOut {
        name: name.to_string(),
        rest_position: attachment.position(&rest).as_dvec3() / session.scale,
        attachment,
        frames: errs.len(),
        mean_error: errs.iter().map(|d| d.length()).sum::<f64>() / n,
        rms_up_forward: (sq.y.sqrt(), sq.z.sqrt()),
        mean_offset_up_forward: (mean.y, mean.z),
        mean_error_without_offset: errs.iter().map(|d| (*d - mean).length()).sum::<f64>() / n,
    })
}

/// `held` as the report's JSON.
pub fn held_out_json(held: &HeldOut) -> serde_json::Value {
    let num = |v: f64| (v * 1e4).round() / 1e4;
    serde_json::json!({
        "coil": held.name,
        "frames": held.frames,
        "mean_error_mm": num(held.mean_error),
        "mean_error_without_offset_mm": num(held.mean_error_without_offset),
        "rms_up_forward_mm": [num(held.rms_up_forward.0), num(held.rms_up_forward.1)],
        "mean_offset_up_forward_mm": [num(held.mean_offset_up_forward.0), num(held.mean_offset_up_forward.1)],
        "vertices": held.attachment.vertices,
        "coords": held.attachment.coords,
        "rest_position_mm": [num(held.rest_position.x), num(held.rest_position.y), num(held.rest_position.z)],
    })
}
