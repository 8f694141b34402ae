//! The session (section 4.1): its recordings, the alignment that maps every utterance into the
//! model's frame (reference frame, head-mount reference, similarity ICP of the face markers,
//! EMA placement), and each utterance brought into that frame at the marker rate.

use glam::DVec3;

use super::attach::{Attach, MARKER_HEIGHT};
use super::placement;
use super::preprocess::{self, Midsagittal, Similarity};
use super::recording::{EmaRecording, MarkerRecording};
use super::reference::{choose_reference, is_bilabial, ReferenceKind};
use super::simulate::MARKER_RATE;
use crate::coart::{Evaluator, Mapping};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::phoneme::Timeline;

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
    /// What [`search_placement`](super::search_placement) chose, with its priors.
    pub placement_search: Option<placement::PlacementEstimate>,
    /// How far [`search_placement`](super::search_placement) moved the jaw's pivot (up, forward), mm.
    pub jaw_pivot_move: (f64, f64),
    /// The gains [`search_placement`](super::search_placement) put on the lip and on the tongue displacement fields.
    pub motion_gains: (f64, f64),
    /// The model's parameters at the reference frame (given, estimated from the landmarks by
    /// [`estimate_reference`](super::estimate_reference), or the coarticulation mapping's at the reference time).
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
    /// Per parameter, the default coarticulation mapping's mean over the session's speech
    /// frames ([`phonetic_means`](super::gauge::phonetic_means)), which fixes the tongue's
    /// gauge when the coils are attached from the data ([`gauge_shift`](super::gauge::gauge_shift));
    /// empty with the coils at their landmarks.
    pub phonetic_mean: Vec<f64>,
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

/// The model scaled by `k` about its origin (the paper scales the model to the speaker).
pub(super) fn scale_model(model: &Model, k: f32) -> Model {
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

pub(super) fn frame_at(rate: f64, t: f64) -> usize {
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
            phonetic_mean: match attach {
                Attach::Data => super::gauge::phonetic_means(model, recs)?,
                Attach::Landmarks => Vec::new(),
            },
        };
        if let Some(mk) = &recs[ri].markers {
            session.align_markers(model, &recs[ri].name, mk, t_ref, &pose)?;
        }
        // EMA placement.
        if let (Some(ema), Attach::Data) = (&recs[ri].ema, attach) {
            placement::place_from_references(&mut session, &recs[ri], ema, &yf, t_ref)?;
        } else if let Some(ema) = &recs[ri].ema {
            placement::place_at_landmarks(&mut session, model, &recs[ri], ema, &yf, t_ref)?;
        }
        Ok(session)
    }

    /// The head-mount reference and the similarity ICP of `mk`'s face markers (utterance
    /// `name`) onto the skin at the reference pose `pose` of `model`: the model scaled to the
    /// speaker and the data's rigid map into its frame.
    fn align_markers(
        &mut self,
        model: &Model,
        name: &str,
        mk: &MarkerRecording,
        t_ref: f64,
        pose: &crate::model::Pose,
    ) -> Result<()> {
        let fi = frame_at(mk.rate, t_ref).min(mk.frames.len().saturating_sub(1));
        let row = mk
            .frames
            .get(fi)
            .ok_or_else(|| Error::Invalid(format!("{}: no marker frames", name)))?;
        for (k, n) in mk.names.iter().enumerate() {
            if n.starts_with("mount") {
                let p = row[k].ok_or_else(|| {
                    Error::Invalid(format!(
                        "{}: head-mount marker `{n}` missing at the reference frame",
                        name
                    ))
                })?;
                self.mount.push((n.clone(), p));
            }
        }
        if self.mount.len() < 3 {
            return Err(Error::Invalid(format!(
                "{}: at least three head-mount markers (names starting with `mount`) are needed",
                name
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
                let v = model.position(pose, at).as_dvec3();
                let nrm = pose.normals[at.mesh][at.vertex as usize].as_dvec3();
                from.push(p);
                to.push(v + nrm * MARKER_HEIGHT);
            }
        }
        let start = preprocess::kabsch(&from, &to, true).unwrap_or(Similarity::IDENTITY);
        let anchors: Vec<(DVec3, DVec3)> = from.iter().copied().zip(to.iter().copied()).collect();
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
        self.scale = k;
        self.to_model = Similarity {
            rotation: t.rotation,
            scale: 1.0,
            translation: t.translation * k,
        };
        self.icp_rms = rms * k;
        self.model = scale_model(model, k as f32);
        Ok(())
    }

    /// `mk`'s frames with the head motion removed: each mapped by the rotation that puts the
    /// (low-passed) mount markers on their reference positions.
    pub(super) fn head_normalised(&self, mk: &MarkerRecording) -> Result<Vec<Vec<Option<DVec3>>>> {
        let idx = self.mount_indices(mk)?;
        let refs: Vec<DVec3> = self.mount.iter().map(|m| m.1).collect();
        let mut frames = mk.frames.clone();
        preprocess::normalise_head_motion(&mut frames, &idx, &refs, mk.rate, MOUNT_CUTOFF);
        Ok(frames)
    }

    pub(super) fn mount_indices(&self, mk: &MarkerRecording) -> Result<Vec<usize>> {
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
        let (nf, rate) = frame_grid(rec)?;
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

/// The frames an utterance is fitted at: their number and rate (the markers' frames, else the
/// EMA's span at [`MARKER_RATE`]); frame `i` is at `i / rate` seconds.
pub(super) fn frame_grid(rec: &Recording) -> Result<(usize, f64)> {
    match (&rec.markers, &rec.ema) {
        (Some(m), _) => Ok((m.frames.len(), m.rate)),
        (None, Some(e)) => Ok((
            ((e.times.last().copied().unwrap_or(0.0) - e.times[0]) * MARKER_RATE) as usize + 1,
            MARKER_RATE,
        )),
        (None, None) => Err(Error::Invalid(format!(
            "{}: neither markers nor EMA",
            rec.name
        ))),
    }
}

pub(super) fn frame_index(times: &[f64], t: f64) -> usize {
    times
        .partition_point(|&x| x < t)
        .min(times.len().saturating_sub(1))
}

/// The coils fitted (on the tongue, jaw and lips); the others (`upper_incisor`, `nose_bridge`,
/// the mastoids: head-fixed references; `velum` and unknown names) are not. `tongue_back` is a
/// fourth tongue coil behind the dorsum coil (the X-ray microbeam's T4) and `jaw_molar` a second
/// coil on the mandible (its MM, on a lower molar): neither has a conventional site, so they
/// are attached from the data (nearest surface, then refined) in either attachment mode.
pub const FITTED_COILS: [&str; 8] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "tongue_back",
    "lower_incisor",
    "jaw_molar",
    "upper_lip",
    "lower_lip",
];
