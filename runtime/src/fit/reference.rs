//! The reference frame and the reference pose (section 4.3): where eq. 7's virtual markers are
//! defined (the [p] of [apa], a given time, a rest frame or a bilabial), the points there, and
//! the model's parameters there (what the paper adjusted by hand).

use glam::DVec3;

use super::attach::{point_landmark, point_mesh, starting_at, MARKER_HEIGHT};
use super::frames::{objective, observable};
use super::objective::{Target, Weights};
use super::optimiser::{Optimiser, Settings};
use super::session::{frame_at, Prepared, Recording, Session};
use super::simulate::MARKER_RATE;
use crate::error::{Error, Result};
use crate::model::VirtualMarker;
use crate::phoneme::inventory::is_vowel;
use crate::phoneme::{Features, Place};

pub(super) fn is_bilabial(phone: &str) -> bool {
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

/// The mandible's rest position: how far the lower incisors sit below occlusion with the lips
/// closed and the jaw muscles relaxed (the interocclusal rest distance or "freeway space"), mm.
/// Aradya & Chowdhary (2017, Indian J Dent Res 28:613–616; 150 dentate adults): mean 2.6–3.0 mm
/// by facial form, range 1–7 mm. Not a figure of any one recording.
pub const FREEWAY_SPACE_MM: f64 = 3.0;

/// The model's parameters at a rest frame: each at its neutral value, but `jaw_open` where the
/// lower incisor tip has dropped [`FREEWAY_SPACE_MM`] (times `scale`, the model's scale) below
/// its neutral height. The default head's neutral jaw is in occlusion, and a speaker at rest
/// is not: taken as the reference, occlusion would put every frame where the jaw rises above its
/// rest (coronal fricatives, close front vowels) at `jaw_open`'s hard minimum. Neutral values
/// throughout where the model has no `jaw_open` or no `lower_incisor_tip`.
pub fn rest_parameters(model: &crate::model::Model, scale: f64) -> Vec<f64> {
    let mut y: Vec<f64> = model
        .parameters
        .iter()
        .map(|p| f64::from(p.neutral))
        .collect();
    let (Ok(k), Some(at)) = (
        model.param_index("jaw_open"),
        model.landmark("lower_incisor_tip"),
    ) else {
        return y;
    };
    let mut pose = model.rest_pose();
    let mut yf: Vec<f32> = y.iter().map(|&x| x as f32).collect();
    model.deform(&yf, &mut pose);
    let neutral = pose.positions[at.mesh][at.vertex as usize].y;
    let mut drop_at = |v: f64| -> f64 {
        yf[k] = v as f32;
        model.deform(&yf, &mut pose);
        f64::from(neutral - pose.positions[at.mesh][at.vertex as usize].y)
    };
    let want = FREEWAY_SPACE_MM * scale;
    let p = &model.parameters[k];
    let (mut lo, mut hi) = (f64::from(p.neutral), f64::from(p.hard_max));
    if drop_at(hi) <= want {
        return y;
    }
    // The drop grows with the opening over the jaw's range: bisection.
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if drop_at(mid) < want {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    y[k] = 0.5 * (lo + hi);
    y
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::recording::EmaRecording;
    use crate::phoneme::{Segment, Timeline};

    fn rec(segs: &[(&str, f64, f64)], ema_until: Option<f64>) -> Recording {
        let labels =
            Timeline::from_segments(segs.iter().map(|&(p, a, b)| Segment::new(p, a, b))).unwrap();
        let ema = ema_until.map(|end| {
            let times: Vec<f64> = (0..=(end * 100.0) as usize)
                .map(|i| i as f64 / 100.0)
                .collect();
            EmaRecording {
                names: vec!["tongue_tip".into()],
                coils: vec![vec![Some(DVec3::ZERO); times.len()]],
                times,
                has_z: false,
            }
        });
        Recording {
            name: "u".into(),
            corpus: "c".into(),
            markers: None,
            ema,
            labels,
        }
    }

    #[test]
    fn the_p_of_apa_is_chosen_first() {
        let recs = [
            rec(
                &[("_", 0.0, 0.5), ("t", 0.5, 0.6), ("a", 0.6, 0.8)],
                Some(1.0),
            ),
            rec(&[("a", 0.0, 0.2), ("p", 0.2, 0.31), ("a", 0.31, 0.5)], None),
        ];
        assert_eq!(
            choose_reference(&recs, None).unwrap(),
            (1, 0.2, 0.31, ReferenceKind::Apa)
        );
        assert_eq!(find_reference(&recs).unwrap(), (1, (0.2 + 0.31) / 2.0));
    }

    #[test]
    fn the_rest_reference_opens_the_jaw_by_the_freeway_space() {
        let model = crate::model::Model::default_head();
        let at = model.landmark("lower_incisor_tip").unwrap();
        let k = model.param_index("jaw_open").unwrap();
        let height = |y: &[f64]| {
            let yf: Vec<f32> = y.iter().map(|&v| v as f32).collect();
            let mut pose = model.rest_pose();
            model.deform(&yf, &mut pose);
            f64::from(pose.positions[at.mesh][at.vertex as usize].y)
        };
        let neutral: Vec<f64> = model
            .parameters
            .iter()
            .map(|p| f64::from(p.neutral))
            .collect();
        for scale in [1.0, 1.1] {
            let y = rest_parameters(&model, scale);
            let drop = height(&neutral) - height(&y);
            assert!(
                (drop - FREEWAY_SPACE_MM * scale).abs() < 0.05,
                "the incisors {drop:.2} mm apart at rest"
            );
            for (i, (a, b)) in y.iter().zip(&neutral).enumerate() {
                assert!(i == k || a == b, "{} moved", model.parameters[i].name);
            }
            assert!(y[k] > neutral[k] && y[k] < 0.5, "jaw_open {}", y[k]);
        }
        // A model without a jaw keeps its neutral values.
        let mut jawless = model.clone();
        jawless.landmarks.retain(|l| l.name != "lower_incisor_tip");
        assert_eq!(rest_parameters(&jawless, 1.0), neutral);
    }

    #[test]
    fn a_rest_frame_is_the_middle_of_the_longest_recorded_pause() {
        // Pauses of 0.3 s and 0.8 s (the latter cut to 0.6 s by the recording's end at 2 s):
        // the middle 0.1 s (d/4, at most 0.05 s either side) of 1.4–2.0 s.
        let r = rec(
            &[
                ("_", 0.0, 0.3),
                ("t", 0.3, 0.4),
                ("a", 0.4, 1.4),
                ("_", 1.4, 2.2),
            ],
            Some(2.0),
        );
        let (ri, a, b, kind) = choose_reference(&[r], None).unwrap();
        assert_eq!((ri, kind), (0, ReferenceKind::Rest));
        assert!(
            (a - 1.65).abs() < 1e-9 && (b - 1.75).abs() < 1e-9,
            "{a} {b}"
        );
    }

    #[test]
    fn a_given_time_is_checked_against_the_recording() {
        let r = rec(&[("_", 0.0, 1.0)], Some(1.0));
        let (ri, a, b, kind) = choose_reference(std::slice::from_ref(&r), Some((0, 0.98))).unwrap();
        assert_eq!((ri, kind), (0, ReferenceKind::Given));
        assert!((a - 0.93).abs() < 1e-9 && (b - 1.0).abs() < 1e-9, "{a} {b}");
        assert!(choose_reference(std::slice::from_ref(&r), Some((0, 1.5))).is_err());
        assert!(choose_reference(&[r], Some((1, 0.5))).is_err());
        let none = rec(&[("t", 0.0, 0.1), ("a", 0.1, 0.3)], Some(0.3));
        assert!(choose_reference(&[none], None).is_err());
    }
}
