//! The tongue's gauge: with coils attached from the data, where the tongue coils sit along the
//! tongue and how far forward the whole tongue is (`tongue_advance`) are nearly one unknown —
//! advancing the tongue by `a` and gluing every tongue coil about `5a` mm further back give
//! almost the same coil positions, only the tongue's curvature tells them apart. The rounds of
//! coil re-attachment ([`refine_coils`](super::refine_coils)) then drift along that direction.
//! The gauge is fixed by the speaker's average tongue position: over the session's speech frames
//! every fitted tongue parameter ([`GAUGED`]) has the mean the default coarticulation mapping
//! gives the same labels ([`phonetic_means`]). The coils are re-attached to the fitted motion shifted to that
//! mean ([`gauge_shift`]), so the session's mean front–back tongue position is phonetics', and
//! the coils' sites along the tongue are what the data say relative to it.

use super::frames::Fitted;
use super::session::{frame_grid, Prepared, Recording, Session};
use crate::coart::{Evaluator, Mapping};
use crate::error::Result;
use crate::model::{Model, ParamGroup};

/// The parameters whose session mean [`gauge_shift`] fixes with markers: the tongue's
/// ([`ParamGroup::Tongue`]). Besides `tongue_advance`, `tongue_tip_advance` trades against where
/// the tip coil sits along the blade, and the raises against where a coil sits on a curved
/// surface (a coil further forward round the apex and the tip raised look alike).
pub const GAUGED: ParamGroup = ParamGroup::Tongue;

/// The tongue parameters [`gauge_shift`] fixes from EMA alone: the front–back ones. Without
/// markers the EMA placement's rotation about the upper incisor is searched
/// ([`search_placement`](super::search_placement)), and tilting the coils about the incisor and
/// raising or lowering the back of the tongue look alike, so fixing the raises' means as well
/// would push the speaker's tongue shape into that rotation (measured: on the MOCHA-TIMIT
/// development utterance the search then chose +12° instead of +2°).
pub const GAUGED_FROM_EMA_ALONE: [&str; 2] = ["tongue_advance", "tongue_tip_advance"];

/// Per parameter of `model`, the mean of the default coarticulation mapping's values over the
/// speech frames (outside silent pauses) of every utterance of `recs`, at the frames the fit
/// uses; all zero when there is no speech frame.
pub fn phonetic_means(model: &Model, recs: &[Recording]) -> Result<Vec<f64>> {
    let np = model.parameters.len();
    let mut eval = Evaluator::new(&Mapping::default_mapping(), model)?;
    let (mut sum, mut n) = (vec![0.0f64; np], 0usize);
    let mut y = vec![0.0f32; np];
    for rec in recs {
        let (nf, rate) = frame_grid(rec)?;
        eval.set_timeline(&rec.labels);
        let speech = super::preprocess::speech_frames(&rec.labels, rate, nf);
        for (i, _) in speech.iter().enumerate().filter(|(_, &s)| s) {
            eval.eval(i as f64 / rate, &mut y);
            for (s, &v) in sum.iter_mut().zip(&y) {
                *s += f64::from(v);
            }
            n += 1;
        }
    }
    Ok(sum.into_iter().map(|s| s / n.max(1) as f64).collect())
}

/// What to subtract from the fitted values of the [`GAUGED`] parameters before the coils are
/// re-attached: per tongue parameter of the session's model (index, shift; from EMA alone only
/// those of [`GAUGED_FROM_EMA_ALONE`]), the mean of its
/// fitted values over the speech frames of `fitted` minus its phonetic mean
/// ([`Session::phonetic_mean`]); none for a parameter held constant (not fitted). Empty when
/// the session has no phonetic means (coils at their landmarks) or no frame was fitted.
pub fn gauge_shift(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
) -> Vec<(usize, f64)> {
    let model = &session.model;
    if session.phonetic_mean.len() != model.parameters.len() {
        return Vec::new();
    }
    // Markers (a head mount) place the EMA's rotation; EMA alone, it is searched.
    let markers = !session.mount.is_empty();
    (0..model.parameters.len())
        .filter(|&k| {
            let p = &model.parameters[k];
            p.group == GAUGED && (markers || GAUGED_FROM_EMA_ALONE.contains(&p.name.as_str()))
        })
        .filter_map(|k| {
            let (mut s, mut n) = (0.0, 0usize);
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for (p, f) in prepared.iter().zip(fitted) {
                for i in (0..f.track.len()).filter(|&i| p.speech.get(i).copied().unwrap_or(false)) {
                    let v = f.track.frame(i)[k];
                    s += f64::from(v);
                    (lo, hi) = (lo.min(v), hi.max(v));
                    n += 1;
                }
            }
            // A parameter held at its reference value (not observable) is not shifted: the fit
            // could not follow.
            (n > 0 && hi > lo).then(|| (k, s / n as f64 - session.phonetic_mean[k]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phoneme::{Segment, Timeline};
    use crate::track::Track;

    #[test]
    fn the_shift_is_the_fitted_mean_less_the_phonetic_mean_over_speech_frames() {
        let model = Model::default_head();
        let k = model.param_index("tongue_advance").unwrap();
        // [i] (front: the mapping advances the tongue) then [u] (back), no pause.
        let labels = Timeline::from_segments(
            [("i", 0.0, 0.5), ("u", 0.5, 1.0), ("_", 1.0, 1.5)]
                .iter()
                .map(|&(p, a, b)| Segment::new(p, a, b)),
        )
        .unwrap();
        let times: Vec<f64> = (0..=150).map(|i| i as f64 / 100.0).collect();
        let rec = Recording {
            name: "u".into(),
            corpus: "c".into(),
            markers: None,
            ema: Some(crate::fit::EmaRecording {
                names: vec!["tongue_tip".into()],
                coils: vec![vec![Some(glam::DVec3::ZERO); times.len()]],
                times,
                has_z: false,
            }),
            labels: labels.clone(),
        };
        let means = phonetic_means(&model, std::slice::from_ref(&rec)).unwrap();
        // The mean of [i]'s and [u]'s advance: between them, and the pause left out.
        let mut eval = Evaluator::new(&Mapping::default_mapping(), &model).unwrap();
        eval.set_timeline(&labels);
        let mut y = vec![0.0f32; model.parameters.len()];
        eval.eval(0.25, &mut y);
        let front = f64::from(y[k]);
        eval.eval(0.75, &mut y);
        let back = f64::from(y[k]);
        assert!(front > 0.3 && back < -0.3, "[i] {front}, [u] {back}");
        assert!(means[k] > back && means[k] < front, "{}", means[k]);

        let mut session = crate::fit::attach::tests::session(model.clone());
        session.phonetic_mean = means.clone();
        let names = model.parameters.iter().map(|p| p.name.clone()).collect();
        let mut track = Track::new(names, 60.0, 0.0).unwrap();
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..90 {
            let mut y = vec![0.0f32; model.parameters.len()];
            // Speech frames at 0.4 + their index / 100; the pause at 5.
            y[k] = if i < 60 { 0.4 + i as f32 / 100.0 } else { 5.0 };
            if i < 60 {
                sum += f64::from(y[k]);
                n += 1;
            }
            track.push_frame(&y).unwrap();
        }
        let speech: Vec<bool> = (0..90).map(|i| i < 60).collect();
        let prepared = Prepared {
            names: Vec::new(),
            planar: Vec::new(),
            points: vec![Vec::new(); 90],
            measured: vec![Vec::new(); 90],
            speech,
            bilabial: vec![false; 90],
        };
        let fitted = crate::fit::frames::tests::fitted(track);
        let shift = gauge_shift(&session, &[prepared], &[fitted]);
        let tongue = model
            .parameters
            .iter()
            .filter(|p| p.group == GAUGED)
            .count();
        assert!(tongue >= 5);
        // Only `tongue_advance` moved; the other tongue parameters, held at 0, are not shifted.
        assert_eq!(shift.len(), 1);
        assert_eq!(shift[0].0, k);
        let want = sum / n as f64 - means[k];
        assert!((shift[0].1 - want).abs() < 1e-6, "{} vs {want}", shift[0].1);
        // No phonetic means (coils at their landmarks): no shift.
        session.phonetic_mean.clear();
        let track = Track::new(
            model.parameters.iter().map(|p| p.name.clone()).collect(),
            60.0,
            0.0,
        )
        .unwrap();
        let empty = Prepared {
            names: Vec::new(),
            planar: Vec::new(),
            points: Vec::new(),
            measured: Vec::new(),
            speech: Vec::new(),
            bilabial: Vec::new(),
        };
        assert!(gauge_shift(
            &session,
            &[empty],
            &[crate::fit::frames::tests::fitted(track)]
        )
        .is_empty());
    }
}
