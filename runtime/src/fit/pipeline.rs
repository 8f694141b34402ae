//! The whole pipeline over a session of utterances: pre-processing into the model's frame
//! (section 4.1), inner-lip estimation (4.2), virtual markers at the reference frame and the
//! per-frame fit (4.3), and the data of the correlation analysis (5).

use glam::DVec3;

use super::innerlip::InnerLipEstimator;
use super::objective::{Objective, Target, Weights};
use super::optimiser::{Optimiser, Settings};
use super::preprocess::{self, Midsagittal, Similarity};
use super::recording::{EmaRecording, MarkerRecording};
use super::simulate::{MARKER_RATE, OUTER_LIP};
use super::sparse::SparseModel;
use crate::coart::{Evaluator, Mapping};
use crate::error::{Error, Result};
use crate::model::{Model, VirtualMarker};
use crate::phoneme::{Features, Place, Timeline};
use crate::track::Track;

/// One utterance's recordings.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Name.
    pub name: String,
    /// Corpus name (for the correlation table).
    pub corpus: String,
    /// Markers, if recorded.
    pub markers: Option<MarkerRecording>,
    /// EMA, if recorded.
    pub ema: Option<EmaRecording>,
    /// Phone labels.
    pub labels: Timeline,
}

/// One utterance in the model's frame at the marker rate (60 Hz without markers).
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Point names (face markers, then `inner_upper`, `inner_lower` when estimated, then coils).
    pub names: Vec<String>,
    /// Which points are midsagittal coils.
    pub planar: Vec<bool>,
    /// `points[i][k]`: point `k` at frame `i`, model frame, mm: what is fitted (face markers
    /// low-passed at [`Session::marker_cutoff`], coils at 25 Hz).
    pub points: Vec<Vec<Option<DVec3>>>,
    /// `measured[i][k]`: face marker `k` (the first points) at frame `i` as measured (head
    /// motion removed, in the model frame, not filtered): what the marker residual is
    /// measured against.
    pub measured: Vec<Vec<Option<DVec3>>>,
    /// Frames outside silent pauses.
    pub speech: Vec<bool>,
    /// Frames labelled bilabial.
    pub bilabial: Vec<bool>,
}

/// The session's alignment: what maps every utterance into the model's frame.
#[derive(Debug, Clone)]
pub struct Session {
    /// The model, scaled to the speaker (the paper scales the model).
    pub model: Model,
    /// The model scale applied.
    pub scale: f64,
    /// The tongue's scale relative to the scaled model's (1: not estimated).
    pub tongue_scale: f64,
    /// What [`search_placement`] chose: the rotation of the EMA placement about the upper
    /// incisor (degrees), the tongue scale, and their score (mm).
    pub placement_search: Option<(f64, f64, f64)>,
    /// How far [`search_placement`] moved the jaw's pivot (up, forward), mm.
    pub jaw_pivot_move: (f64, f64),
    /// The gains [`search_placement`] put on the lip and on the tongue displacement fields.
    pub motion_gains: (f64, f64),
    /// The model's parameters at the reference frame (given, estimated from the landmarks by
    /// [`estimate_reference`], or the coarticulation mapping's at the reference time).
    pub y_ref: Vec<f64>,
    /// Reference utterance index and its reference time, s.
    pub reference: (usize, f64),
    /// Start and end of the reference segment, s.
    pub reference_span: (f64, f64),
    /// How the reference frame was chosen.
    pub reference_kind: ReferenceKind,
    /// How the coils are attached (and so how the EMA is placed).
    pub attach: Attach,
    /// Head-mount reference positions (raw, at the reference frame) and marker names.
    pub mount: Vec<(String, DVec3)>,
    /// Data (head-normalised) → model frame.
    pub to_model: Similarity,
    /// EMA → model midsagittal plane.
    pub ema_place: Option<Midsagittal>,
    /// RMS distance of the ICP at the reference frame, mm.
    pub icp_rms: f64,
    /// Cut-off of the zero-phase low-pass filter on the face markers (after head-motion
    /// normalisation), Hz; 0 or at least the Nyquist frequency: none.
    pub marker_cutoff: f64,
}

/// Default cut-off of the low-pass filter on the face markers, Hz: well above lip and jaw
/// movement (below 10 Hz) and well below the 30 Hz Nyquist frequency of 60 Hz motion capture.
pub const MARKER_CUTOFF: f64 = 12.0;

/// Low-passes each coordinate of a point's trajectory (zero phase, 0.5 s of taps); gaps stay
/// gaps (they are bridged for the filter only).
fn low_pass_points(series: &[Option<DVec3>], rate: f64, cutoff: f64) -> Vec<Option<DVec3>> {
    if cutoff <= 0.0 || cutoff >= rate / 2.0 || series.len() < 3 {
        return series.to_vec();
    }
    let taps = (rate * 0.5).round().max(4.0) as usize;
    let axis = |a: usize| {
        let raw: Vec<Option<f64>> = series.iter().map(|p| p.map(|v| v[a])).collect();
        preprocess::low_pass(&raw, 1.0 / rate, cutoff, taps)
    };
    let (x, y, z) = (axis(0), axis(1), axis(2));
    series
        .iter()
        .enumerate()
        .map(|(i, p)| match (p, x[i], y[i], z[i]) {
            (Some(_), Some(x), Some(y), Some(z)) => Some(DVec3::new(x, y, z)),
            _ => None,
        })
        .collect()
}

fn is_bilabial(phone: &str) -> bool {
    crate::phoneme::lookup(phone).is_some_and(|l| {
        matches!(
            l.phone.features,
            Features::Consonant {
                place: Place::Bilabial,
                ..
            }
        )
    })
}

fn base(phone: &str) -> String {
    phone.replace('ː', "")
}

/// How the reference frame was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceKind {
    /// At a time the user gave (`--reference-time`).
    Given,
    /// The [p] of [apa] (the paper's).
    Apa,
    /// A rest frame: the middle of the longest silent pause.
    Rest,
    /// A bilabial closure (between vowels where there is one).
    Bilabial,
}

impl ReferenceKind {
    /// A short description for reports.
    pub fn describe(self) -> &'static str {
        match self {
            ReferenceKind::Given => "the given time",
            ReferenceKind::Apa => "the [p] of [apa]",
            ReferenceKind::Rest => "a rest frame (the middle of the longest pause)",
            ReferenceKind::Bilabial => "a bilabial closure",
        }
    }
}

/// The reference frame: the middle of the segment [`find_reference_segment`] chooses.
pub fn find_reference(recs: &[Recording]) -> Result<(usize, f64)> {
    let (ri, a, b) = find_reference_segment(recs)?;
    Ok((ri, (a + b) / 2.0))
}

/// The reference segment: the utterance index and the start and end of the [p] of [apa] (else
/// a rest frame from the longest pause, else the first bilabial between vowels, else the first
/// bilabial), seconds.
pub fn find_reference_segment(recs: &[Recording]) -> Result<(usize, f64, f64)> {
    choose_reference(recs, None).map(|(ri, a, b, _)| (ri, a, b))
}

/// The time span the recordings of `r` cover, seconds.
fn recorded_span(r: &Recording) -> Option<(f64, f64)> {
    match (&r.markers, &r.ema) {
        (Some(m), _) if !m.frames.is_empty() => {
            Some((0.0, (m.frames.len() - 1) as f64 / m.rate.max(1e-9)))
        }
        (_, Some(e)) if !e.times.is_empty() => Some((e.times[0], e.times[e.times.len() - 1])),
        _ => None,
    }
}

/// The reference segment and how it was chosen: `given` (utterance, time) if set (a 0.1 s
/// span around it), else the [p] of [apa], else a rest frame (the middle 0.1 s of the longest
/// silent pause the recordings cover, at least 0.06 s long), else a bilabial between vowels,
/// else any bilabial.
pub fn choose_reference(
    recs: &[Recording],
    given: Option<(usize, f64)>,
) -> Result<(usize, f64, f64, ReferenceKind)> {
    if let Some((ri, t)) = given {
        let r = recs.get(ri).ok_or_else(|| {
            Error::Invalid(format!(
                "reference utterance {ri}: there are {}",
                recs.len()
            ))
        })?;
        let (a, b) = recorded_span(r)
            .ok_or_else(|| Error::Invalid(format!("{}: no recorded frames", r.name)))?;
        if !t.is_finite() || t < a || t > b {
            return Err(Error::Invalid(format!(
                "--reference-time {t} s is outside {}'s recording ({a:.3}-{b:.3} s)",
                r.name
            )));
        }
        return Ok((
            ri,
            (t - 0.05).max(a),
            (t + 0.05).min(b),
            ReferenceKind::Given,
        ));
    }
    for (ri, r) in recs.iter().enumerate() {
        let s = r.labels.segments();
        for w in s.windows(3) {
            if base(&w[0].phone) == "a" && base(&w[1].phone) == "p" && base(&w[2].phone) == "a" {
                return Ok((ri, w[1].start, w[1].end, ReferenceKind::Apa));
            }
        }
    }
    let mut rest: Option<(f64, usize, f64, f64)> = None;
    for (ri, r) in recs.iter().enumerate() {
        let Some((lo, hi)) = recorded_span(r) else {
            continue;
        };
        for s in r.labels.segments().iter().filter(|s| s.is_pause()) {
            let (a, b) = (s.start.max(lo), s.end.min(hi));
            let d = b - a;
            if d >= 0.06 && rest.is_none_or(|x| d > x.0) {
                let c = (a + b) / 2.0;
                let h = (d / 4.0).min(0.05);
                rest = Some((d, ri, c - h, c + h));
            }
        }
    }
    if let Some((_, ri, a, b)) = rest {
        return Ok((ri, a, b, ReferenceKind::Rest));
    }
    for (ri, r) in recs.iter().enumerate() {
        let s = r.labels.segments();
        for w in s.windows(3) {
            if is_bilabial(&w[1].phone) && is_vowel(&w[0].phone) && is_vowel(&w[2].phone) {
                return Ok((ri, w[1].start, w[1].end, ReferenceKind::Bilabial));
            }
        }
    }
    for (ri, r) in recs.iter().enumerate() {
        if let Some(s) = r.labels.segments().iter().find(|s| is_bilabial(&s.phone)) {
            return Ok((ri, s.start, s.end, ReferenceKind::Bilabial));
        }
    }
    Err(Error::Invalid(
        "no reference frame: no utterance has a pause of at least 0.06 s or a bilabial; give --reference-time".into(),
    ))
}

fn is_vowel(phone: &str) -> bool {
    crate::phoneme::lookup(phone).is_some_and(|l| {
        matches!(
            l.phone.features,
            Features::Vowel { .. } | Features::Diphthong { .. }
        )
    })
}

fn scale_model(model: &Model, k: f32) -> Model {
    let mut m = model.clone();
    for mesh in &mut m.meshes {
        for p in &mut mesh.positions {
            *p *= k;
        }
    }
    for f in &mut m.displacements {
        for d in &mut f.deltas {
            *d *= k;
        }
    }
    for j in &mut m.joints {
        for mo in &mut j.motions {
            match mo {
                crate::model::Motion::Rotation { pivot, .. } => *pivot *= k,
                crate::model::Motion::Translation { mm_per_unit, .. } => *mm_per_unit *= k,
            }
        }
    }
    m
}

/// Cut-off of the low-pass filter on the head-mount trajectories, Hz.
pub const MOUNT_CUTOFF: f64 = 2.0;

fn frame_at(rate: f64, t: f64) -> usize {
    (t * rate).round().max(0.0) as usize
}

impl Session {
    /// Aligns a session: the reference frame, head-mount reference, similarity ICP and EMA
    /// placement. The model's reference parameters are `y_ref` when given (the paper adjusts
    /// the model by hand to the reference segment), else the default coarticulation mapping's
    /// values at the reference time.
    pub fn align(model: &Model, recs: &[Recording], y_ref: Option<&[f64]>) -> Result<Session> {
        Session::align_at(model, recs, y_ref, None, Attach::Landmarks)
    }

    /// [`Session::align`] with the reference frame at `given` (utterance, time) when set (see
    /// [`choose_reference`]).
    pub fn align_at(
        model: &Model,
        recs: &[Recording],
        y_ref: Option<&[f64]>,
        given: Option<(usize, f64)>,
        attach: Attach,
    ) -> Result<Session> {
        let (ri, span_a, span_b, kind) = choose_reference(recs, given)?;
        let t_ref = (span_a + span_b) / 2.0;
        let mut yf = vec![0.0f32; model.parameters.len()];
        match y_ref {
            Some(y) if y.len() == yf.len() => {
                for (o, v) in yf.iter_mut().zip(y) {
                    *o = *v as f32;
                }
            }
            Some(y) => {
                return Err(Error::Invalid(format!(
                    "{} reference values for {} parameters",
                    y.len(),
                    yf.len()
                )))
            }
            None => {
                let mut eval = Evaluator::new(&Mapping::default_mapping(), model)?;
                eval.set_timeline(&recs[ri].labels);
                eval.eval(t_ref, &mut yf);
            }
        }
        let y_ref: Vec<f64> = yf.iter().map(|&v| f64::from(v)).collect();
        let mut pose = model.rest_pose();
        model.deform(&yf, &mut pose);
        let mut session = Session {
            model: model.clone(),
            scale: 1.0,
            tongue_scale: 1.0,
            placement_search: None,
            jaw_pivot_move: (0.0, 0.0),
            motion_gains: (1.0, 1.0),
            y_ref,
            reference: (ri, t_ref),
            reference_span: (span_a, span_b),
            reference_kind: kind,
            attach,
            mount: Vec::new(),
            to_model: Similarity::IDENTITY,
            ema_place: None,
            icp_rms: 0.0,
            marker_cutoff: MARKER_CUTOFF,
        };
        if let Some(mk) = &recs[ri].markers {
            let fi = frame_at(mk.rate, t_ref).min(mk.frames.len().saturating_sub(1));
            let row = mk
                .frames
                .get(fi)
                .ok_or_else(|| Error::Invalid(format!("{}: no marker frames", recs[ri].name)))?;
            for (k, n) in mk.names.iter().enumerate() {
                if n.starts_with("mount") {
                    let p = row[k].ok_or_else(|| {
                        Error::Invalid(format!(
                            "{}: head-mount marker `{n}` missing at the reference frame",
                            recs[ri].name
                        ))
                    })?;
                    session.mount.push((n.clone(), p));
                }
            }
            if session.mount.len() < 3 {
                return Err(Error::Invalid(format!(
                    "{}: at least three head-mount markers (names starting with `mount`) are needed",
                    recs[ri].name
                )));
            }
            // Similarity ICP of the face markers onto the skin at the reference pose, started
            // from the markers named after landmarks.
            let skin = model
                .mesh_index("skin")
                .ok_or_else(|| Error::Model("the model has no `skin` mesh".into()))?;
            let (mut from, mut to, mut pts) = (Vec::new(), Vec::new(), Vec::new());
            for (k, n) in mk.names.iter().enumerate() {
                let Some(p) = row[k] else { continue };
                if n.starts_with("mount") {
                    continue;
                }
                pts.push(p);
                if let Some(at) = model.landmark(n) {
                    let v = model.position(&pose, at).as_dvec3();
                    let nrm = pose.normals[at.mesh][at.vertex as usize].as_dvec3();
                    from.push(p);
                    to.push(v + nrm * MARKER_HEIGHT);
                }
            }
            let start = preprocess::kabsch(&from, &to, true).unwrap_or(Similarity::IDENTITY);
            let anchors: Vec<(DVec3, DVec3)> =
                from.iter().copied().zip(to.iter().copied()).collect();
            let (t, rms) = preprocess::similarity_icp(
                &pts,
                &pose.positions[skin],
                &model.meshes[skin].triangles,
                MARKER_HEIGHT,
                &anchors,
                start,
                40,
                1e-4,
            );
            // Scale the model by 1/s instead of the data: data → rigid (R p + t/s).
            let k = 1.0 / t.scale;
            session.scale = k;
            session.to_model = Similarity {
                rotation: t.rotation,
                scale: 1.0,
                translation: t.translation * k,
            };
            session.icp_rms = rms * k;
            session.model = scale_model(model, k as f32);
        }
        // EMA placement.
        if let (Some(ema), Attach::Data) = (&recs[ri].ema, attach) {
            // The coils' sites are unknown: only the head-fixed reference coils place the EMA
            // (the upper incisor on the incisal edge, the nose bridge on the nasion), and with
            // markers the upper-lip coil on its marker. One reference coil: the EMA's axes are
            // kept (a head-corrected recording's x is about the occlusal plane's).
            let mut pose = session.model.rest_pose();
            session.model.deform(&yf, &mut pose);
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
        } else if let Some(ema) = &recs[ri].ema {
            if recs[ri].markers.is_none() {
                // No markers, so no ICP: the model is scaled by the spread of the coils at the
                // reference frame against that of their sites on the model.
                let mut pose = model.rest_pose();
                model.deform(&yf, &mut pose);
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
            session.model.deform(&yf, &mut pose);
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
            if recs[ri].markers.is_none() {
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
            if let (Some(mk), Some(c)) = (&recs[ri].markers, ema.index("upper_lip")) {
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
        }
        Ok(session)
    }

    /// `mk`'s frames with the head motion removed: each mapped by the rotation that puts the
    /// (low-passed) mount markers on their reference positions.
    fn head_normalised(&self, mk: &MarkerRecording) -> Result<Vec<Vec<Option<DVec3>>>> {
        let idx = self.mount_indices(mk)?;
        let refs: Vec<DVec3> = self.mount.iter().map(|m| m.1).collect();
        let mut frames = mk.frames.clone();
        preprocess::normalise_head_motion(&mut frames, &idx, &refs, mk.rate, MOUNT_CUTOFF);
        Ok(frames)
    }

    fn mount_indices(&self, mk: &MarkerRecording) -> Result<Vec<usize>> {
        self.mount
            .iter()
            .map(|(n, _)| {
                mk.index(n)
                    .ok_or_else(|| Error::Invalid(format!("head-mount marker `{n}` is missing")))
            })
            .collect()
    }

    /// Brings one utterance into the model frame at the marker rate: head motion removed,
    /// the similarity applied, EMA low-passed (25 Hz), resampled and placed.
    pub fn prepare(&self, rec: &Recording) -> Result<Prepared> {
        let (nf, rate) = match (&rec.markers, &rec.ema) {
            (Some(m), _) => (m.frames.len(), m.rate),
            (None, Some(e)) => (
                ((e.times.last().copied().unwrap_or(0.0) - e.times[0]) * MARKER_RATE) as usize + 1,
                MARKER_RATE,
            ),
            (None, None) => {
                return Err(Error::Invalid(format!(
                    "{}: neither markers nor EMA",
                    rec.name
                )))
            }
        };
        let mut names = Vec::new();
        let mut planar = Vec::new();
        let mut points = vec![Vec::new(); nf];
        let mut measured = vec![Vec::new(); nf];
        if let Some(mk) = &rec.markers {
            let frames = self.head_normalised(mk)?;
            for (k, n) in mk.names.iter().enumerate() {
                if n.starts_with("mount") {
                    continue;
                }
                names.push(n.clone());
                planar.push(false);
                let series: Vec<Option<DVec3>> = frames
                    .iter()
                    .map(|row| row[k].map(|p| self.to_model.apply(p)))
                    .collect();
                let smooth = low_pass_points(&series, mk.rate, self.marker_cutoff);
                for (i, (raw, p)) in series.into_iter().zip(smooth).enumerate() {
                    measured[i].push(raw);
                    points[i].push(p);
                }
            }
        }
        if let Some(ema) = &rec.ema {
            let place = self.ema_place.unwrap_or(Midsagittal {
                angle: 0.0,
                ty: 0.0,
                tz: 0.0,
            });
            let dt = (ema.times[ema.times.len() - 1] - ema.times[0]) / (ema.times.len() - 1) as f64;
            for (c, n) in ema.names.iter().enumerate() {
                if !FITTED_COILS.contains(&n.as_str()) {
                    continue; // head-fixed references (placement only) and unknown coils
                }
                let axis = |a: usize| -> Vec<Option<f64>> {
                    let raw: Vec<Option<f64>> =
                        ema.coils[c].iter().map(|p| p.map(|v| v[a])).collect();
                    preprocess::low_pass(&raw, dt, 25.0, 30)
                };
                let (fx, fy) = (axis(0), axis(1));
                names.push(n.clone());
                planar.push(true);
                for (i, row) in points.iter_mut().enumerate() {
                    let t = i as f64 / rate;
                    let x = preprocess::interpolate(&ema.times, &fx, t);
                    let y = preprocess::interpolate(&ema.times, &fy, t);
                    row.push(match (x, y) {
                        (Some(x), Some(y)) => Some(place.apply(DVec3::new(x, y, 0.0))),
                        _ => None,
                    });
                }
            }
        }
        let speech = preprocess::speech_frames(&rec.labels, rate, nf);
        let bilabial = (0..nf)
            .map(|i| {
                let t = i as f64 / rate;
                rec.labels
                    .segments()
                    .iter()
                    .any(|s| t >= s.start && t < s.end && is_bilabial(&s.phone))
            })
            .collect();
        Ok(Prepared {
            names,
            planar,
            points,
            measured,
            speech,
            bilabial,
        })
    }
}

fn frame_index(times: &[f64], t: f64) -> usize {
    times
        .partition_point(|&x| x < t)
        .min(times.len().saturating_sub(1))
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

/// The coils fitted (on the tongue, jaw and lips); the others (`upper_incisor`, `nose_bridge`,
/// the mastoids: head-fixed references; `velum` and unknown names) are not.
pub const FITTED_COILS: [&str; 6] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "lower_incisor",
    "upper_lip",
    "lower_lip",
];

/// Height of a face marker's centre above the skin, mm, where a marker sits on a landmark
/// (the simulator's markers; a typical 4 mm hemispherical marker on tape).
pub const MARKER_HEIGHT: f64 = 2.0;

/// The model landmark a point is attached at: a face marker named after a landmark, or an EMA
/// coil by its conventional site (`tongue_tip` is the front-most tongue coil, about 8 mm behind
/// the tip: landmark `tongue_blade`).
pub fn point_landmark(name: &str) -> &str {
    match name {
        "tongue_tip" => "tongue_blade",
        "lower_incisor" => "lower_incisor_tip",
        "upper_incisor" => "upper_incisor_tip",
        "upper_lip" => "upper_lip_outer_mid",
        "lower_lip" => "lower_lip_outer_mid",
        "inner_upper" => "upper_lip_inner_mid",
        "inner_lower" => "lower_lip_inner_mid",
        other => other,
    }
}

fn point_mesh(model: &Model, name: &str) -> Option<usize> {
    let m = match name {
        "tongue_tip" | "tongue_body" | "tongue_dorsum" => "tongue",
        "lower_incisor" => "lower_teeth",
        "upper_incisor" => "upper_teeth",
        _ => "skin",
    };
    model.mesh_index(m)
}

/// The points of the reference frame: each point averaged over the frames of the middle half
/// of the reference segment (and the frame nearest its middle) where it is present, which
/// keeps the marker noise of a single frame out of eq. 7's coordinates; where a gap covers
/// those, over the whole segment; failing that, the nearest frame within 0.1 s of it.
pub fn reference_row(session: &Session, reference: &Prepared) -> Vec<Option<DVec3>> {
    let (a, b) = session.reference_span;
    let n = reference.points.len();
    let within = |lo: f64, hi: f64| -> Vec<usize> {
        (0..n)
            .filter(|&i| {
                let t = i as f64 / MARKER_RATE;
                t >= lo - 1e-9 && t <= hi + 1e-9
            })
            .collect()
    };
    let q = (b - a) / 4.0;
    let centre = frame_at(MARKER_RATE, (a + b) / 2.0).min(n.saturating_sub(1));
    // The middle half of the segment; where a gap covers it, the whole segment; then the
    // nearest frame within 0.1 s of it.
    let mut windows = vec![within(a + q, b - q), within(a, b)];
    windows[0].push(centre);
    windows.push(within(a - 0.1, b + 0.1));
    (0..reference.names.len())
        .map(|k| {
            let mean = |frames: &[usize]| {
                let (sum, c) = frames
                    .iter()
                    .filter_map(|&i| reference.points.get(i).and_then(|r| r[k]))
                    .fold((DVec3::ZERO, 0usize), |(s, c), p| (s + p, c + 1));
                (c > 0).then(|| sum / c as f64)
            };
            mean(&windows[0]).or_else(|| mean(&windows[1])).or_else(|| {
                windows[2]
                    .iter()
                    .filter(|&&i| reference.points.get(i).is_some_and(|r| r[k].is_some()))
                    .min_by_key(|&&i| i.abs_diff(centre))
                    .and_then(|&i| reference.points[i][k])
            })
        })
        .collect()
}

/// Triangle `t` rotated (same winding) to start with its vertex `v` (unchanged when `v` is not
/// one of its corners).
fn starting_at(t: &[u32; 3], v: u32) -> [u32; 3] {
    match t.iter().position(|&x| x == v) {
        Some(1) => [t[1], t[2], t[0]],
        Some(2) => [t[2], t[0], t[1]],
        _ => *t,
    }
}

/// The lip region a marker named `upper_lip…` or `lower_lip…` stays on (at the bilabial
/// reference both lips touch), if `mesh` has it.
fn lip_region<'a>(model: &'a Model, name: &str, mesh: usize) -> Option<&'a crate::model::Region> {
    let lip = if name.starts_with("upper_lip") {
        "upper_lip"
    } else if name.starts_with("lower_lip") {
        "lower_lip"
    } else {
        return None;
    };
    model.region(lip).filter(|r| r.mesh == mesh)
}

/// A triangle of `mesh` at `v1`, rotated to start with it, on which eq. 7 is solvable for `p`.
fn marker_at_vertex(
    name: &str,
    model: &Model,
    pose: &crate::model::Pose,
    mesh: usize,
    v1: u32,
    p: DVec3,
) -> Option<VirtualMarker> {
    model.meshes[mesh]
        .triangles
        .iter()
        .filter(|t| t.contains(&v1))
        .find_map(|t| {
            VirtualMarker::fit(name, model, pose, mesh, starting_at(t, v1), p.as_vec3()).ok()
        })
}

/// Virtual markers (eq. 7) for the points of the reference utterance at the reference frame
/// (see [`reference_row`]). A point named after a landmark (or a coil at its site, see
/// [`point_landmark`]) is attached at that vertex; any other at the nearest surface triangle
/// (lip markers only on their own lip, since both lips touch at the bilabial reference), its
/// `v1` the triangle's vertex nearest the point.
pub fn virtual_markers(session: &Session, reference: &Prepared) -> Result<Vec<VirtualMarker>> {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut pose = model.rest_pose();
    model.deform(&yf, &mut pose);
    let row = reference_row(session, reference);
    let mut out = Vec::new();
    for (k, name) in reference.names.iter().enumerate() {
        let p = row[k].ok_or_else(|| {
            Error::Invalid(format!("point `{name}` is missing at the reference frame"))
        })?;
        let mesh = point_mesh(model, name)
            .ok_or_else(|| Error::Model(format!("no mesh for point `{name}`")))?;
        let landmark = model
            .landmark(point_landmark(name))
            .filter(|at| at.mesh == mesh)
            .filter(|_| !(reference.planar[k] && session.attach == Attach::Data))
            .map(|at| at.vertex);
        let region = lip_region(model, name, mesh);
        let inside = |v: u32| region.is_none_or(|r| r.vertices.binary_search(&v).is_ok());
        let pos = &pose.positions[mesh];
        let v1 = landmark.unwrap_or_else(|| {
            if reference.planar[k] {
                // A coil: the nearest vertex (of its lip for a lip coil), across the midline
                // counted three times over.
                let mut best = (f64::INFINITY, 0u32);
                for (i, q) in pos.iter().enumerate() {
                    if !inside(i as u32) {
                        continue;
                    }
                    let mut d = q.as_dvec3() - p;
                    d.x *= 3.0;
                    if d.length_squared() < best.0 {
                        best = (d.length_squared(), i as u32);
                    }
                }
                return best.1;
            }
            // The nearest surface triangle, and its vertex nearest the point.
            let pf = p.as_vec3();
            let mut best = (f32::INFINITY, 0u32);
            for t in &model.meshes[mesh].triangles {
                if !t.iter().all(|&v| inside(v)) {
                    continue;
                }
                let [a, b, c] = t.map(|v| pos[v as usize]);
                let cp = crate::model::geometry::closest_point_on_triangle(pf, a, b, c);
                let d = (cp - pf).length_squared();
                if d < best.0 {
                    let v = *t
                        .iter()
                        .min_by(|&&x, &&y| {
                            (pos[x as usize] - cp)
                                .length_squared()
                                .total_cmp(&(pos[y as usize] - cp).length_squared())
                        })
                        .unwrap_or(&t[0]);
                    best = (d, v);
                }
            }
            best.1
        });
        out.push(
            marker_at_vertex(name, model, &pose, mesh, v1, p).ok_or_else(|| {
                Error::Invalid(format!("no virtual marker could be attached for `{name}`"))
            })?,
        );
    }
    Ok(out)
}

/// Estimates the model's parameters at the reference frame (what the paper adjusted by hand):
/// the points named after landmarks (and the coils at their sites) are taken as those vertices,
/// face markers [`MARKER_HEIGHT`] above the skin, and eq. 12 is minimised for them from the
/// session's current reference parameters.
pub fn estimate_reference(
    session: &Session,
    reference: &Prepared,
    weights: Weights,
    coils: bool,
) -> Result<Vec<f64>> {
    let model = &session.model;
    let row = reference_row(session, reference);
    let mut markers = Vec::new();
    let mut targets = Vec::new();
    for (k, name) in reference.names.iter().enumerate() {
        let (Some(p), Some(mesh)) = (row[k], point_mesh(model, name)) else {
            continue;
        };
        if name.starts_with("inner_") || (reference.planar[k] && !coils) {
            continue;
        }
        let Some(at) = model
            .landmark(point_landmark(name))
            .filter(|at| at.mesh == mesh)
        else {
            continue;
        };
        let Some(t) = model.meshes[mesh]
            .triangles
            .iter()
            .find(|t| t.contains(&at.vertex))
        else {
            continue;
        };
        let rot = starting_at(t, at.vertex);
        let height =
            if reference.planar[k] || mesh != model.mesh_index("skin").unwrap_or(usize::MAX) {
                0.0
            } else {
                MARKER_HEIGHT * session.scale
            };
        markers.push(VirtualMarker {
            name: name.clone(),
            mesh,
            vertices: rot,
            coords: [0.0, 0.0, height as f32],
        });
        targets.push(Target {
            p: Some(p),
            planar: reference.planar[k],
        });
    }
    let mut y = session.y_ref.clone();
    if markers.len() < 4 {
        return Ok(y);
    }
    let obj = objective(session, &markers, weights);
    // What these points cannot see stays at its neutral value (not wherever the optimiser
    // would push it).
    let planar: Vec<bool> = targets.iter().map(|t| t.planar).collect();
    let free = observable(&obj, &y, &planar);
    for (k, f) in free.iter().enumerate() {
        if !f {
            y[k] = f64::from(model.parameters[k].neutral);
        }
    }
    let mut opt = Optimiser::new(Settings {
        max_iterations: 60,
        ..Settings::default()
    });
    opt.fit_frame(&obj, &targets, &mut y, Some(&free));
    Ok(y)
}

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
    /// `point_residual[i][k]`: point `k`'s residual at frame `i`, mm (NaN where not fitted or
    /// missing; a coil's midsagittal components only).
    pub point_residual: Vec<Vec<f64>>,
}

/// A parameter whose Jacobian (over all points, a coil's midsagittal components only) is below
/// this fraction of the largest parameter's is not fitted.
pub const OBSERVABLE: f64 = 0.02;

/// Which parameters the points can see at the reference pose (see [`OBSERVABLE`]). The others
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
    let top = norms.iter().copied().fold(0.0, f64::max);
    (0..np).map(|k| norms[k] > OBSERVABLE * top).collect()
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

/// Everything `resynth` computes for a session.
#[derive(Debug, Clone)]
pub struct Resynthesis {
    /// The alignment.
    pub session: Session,
    /// The utterances in the model frame (with inner-lip points when markers were given).
    pub prepared: Vec<Prepared>,
    /// The inner-lip estimator, when markers were given.
    pub inner_lip: Option<InnerLipEstimator>,
    /// Why the inner lips were left out although the eight outer-lip markers were there.
    pub inner_lip_skipped: Option<String>,
    /// The virtual markers.
    pub markers: Vec<VirtualMarker>,
    /// The fits, one per utterance.
    pub fitted: Vec<Fitted>,
    /// Fitting passes over every frame (1 + the most of [`Options::refine_markers`] and
    /// [`Options::refine_coils`]).
    pub passes: usize,
    /// Which parameters were fitted (see [`observable`]); the others held their reference value.
    pub free: Vec<bool>,
    /// Wall-clock seconds spent in the per-frame fits of all passes (one thread).
    pub fit_seconds: f64,
    /// CPU seconds of the fitting thread (Linux: `/proc/thread-self/stat`, 10 ms resolution),
    /// `None` elsewhere; on a loaded machine this, not the wall clock, gives frames/s per core.
    pub fit_cpu_seconds: Option<f64>,
}

/// CPU time (user + system) of the calling thread, seconds, where the OS tells it (Linux).
pub fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

/// How [`resynthesise`] fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The weights and distance of eq. 12.
    pub weights: Weights,
    /// See [`Session::marker_cutoff`].
    pub marker_cutoff: f64,
    /// Rounds of: re-attach every face marker where it best follows the fitted motion over the
    /// whole session ([`refine_markers`]), fit again. 0 (the paper's eq. 7 as it stands) by
    /// default; the alternation converges slowly, 4 rounds get most of it.
    pub refine_markers: usize,
    /// The reference frame (utterance index, time in seconds); `None` chooses one (see
    /// [`choose_reference`]).
    pub reference: Option<(usize, f64)>,
    /// Where the EMA coils sit on the model.
    pub attach: Attach,
    /// Rounds of re-attaching every coil where the model's surface best follows it over the
    /// session ([`refine_coils`]) and fitting again (with [`Attach::Data`]).
    pub refine_coils: usize,
    /// With [`Attach::Data`]: estimate the EMA placement's rotation (EMA alone), the jaw pivot,
    /// the motion gains and the tongue's scale ([`search_placement`]).
    pub search_placement: bool,
}

/// Where the EMA coils are attached on the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attach {
    /// At their conventional landmarks (`tongue_blade`, `tongue_body`, `tongue_dorsum`,
    /// `lower_incisor_tip`…), which also set the reference pose: right only where the coils were
    /// glued exactly there (the non-realistic simulator).
    Landmarks,
    /// Estimated from the data: each coil on the nearest surface of its articulator at the
    /// reference frame, then refined over the session ([`refine_coils`]); the coils take no
    /// part in estimating the reference pose.
    Data,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            weights: Weights::default(),
            marker_cutoff: MARKER_CUTOFF,
            refine_markers: 0,
            reference: None,
            attach: Attach::Landmarks,
            refine_coils: 3,
            search_placement: true,
        }
    }
}

/// Radius around a marker's attachment in which [`refine_markers`] looks, mm.
pub const REFINE_RADIUS: f32 = 5.0;

/// Re-attaches every face marker (not the coils, which are midsagittal) where it best follows
/// the fitted motion: over the triangles within [`REFINE_RADIUS`] of its vertex `v1` (on its
/// own lip for a lip marker) and each choice of `v1` among their corners, the coordinates
/// `(s, t, u)` of eq. 7 that minimise `Σ |q_i − p_i|²` over the fitted frames (every second
/// speech frame, the model posed at the fit), and the attachment with the least residual. Eq. 7
/// fixes `(s, t, u)` at one frame; a marker on a real face need not sit where the model's surface
/// moves as it does, and the whole session says better where it does.
pub fn refine_markers(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> Vec<VirtualMarker> {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    // Candidates per marker: (vertices, rotation applied).
    let mut cands: Vec<Vec<[u32; 3]>> = Vec::with_capacity(markers.len());
    let planar = &prepared[session.reference.0].planar;
    for (k, m) in markers.iter().enumerate() {
        if planar.get(k).copied().unwrap_or(true) {
            cands.push(Vec::new());
            continue;
        }
        let region = lip_region(model, &m.name, m.mesh);
        let inside = |v: u32| region.is_none_or(|r| r.vertices.binary_search(&v).is_ok());
        let pos = &rest.positions[m.mesh];
        let c = pos[m.vertices[0] as usize];
        let mut list = Vec::new();
        for t in &model.meshes[m.mesh].triangles {
            if !t.iter().all(|&v| inside(v))
                || !t
                    .iter()
                    .all(|&v| (pos[v as usize] - c).length() <= REFINE_RADIUS)
            {
                continue;
            }
            list.extend(t.iter().map(|&v| starting_at(t, v)));
        }
        cands.push(list);
    }
    // Normal equations per candidate: Σ AᵀA and Σ Aᵀ(p − v1), Σ |p − v1|².
    type Acc = (glam::DMat3, DVec3, f64);
    let mut acc: Vec<Vec<Acc>> = cands
        .iter()
        .map(|c| vec![(glam::DMat3::ZERO, DVec3::ZERO, 0.0); c.len()])
        .collect();
    let mut pose = model.rest_pose();
    let mut y = vec![0.0f32; model.parameters.len()];
    for (p, f) in prepared.iter().zip(fitted) {
        for i in (0..p.points.len()).filter(|&i| p.speech[i]).step_by(2) {
            if i >= f.track.len() {
                break;
            }
            y.copy_from_slice(f.track.frame(i));
            model.deform(&y, &mut pose);
            for (k, m) in markers.iter().enumerate() {
                let Some(target) = p.points[i].get(k).copied().flatten() else {
                    continue;
                };
                let pos = &pose.positions[m.mesh];
                let nrm = &pose.normals[m.mesh];
                for (ci, v) in cands[k].iter().enumerate() {
                    let v1 = pos[v[0] as usize].as_dvec3();
                    let a = glam::DMat3::from_cols(
                        pos[v[1] as usize].as_dvec3() - v1,
                        pos[v[2] as usize].as_dvec3() - v1,
                        nrm[v[0] as usize].as_dvec3().normalize_or_zero(),
                    );
                    let d = target - v1;
                    let e = &mut acc[k][ci];
                    e.0 += a.transpose() * a;
                    e.1 += a.transpose() * d;
                    e.2 += d.length_squared();
                }
            }
        }
    }
    markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let mut best = (f64::INFINITY, m.clone());
            for (ci, v) in cands[k].iter().enumerate() {
                let (ata, atd, dd) = acc[k][ci];
                if ata.determinant().abs() < 1e-9 {
                    continue;
                }
                let c = ata.inverse() * atd;
                // Σ |A c − d|² = cᵀ AᵀA c − 2 cᵀ Aᵀd + Σ |d|².
                let r = c.dot(ata * c) - 2.0 * c.dot(atd) + dd;
                if r < best.0 {
                    best = (
                        r,
                        VirtualMarker {
                            name: m.name.clone(),
                            mesh: m.mesh,
                            vertices: *v,
                            coords: [c.x as f32, c.y as f32, c.z as f32],
                        },
                    );
                }
            }
            best.1
        })
        .collect()
}

/// Half-width of the midsagittal strip in which [`refine_coils`] looks for a coil's site, mm
/// (model scale 1).
pub const COIL_STRIP: f32 = 3.0;

/// Weight of a coil attachment's height `u` above its triangle in [`refine_coils`], per frame:
/// a coil glued to a deformable surface sits on it (a rigid body's coil, the jaw's, may sit
/// anywhere on it).
pub const COIL_HEIGHT_WEIGHT: f64 = 0.2;

/// Re-attaches every EMA coil where the model's surface best follows it over the session: over
/// the triangles of its articulator's midsagittal strip ([`COIL_STRIP`]; the whole tongue
/// length for a tongue coil, the lower teeth for the jaw coil, its own lip for a lip coil), the
/// coordinates `(s, t, u)` of eq. 7 that minimise the midsagittal `Σ |q_i − p_i|²` over the
/// fitted frames (every second speech frame), with a coil on a deformable surface kept near it
/// and within its triangle, and the attachment with the least residual. Face markers are
/// unchanged.
pub fn refine_coils(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> Vec<VirtualMarker> {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    let planar = &prepared[session.reference.0].planar;
    let strip = COIL_STRIP * session.scale as f32;
    let lower_teeth = model.mesh_index("lower_teeth");
    let mut cands: Vec<Vec<[u32; 3]>> = Vec::with_capacity(markers.len());
    for (k, m) in markers.iter().enumerate() {
        if !planar.get(k).copied().unwrap_or(false) {
            cands.push(Vec::new());
            continue;
        }
        let region = lip_region(model, &m.name, m.mesh);
        let inside = |v: u32| region.is_none_or(|r| r.vertices.binary_search(&v).is_ok());
        let pos = &rest.positions[m.mesh];
        let mut list = Vec::new();
        for t in &model.meshes[m.mesh].triangles {
            if t.iter()
                .all(|&v| inside(v) && pos[v as usize].x.abs() <= strip)
            {
                list.extend(t.iter().map(|&v| starting_at(t, v)));
            }
        }
        if list.is_empty() {
            list.push(m.vertices);
        }
        cands.push(list);
    }
    type Acc = (glam::DMat3, DVec3, f64, usize);
    let mut acc: Vec<Vec<Acc>> = cands
        .iter()
        .map(|c| vec![(glam::DMat3::ZERO, DVec3::ZERO, 0.0, 0); c.len()])
        .collect();
    let w = glam::DMat3::from_diagonal(DVec3::new(0.05, 1.0, 1.0));
    let mut pose = model.rest_pose();
    let mut y = vec![0.0f32; model.parameters.len()];
    for (p, f) in prepared.iter().zip(fitted) {
        for i in (0..p.points.len()).filter(|&i| p.speech[i]).step_by(2) {
            if i >= f.track.len() {
                break;
            }
            y.copy_from_slice(f.track.frame(i));
            model.deform(&y, &mut pose);
            for (k, m) in markers.iter().enumerate() {
                if cands[k].is_empty() {
                    continue;
                }
                let Some(target) = p.points[i].get(k).copied().flatten() else {
                    continue;
                };
                let pos = &pose.positions[m.mesh];
                let nrm = &pose.normals[m.mesh];
                for (ci, v) in cands[k].iter().enumerate() {
                    let v1 = pos[v[0] as usize].as_dvec3();
                    let a = glam::DMat3::from_cols(
                        pos[v[1] as usize].as_dvec3() - v1,
                        pos[v[2] as usize].as_dvec3() - v1,
                        nrm[v[0] as usize].as_dvec3().normalize_or_zero(),
                    );
                    let d = target - v1;
                    let e = &mut acc[k][ci];
                    e.0 += a.transpose() * w * a;
                    e.1 += a.transpose() * (w * d);
                    e.2 += d.dot(w * d);
                    e.3 += 1;
                }
            }
        }
    }
    markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let rigid = Some(m.mesh) == lower_teeth;
            let mut best = (f64::INFINITY, m.clone());
            for (ci, v) in cands[k].iter().enumerate() {
                let (mut ata, atd, dd, n) = acc[k][ci];
                if n == 0 {
                    continue;
                }
                if !rigid {
                    ata.z_axis.z += COIL_HEIGHT_WEIGHT * n as f64;
                }
                // A little ridge keeps (s, t) defined where the frames do not.
                for c in 0..3 {
                    ata.col_mut(c)[c] += 1e-6 * n as f64;
                }
                if ata.determinant().abs() < 1e-12 {
                    continue;
                }
                let c = ata.inverse() * atd;
                if !rigid && (c.x < -0.25 || c.y < -0.25 || c.x + c.y > 1.25) {
                    continue; // off its triangle: another candidate covers it
                }
                let r = c.dot(ata * c) - 2.0 * c.dot(atd) + dd;
                if r < best.0 {
                    best = (
                        r,
                        VirtualMarker {
                            name: m.name.clone(),
                            mesh: m.mesh,
                            vertices: *v,
                            coords: [c.x as f32, c.y as f32, c.z as f32],
                        },
                    );
                }
            }
            best.1
        })
        .collect()
}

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
pub const MOTION_GAINS: [f64; 6] = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5];

/// Moves of the jaw pivot (mm, up and forward) [`search_placement`] tries.
pub const JAW_PIVOT_MOVES: [f64; 7] = [-18.0, -12.0, -6.0, 0.0, 6.0, 12.0, 18.0];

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
pub const TONGUE_SCALES: [f64; 7] = [0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15];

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
    let total: usize = prepared
        .iter()
        .map(|p| p.speech.iter().filter(|&&s| s).count())
        .sum();
    let step = total.div_ceil(max_frames.max(1)).max(1);
    for p in &mut prepared {
        for (n, s) in p.speech.iter_mut().filter(|s| **s).enumerate() {
            *s = n % step == 0;
        }
    }
    let r = session.reference.0;
    let mut markers = virtual_markers(session, &prepared[r])?;
    let mut fitted = Vec::new();
    for pass in 0..=rounds {
        if pass > 0 {
            markers = refine_coils(session, &prepared, &fitted, &markers);
        }
        let obj = objective(session, &markers, weights);
        let free = observable(&obj, &session.y_ref, &prepared[r].planar);
        let mut opt = optimiser();
        fitted.clear();
        for p in &prepared {
            fitted.push(fit_utterance(session, &obj, &mut opt, p, &free, || {})?);
        }
    }
    let planar = &prepared[r].planar;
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
    Ok(res / nc.max(1) as f64 + 2.0 * over + SATURATION_COST * sat / frames.max(1) as f64)
}

/// Estimates, for a session with coils attached from the data, the rotation of the EMA
/// placement about the upper incisor (EMA alone: the EMA's axes need not be the model's), the
/// jaw pivot ([`JAW_PIVOT_MOVES`]), the lip (EMA alone) and tongue motion gains
/// ([`MOTION_GAINS`]) and the tongue's scale ([`TONGUE_SCALES`]): the combination with the least
/// [`placement_score`], by coordinate descent (the angles, then two sweeps over the others and
/// finer angles). Returns the session with them applied.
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
    let frames = if recs.iter().any(|r| r.markers.is_some()) {
        200
    } else {
        600
    };
    // (score, angle, tongue scale, pivot dy, pivot dz, lip gain, tongue gain)
    type Best = (f64, f64, f64, f64, f64, f64, f64);
    let with = |b: &Best| -> Session {
        let mut s = session.clone();
        s.ema_place = Some(rotate_place(base, b.1.to_radians(), centre));
        let mut m = if b.2 != 1.0 {
            scale_tongue(&model0, b.2 as f32)
        } else {
            model0.clone()
        };
        if b.3 != 0.0 || b.4 != 0.0 {
            m = move_jaw_pivot(&m, b.3 as f32, b.4 as f32);
        }
        if b.5 != 1.0 {
            m = scale_group(&m, crate::model::ParamGroup::Lips, b.5 as f32);
        }
        if b.6 != 1.0 {
            m = scale_group(&m, crate::model::ParamGroup::Tongue, b.6 as f32);
        }
        s.model = m;
        s.tongue_scale = b.2;
        s.jaw_pivot_move = (b.3, b.4);
        s.motion_gains = (b.5, b.6);
        s
    };
    let mut best: Best = (f64::INFINITY, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0);
    let try_one = |c: Best, best: &mut Best| -> Result<()> {
        let sc = placement_score(&with(&c), recs, weights, rounds, frames)?;
        if sc < best.0 {
            *best = (sc, c.1, c.2, c.3, c.4, c.5, c.6);
        }
        Ok(())
    };
    let start = |b: &Best| (0.0, b.1, b.2, b.3, b.4, b.5, b.6);
    // With markers the placement comes from the upper-lip coil's marker and the lips are seen
    // by the markers: only the jaw pivot, the tongue's gain and its scale are searched.
    let markers = recs.iter().any(|r| r.markers.is_some());
    let angles: &[f64] = if markers { &[0.0] } else { &PLACEMENT_ANGLES };
    for &a in angles {
        try_one((0.0, a, 1.0, 0.0, 0.0, 1.0, 1.0), &mut best)?;
    }
    // Two sweeps of coordinate descent: pivot, gains, tongue scale, finer angles.
    for _ in 0..2 {
        let b = start(&best);
        for dy in JAW_PIVOT_MOVES {
            for dz in JAW_PIVOT_MOVES {
                try_one((0.0, b.1, b.2, dy, dz, b.5, b.6), &mut best)?;
            }
        }
        let b = start(&best);
        for g in MOTION_GAINS
            .iter()
            .copied()
            .filter(|&g| !markers || g == 1.0)
        {
            try_one((0.0, b.1, b.2, b.3, b.4, g, b.6), &mut best)?;
        }
        let b = start(&best);
        for g in MOTION_GAINS {
            try_one((0.0, b.1, b.2, b.3, b.4, b.5, g), &mut best)?;
        }
        let b = start(&best);
        for k in TONGUE_SCALES {
            try_one((0.0, b.1, k, b.3, b.4, b.5, b.6), &mut best)?;
        }
        let b = start(&best);
        let fine: &[f64] = if markers {
            &[]
        } else {
            &[-6.0, -3.0, -1.5, 1.5, 3.0, 6.0]
        };
        for &d in fine {
            try_one((0.0, b.1 + d, b.2, b.3, b.4, b.5, b.6), &mut best)?;
        }
    }
    let mut s = with(&best);
    s.placement_search = Some((best.1, best.2, best.0));
    Ok(s)
}

/// Runs sections 4.1–4.3 over a session: align, prepare, estimate inner lips, define virtual
/// markers at the reference frame, fit every frame. `y_ref`: the model's parameters at the
/// reference frame (the paper adjusts them by hand); `None` estimates them from the points
/// named after landmarks ([`estimate_reference`]), alternating with the alignment twice.
/// `progress(done, total)` is called per frame.
pub fn resynthesise(
    model: &Model,
    recs: &[Recording],
    y_ref: Option<&[f64]>,
    options: &Options,
    mut progress: impl FnMut(usize, usize),
) -> Result<Resynthesis> {
    let weights = options.weights;
    if recs.is_empty() {
        return Err(Error::Invalid("an empty session: nothing to fit".into()));
    }
    let align = |y: Option<&[f64]>| {
        Session::align_at(model, recs, y, options.reference, options.attach).map(|mut s| {
            s.marker_cutoff = options.marker_cutoff;
            s
        })
    };
    let mut session = align(y_ref)?;
    let data = options.attach == Attach::Data;
    if y_ref.is_none() {
        if data && session.reference_kind == ReferenceKind::Rest {
            // At rest: the neutral pose, which the face markers (if any) then adjust.
            let neutral: Vec<f64> = model
                .parameters
                .iter()
                .map(|p| f64::from(p.neutral))
                .collect();
            session = align(Some(&neutral))?;
        }
        for _ in 0..2 {
            let p = session.prepare(&recs[session.reference.0])?;
            let y = estimate_reference(&session, &p, weights, !data)?;
            session = align(Some(&y))?;
        }
    }
    if data && options.search_placement && recs.iter().any(|r| r.ema.is_some()) {
        session = search_placement(session, recs, weights, options.refine_coils)?;
    }
    let mut prepared = recs
        .iter()
        .map(|r| session.prepare(r))
        .collect::<Result<Vec<_>>>()?;
    let has_lips = prepared
        .iter()
        .all(|p| OUTER_LIP.iter().all(|n| p.names.iter().any(|m| m == n)));
    let mut inner_lip_skipped = None;
    let inner_lip = if has_lips && recs.iter().all(|r| r.markers.is_some()) {
        // Too few bilabial frames (a small session) leaves the inner lips out, said why.
        match add_inner_lips(&mut prepared, 7) {
            Ok(e) => Some(e),
            Err(e) => {
                inner_lip_skipped = Some(e.to_string());
                None
            }
        }
    } else {
        None
    };
    for (p, r) in prepared.iter().zip(recs) {
        if p.names != prepared[session.reference.0].names {
            return Err(Error::Invalid(format!(
                "{}: its markers and coils differ from the reference utterance's",
                r.name
            )));
        }
    }
    let mut markers = virtual_markers(&session, &prepared[session.reference.0])?;
    let total: usize = prepared
        .iter()
        .map(|p| p.speech.iter().filter(|&&s| s).count())
        .sum();
    let coil_rounds = if data && prepared[session.reference.0].planar.iter().any(|&p| p) {
        options.refine_coils
    } else {
        0
    };
    let passes = 1 + options.refine_markers.max(coil_rounds);
    let mut done = 0;
    let start = std::time::Instant::now();
    let cpu0 = thread_cpu_seconds();
    let mut fitted = Vec::new();
    let mut free_last = vec![true; model.parameters.len()];
    for pass in 0..passes {
        if pass > 0 {
            if pass <= options.refine_markers {
                markers = refine_markers(&session, &prepared, &fitted, &markers);
            }
            if pass <= coil_rounds {
                markers = refine_coils(&session, &prepared, &fitted, &markers);
            }
        }
        let obj = objective(&session, &markers, weights);
        let free = observable(&obj, &session.y_ref, &prepared[session.reference.0].planar);
        free_last.clone_from(&free);
        let mut opt = optimiser();
        fitted.clear();
        for p in &prepared {
            fitted.push(fit_utterance(&session, &obj, &mut opt, p, &free, || {
                done += 1;
                progress(done, total * passes);
            })?);
        }
    }
    let fit_seconds = start.elapsed().as_secs_f64();
    let fit_cpu_seconds = match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    Ok(Resynthesis {
        session,
        prepared,
        inner_lip,
        inner_lip_skipped,
        markers,
        fitted,
        passes,
        free: free_last,
        fit_seconds,
        fit_cpu_seconds,
    })
}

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
    let per_parameter: Vec<(String, f64)> = (0..np)
        .map(|k| {
            (
                model.parameters[k].name.clone(),
                crate::analysis::correlation(&fit_cols[k], &true_cols[k]),
            )
        })
        .collect();
    let group_mean = |tongue: bool| {
        let v: Vec<f64> = per_parameter
            .iter()
            .zip(&model.parameters)
            .filter(|(_, p)| (p.group == crate::model::ParamGroup::Tongue) == tongue)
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

/// The coils of the correlation analysis, in order (K = 3, 4, 5 take the first K).
pub const CORRELATION_COILS: [&str; 5] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "lower_incisor",
    "upper_lip",
];

/// Face rows (3 coordinates of every face marker) and EMA rows (midsagittal `z`, `y` of the
/// five coils) of the speech frames of `p` where all are present (section 5).
pub fn correlation_rows(p: &Prepared) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let face: Vec<usize> = (0..p.names.len())
        .filter(|&k| !p.planar[k] && !p.names[k].starts_with("inner_"))
        .collect();
    let coils: Option<Vec<usize>> = CORRELATION_COILS
        .iter()
        .map(|c| p.names.iter().position(|n| n == c))
        .collect();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let Some(coils) = coils else {
        return (xs, ys);
    };
    'frames: for (i, row) in p.points.iter().enumerate() {
        if !p.speech[i] {
            continue;
        }
        let mut x = Vec::with_capacity(face.len() * 3);
        for &k in &face {
            let Some(v) = row[k] else { continue 'frames };
            x.extend([v.x, v.y, v.z]);
        }
        let mut y = Vec::with_capacity(10);
        for &k in &coils {
            let Some(v) = row[k] else { continue 'frames };
            y.extend([v.z, v.y]);
        }
        xs.push(x);
        ys.push(y);
    }
    (xs, ys)
}
