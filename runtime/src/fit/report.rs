//! The plausibility report of a resynthesis: how well each measured point is followed, how often
//! each parameter sits at a hard limit, which parameters the data could not see (held, and at
//! what value), and where every point was attached on the model.

use glam::DVec3;

use super::{point_landmark, Resynthesis};

/// A mean residual above this is flagged, mm.
pub const RESIDUAL_WARNING: f64 = 2.0;

/// A parameter at a hard limit in more than this fraction of the fitted frames is flagged
/// (unless that limit is its neutral value: a lip at rest).
pub const SATURATION_WARNING: f64 = 0.05;

/// One point's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct PointFit {
    /// Point name.
    pub name: String,
    /// Whether it is an EMA coil (midsagittal).
    pub coil: bool,
    /// Mean residual over the frames it was fitted in, mm.
    pub mean_residual: f64,
    /// Frames it was fitted in.
    pub frames: usize,
    /// Mean residual vector (model minus data), model axes (`x` lateral, `y` up, `z` forward),
    /// mm: a constant offset.
    pub mean_offset: DVec3,
    /// RMS of the residual along each model axis, mm: with `mean_offset`, whether the point
    /// is missed by a constant offset or by a motion the model does not make, and along which
    /// axis.
    pub rms_offset: DVec3,
}

/// One parameter's use of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct Saturation {
    /// Parameter name.
    pub name: String,
    /// Fraction of the fitted frames at the hard minimum, and at the hard maximum.
    pub at_min: f64,
    /// See `at_min`.
    pub at_max: f64,
    /// Whether the hard minimum (maximum) is the parameter's neutral value.
    pub min_is_neutral: bool,
    /// See `min_is_neutral`.
    pub max_is_neutral: bool,
}

/// Where a point was attached (eq. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct Attachment {
    /// Point name.
    pub name: String,
    /// Mesh name.
    pub mesh: String,
    /// `v1 v2 v3`.
    pub vertices: [u32; 3],
    /// `(s, t, u)`.
    pub coords: [f32; 3],
    /// Its position at the reference pose, model frame, mm.
    pub position: DVec3,
    /// Distance (midsagittal for a coil) from its conventional landmark, mm, where there is
    /// one.
    pub from_landmark: Option<f64>,
    /// Its position on the session's model at the model's rest pose (every parameter 0),
    /// divided by the model's scale: where on the model it sits, comparable between sessions
    /// and with a simulation's truth ([`Speaker::coil_rest_sites`](super::simulate::Speaker::coil_rest_sites)).
    pub rest_position: DVec3,
    /// Where on its articulator's surface it is glued, on the model's own articulator: for a
    /// coil on the tongue, the foot of [`rest_position`](Self::rest_position) on the tongue's
    /// surface (its height above it, `u`, left out) with the session's tongue scale divided out
    /// ([`unscale_tongue`](super::unscale_tongue)), divided by the model's scale; for any
    /// other point its rest position. Comparable with a simulation's truth
    /// ([`Speaker::coil_model_sites`](super::simulate::Speaker::coil_model_sites)) whatever
    /// the two tongues' lengths.
    pub site: DVec3,
    /// Its height above the surface (eq. 7's `u`), divided by the model's scale, mm.
    pub height: f64,
}

/// The report of one utterance or of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct Plausibility {
    /// Per point.
    pub points: Vec<PointFit>,
    /// Per parameter.
    pub saturation: Vec<Saturation>,
    /// Frames fitted.
    pub frames: usize,
    /// Warnings (residual above [`RESIDUAL_WARNING`], saturation above
    /// [`SATURATION_WARNING`]).
    pub warnings: Vec<String>,
}

/// The session's report (`None`) or utterance `u`'s.
pub fn plausibility(res: &Resynthesis, u: Option<usize>) -> Plausibility {
    let model = &res.session.model;
    let names = &res.prepared[res.session.reference.0].names;
    let planar = &res.prepared[res.session.reference.0].planar;
    let utts: Vec<usize> = match u {
        Some(u) => vec![u],
        None => (0..res.fitted.len()).collect(),
    };
    let mut points: Vec<PointFit> = names
        .iter()
        .zip(planar)
        .map(|(n, &c)| PointFit {
            name: n.clone(),
            coil: c,
            mean_residual: 0.0,
            frames: 0,
            mean_offset: DVec3::ZERO,
            rms_offset: DVec3::ZERO,
        })
        .collect();
    let np = model.parameters.len();
    let (mut lo, mut hi) = (vec![0usize; np], vec![0usize; np]);
    let mut frames = 0usize;
    for &u in &utts {
        let f = &res.fitted[u];
        for (k, (s, c)) in f.per_point.iter().enumerate() {
            if let Some(p) = points.get_mut(k) {
                p.mean_residual += s;
                p.frames += c;
            }
        }
        for (k, (s, q)) in f.per_point_offset.iter().enumerate() {
            if let Some(p) = points.get_mut(k) {
                p.mean_offset += *s;
                p.rms_offset += *q;
            }
        }
        let speech = &res.prepared[u].speech;
        for (i, _) in speech
            .iter()
            .enumerate()
            .take(f.track.len())
            .filter(|(_, &s)| s)
        {
            frames += 1;
            for (k, (&v, p)) in f.track.frame(i).iter().zip(&model.parameters).enumerate() {
                let tol = 1e-3 * (p.hard_max - p.hard_min);
                if v <= p.hard_min + tol {
                    lo[k] += 1;
                }
                if v >= p.hard_max - tol {
                    hi[k] += 1;
                }
            }
        }
    }
    for p in &mut points {
        let n = p.frames as f64;
        (p.mean_residual, p.mean_offset, p.rms_offset) = if p.frames > 0 {
            (
                p.mean_residual / n,
                p.mean_offset / n,
                (p.rms_offset / n).map(f64::sqrt),
            )
        } else {
            (f64::NAN, DVec3::NAN, DVec3::NAN)
        };
    }
    // The expression channels are never fitted (they stay at neutral): not listed.
    let saturation: Vec<Saturation> = model
        .parameters
        .iter()
        .enumerate()
        .filter(|(_, p)| p.group != crate::model::ParamGroup::Expression)
        .map(|(k, p)| Saturation {
            name: p.name.clone(),
            at_min: lo[k] as f64 / frames.max(1) as f64,
            at_max: hi[k] as f64 / frames.max(1) as f64,
            min_is_neutral: p.hard_min == p.neutral,
            max_is_neutral: p.hard_max == p.neutral,
        })
        .collect();
    let mut warnings = Vec::new();
    for p in &points {
        if p.mean_residual > RESIDUAL_WARNING {
            let (m, r) = (p.mean_offset, p.rms_offset);
            warnings.push(format!(
                "{} `{}`: mean residual {:.2} mm (above {RESIDUAL_WARNING} mm); RMS up {:.2}, \
                 forward {:.2}, lateral {:.2} mm, of which a constant offset up {:+.2}, forward \
                 {:+.2}, lateral {:+.2} mm (model minus data)",
                if p.coil { "coil" } else { "marker" },
                p.name,
                p.mean_residual,
                r.y,
                r.z,
                r.x,
                m.y,
                m.z,
                m.x
            ));
        }
    }
    for s in &saturation {
        for (frac, neutral, which) in [
            (s.at_min, s.min_is_neutral, "minimum"),
            (s.at_max, s.max_is_neutral, "maximum"),
        ] {
            if frac > SATURATION_WARNING && !neutral {
                warnings.push(format!(
                    "`{}` at its hard {which} in {:.1} % of the fitted frames (above {:.0} %)",
                    s.name,
                    100.0 * frac,
                    100.0 * SATURATION_WARNING
                ));
            }
        }
    }
    if u.is_none() {
        if let Some(e) = res.session.placement_search {
            warnings.extend(e.warnings());
        }
    }
    Plausibility {
        points,
        saturation,
        frames,
        warnings,
    }
}

/// The parameters held (not fitted: the data cannot see them) and their values. The expression
/// channels, which resynthesis never fits, are not listed.
pub fn frozen(res: &Resynthesis) -> Vec<(String, f64)> {
    res.session
        .model
        .parameters
        .iter()
        .enumerate()
        .filter(|(k, p)| {
            !res.free.get(*k).copied().unwrap_or(true)
                && p.group != crate::model::ParamGroup::Expression
        })
        .map(|(k, p)| (p.name.clone(), res.session.y_ref[k]))
        .collect()
}

/// Every point's attachment.
pub fn attachments(res: &Resynthesis) -> Vec<Attachment> {
    let model = &res.session.model;
    let yf: Vec<f32> = res.session.y_ref.iter().map(|&v| v as f32).collect();
    let mut pose = model.rest_pose();
    model.deform(&yf, &mut pose);
    let planar = &res.prepared[res.session.reference.0].planar;
    let rest = model.rest_pose();
    let scale = if res.session.scale > 0.0 {
        res.session.scale
    } else {
        1.0
    };
    res.markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let position = m.position(&pose).as_dvec3();
            let rest_position = m.position(&rest).as_dvec3() / scale;
            let site = if Some(m.mesh) == model.mesh_index("tongue") {
                let mut foot = m.clone();
                foot.coords[2] = 0.0;
                let p = foot.position(&rest).as_dvec3();
                super::unscale_tongue(model, res.session.tongue_scale, p) / scale
            } else {
                rest_position
            };
            let coil = planar.get(k).copied().unwrap_or(false);
            let from_landmark = model
                .landmark(point_landmark(&m.name))
                .filter(|at| at.mesh == m.mesh)
                .map(|at| {
                    let mut d = model.position(&pose, at).as_dvec3() - position;
                    if coil {
                        d.x = 0.0;
                    }
                    d.length()
                });
            Attachment {
                name: m.name.clone(),
                mesh: model.meshes[m.mesh].name.clone(),
                vertices: m.vertices,
                coords: m.coords,
                position,
                from_landmark,
                rest_position,
                site,
                height: f64::from(m.coords[2]) / scale,
            }
        })
        .collect()
}

fn num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!((v * 1e4).round() / 1e4)
    } else {
        serde_json::Value::Null
    }
}

fn to_json(p: &Plausibility) -> serde_json::Value {
    serde_json::json!({
        "frames": p.frames,
        "points": p.points.iter().map(|q| serde_json::json!({
            "name": q.name,
            "coil": q.coil,
            "mean_residual_mm": num(q.mean_residual),
            "frames": q.frames,
            "mean_offset_up_forward_lateral_mm": [num(q.mean_offset.y), num(q.mean_offset.z), num(q.mean_offset.x)],
            "rms_up_forward_lateral_mm": [num(q.rms_offset.y), num(q.rms_offset.z), num(q.rms_offset.x)],
        })).collect::<Vec<_>>(),
        "at_hard_limit": p.saturation.iter().map(|s| serde_json::json!({
            "name": s.name,
            "at_min": num(s.at_min),
            "at_max": num(s.at_max),
            "min_is_neutral": s.min_is_neutral,
            "max_is_neutral": s.max_is_neutral,
        })).collect::<Vec<_>>(),
        "warnings": p.warnings,
    })
}

/// The whole report as JSON (`report.json` of `resynth`): the session's and every utterance's
/// plausibility, the frozen parameters, the reference and the attachments.
pub fn report_json(res: &Resynthesis, names: &[String]) -> serde_json::Value {
    let s = &res.session;
    serde_json::json!({
        "format": "talkinghead-resynthesis-report",
        "version": 1,
        "reference": {
            "utterance": names.get(s.reference.0),
            "time_s": num(s.reference.1),
            "chosen_as": s.reference_kind.describe(),
            "parameters": s.model.parameters.iter().zip(&s.y_ref)
                .map(|(p, v)| (p.name.clone(), num(*v))).collect::<serde_json::Map<_, _>>(),
        },
        "model_scale": num(s.scale),
        "ema_placement": s.ema_place.map(|p| serde_json::json!({
            "angle_deg": num(p.angle.to_degrees()),
            "ty_mm": num(p.ty),
            "tz_mm": num(p.tz),
        })),
        "placement_search": s.placement_search.map(|e| {
            let (z, edge) = (e.moved_sd(), e.at_edge());
            serde_json::json!({
                "rotation_deg": num(e.values[0]),
                "tongue_scale": num(e.values[1]),
                "jaw_pivot_move_up_forward_mm": [num(e.values[2]), num(e.values[3])],
                "lip_gain": num(e.values[4]),
                "tongue_gain": num(e.values[5]),
                "score_mm": num(e.score),
                "prior_cost_mm": num(e.prior_cost),
                "estimates": super::placement::PRIORS.iter().enumerate().map(|(i, p)| serde_json::json!({
                    "name": p.name,
                    "value": num(e.values[i]),
                    "unit": p.unit,
                    "prior_mean": num(p.mean),
                    "prior_sd": num(p.sd),
                    "moved_sd": num(z[i]),
                    "range": [num(p.range.0), num(p.range.1)],
                    "at_range_edge": edge[i],
                })).collect::<Vec<_>>(),
            })
        }),
        "coil_checks": coil_checks(res).into_iter().map(|(n, r)| serde_json::json!({"check": n, "r": num(r)})).collect::<Vec<_>>(),
        "tongue_scale": num(s.tongue_scale),
        "frozen": frozen(res).into_iter().map(|(n, v)| serde_json::json!({"name": n, "value": num(v)})).collect::<Vec<_>>(),
        "attachments": attachments(res).into_iter().map(|a| serde_json::json!({
            "name": a.name,
            "mesh": a.mesh,
            "vertices": a.vertices,
            "coords": a.coords.map(|c| num(f64::from(c))),
            "position_mm": [num(a.position.x), num(a.position.y), num(a.position.z)],
            "from_landmark_mm": a.from_landmark.map(num),
            "rest_position_mm": [num(a.rest_position.x), num(a.rest_position.y), num(a.rest_position.z)],
            "site_mm": [num(a.site.x), num(a.site.y), num(a.site.z)],
            "height_mm": num(a.height),
        })).collect::<Vec<_>>(),
        "session": to_json(&plausibility(res, None)),
        "utterances": (0..res.fitted.len()).map(|u| {
            let mut v = to_json(&plausibility(res, Some(u)));
            v["name"] = serde_json::json!(names.get(u));
            v
        }).collect::<Vec<_>>(),
    })
}

/// Correlations of fitted parameters with what the coils measure directly (over the fitted
/// frames): `jaw_open` with the jaw coil's distance from the upper incisor, `tongue_tip_raise`
/// with the tip coil's height, `lower_lip_depress` with the lower-lip coil's distance below
/// the upper lip coil. A check that needs no truth: a fit that runs against its coils is wrong.
pub fn coil_checks(res: &Resynthesis) -> Vec<(String, f64)> {
    let s = &res.session;
    let model = &s.model;
    let yf: Vec<f32> = s.y_ref.iter().map(|&v| v as f32).collect();
    let mut pose = model.rest_pose();
    model.deform(&yf, &mut pose);
    let ui = model.landmark("upper_incisor_tip").map(|at| {
        let mut p = model.position(&pose, at).as_dvec3();
        p.x = 0.0;
        p
    });
    let names = &res.prepared[s.reference.0].names;
    let idx = |n: &str| names.iter().position(|m| m == n);
    let par = |n: &str| model.parameters.iter().position(|p| p.name == n);
    type Measure<'a> = Box<dyn Fn(&[Option<DVec3>]) -> Option<f64> + 'a>;
    let mut checks: Vec<(String, usize, Measure)> = Vec::new();
    if let (Some(li), Some(ui), Some(k)) = (idx("lower_incisor"), ui, par("jaw_open")) {
        checks.push((
            "jaw_open ~ jaw coil distance from the upper incisor".into(),
            k,
            Box::new(move |row| row[li].map(|p| (p - ui).length())),
        ));
    }
    if let (Some(tt), Some(k)) = (idx("tongue_tip"), par("tongue_tip_raise")) {
        checks.push((
            "tongue_tip_raise ~ tip coil height".into(),
            k,
            Box::new(move |row| row[tt].map(|p| p.y)),
        ));
    }
    let mut out = Vec::new();
    for (name, k, m) in checks {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (u, f) in res.fitted.iter().enumerate() {
            let p = &res.prepared[u];
            for (i, row) in p.points.iter().enumerate().take(f.track.len()) {
                if !p.speech[i] {
                    continue;
                }
                if let Some(v) = m(row) {
                    a.push(f64::from(f.track.frame(i)[k]));
                    b.push(v);
                }
            }
        }
        out.push((name, crate::analysis::correlation(&a, &b).unwrap_or(0.0)));
    }
    out
}
