//! The EMA's placement at alignment: from the head-fixed reference coils (coils attached from
//! the data) or with the coils at their landmarks.

use glam::DVec3;

use crate::error::Result;
use crate::fit::attach::{point_landmark, point_mesh, MARKER_HEIGHT};
use crate::fit::preprocess::Midsagittal;
use crate::fit::recording::EmaRecording;
use crate::fit::session::{frame_index, scale_model, Recording, Session};
use crate::model::{Model, Pose};

/// Places the EMA for coils attached from the data ([`Attach::Data`](crate::fit::Attach::Data)):
/// the coils' sites are unknown, so only the head-fixed reference coils place it (see the
/// comment inside); sets `session.ema_place`.
pub(in crate::fit) fn place_from_references(
    session: &mut Session,
    rec: &Recording,
    ema: &EmaRecording,
    yf: &[f32],
    t_ref: f64,
) -> Result<()> {
    // The coils' sites are unknown: only the head-fixed reference coils place the EMA
    // (the upper incisor on the incisal edge, the nose bridge on the nasion), and with
    // markers the upper-lip coil on its marker. One reference coil and no markers: the EMA's
    // axes are kept (a head-corrected recording's x is about the occlusal plane's).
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
    // The nose bridge only with the upper incisor: alone it would set the translation, 70 mm
    // above the mouth, where speakers differ from the model by several millimetres and the
    // placement search (a rotation about the incisor) cannot take it back (measured on the
    // real development utterance without its incisor coil, as mngu0 is: jaw_open r −0.44;
    // placed by the coils' centroid instead, 0.996).
    if let (Some(e), Some(m)) = (mean_of("upper_incisor"), mid("upper_incisor_tip")) {
        from.push(e);
        to.push(m);
        if let (Some(e), Some(m)) = (mean_of("nose_bridge"), mid("nasion")) {
            from.push(e);
            to.push(m);
        }
    }
    // With markers, the upper-lip coil on its marker in every frame (the only link between
    // the EMA and the markers): it sets the EMA's rotation, each reference coil weighted as
    // much as all those frames.
    let (lip_from, lip_to) = lip_marker_pairs(session, rec, ema, &pose)?;
    if !from.is_empty() && !lip_from.is_empty() {
        let n = lip_from.len();
        let refs: Vec<(DVec3, DVec3)> = from.iter().copied().zip(to.iter().copied()).collect();
        for (e, m) in refs {
            from.extend(std::iter::repeat_n(e, n - 1));
            to.extend(std::iter::repeat_n(m, n - 1));
        }
        from.extend(lip_from);
        to.extend(lip_to);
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
    Ok(())
}

/// Places the EMA for coils at their landmarks: the upper-incisor coil on its site over every
/// frame, the lower-incisor (and without markers the upper-lip) coil on its site at the
/// reference frame, and with markers the upper-lip coil on its marker; without markers the
/// model is first scaled by the coils' spread. Sets `session.ema_place` (and maybe the scale).
pub(in crate::fit) fn place_at_landmarks(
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
    let (lip_from, lip_to) = lip_marker_pairs(session, rec, ema, &pose)?;
    from.extend(lip_from);
    to.extend(lip_to);
    session.ema_place = Midsagittal::fit(&from, &to);
    Ok(())
}

/// The upper-lip coil paired with its marker (the coil's reflector: `upper_lip`, else
/// `upper_lip_outer_mid`) in every marker frame, the marker in the model's midsagittal plane
/// (head motion removed, the ICP's map applied) and brought back onto the skin: the coil is
/// glued on the skin under its marker, whose centre sits [`MARKER_HEIGHT`] out along the lip's
/// normal (that of `upper_lip_outer_mid` in `pose`, the session's model at the reference pose).
/// Pairing the coil with the marker's centre placed every coil 1–2 mm in front of its site
/// (measured on the realistic simulator, docs/recordings.md). None without markers or either of
/// them.
fn lip_marker_pairs(
    session: &Session,
    rec: &Recording,
    ema: &EmaRecording,
    pose: &Pose,
) -> Result<(Vec<DVec3>, Vec<DVec3>)> {
    let (mut from, mut to) = (Vec::new(), Vec::new());
    if let (Some(mk), Some(c)) = (&rec.markers, ema.index("upper_lip")) {
        let mi = mk
            .index("upper_lip")
            .or_else(|| mk.index("upper_lip_outer_mid"));
        if let Some(mi) = mi {
            let skin = session
                .model
                .landmark("upper_lip_outer_mid")
                .map(|at| {
                    let mut n = pose.normals[at.mesh][at.vertex as usize].as_dvec3();
                    n.x = 0.0;
                    n.normalize_or_zero() * MARKER_HEIGHT
                })
                .unwrap_or(DVec3::ZERO);
            for (i, row) in session.head_normalised(mk)?.iter().enumerate() {
                let t = mk.time(i);
                let ei = frame_index(&ema.times, t);
                if let (Some(p), Some(e)) = (row[mi], ema.coils[c][ei]) {
                    let mut q = session.to_model.apply(p) - skin;
                    q.x = 0.0;
                    from.push(e);
                    to.push(q);
                }
            }
        }
    }
    Ok((from, to))
}
