//! Scoring a mapping against measured articulography: what the model predicts for an
//! utterance's phone labels, compared channel by channel with what a speaker's EMA coils did.
//!
//! Channels (millimetres), the same definition on both sides so that a prediction can be
//! compared with a measurement without a hidden conversion:
//!
//! | channel | measured (coil TSV: `x` towards the lips, `y` up) | predicted (model landmarks: `z` forward, `y` up) |
//! | --- | --- | --- |
//! | `jaw_opening_mm` | distance `upper_incisor`–`lower_incisor` | distance `upper_incisor_tip`–`lower_incisor_tip` (= `incisor_gap_mm`) |
//! | `lip_aperture_mm` | distance `upper_lip`–`lower_lip` | distance `upper_lip_outer_mid`–`lower_lip_outer_mid` (the coils sit on the vermilion) |
//! | `lip_protrusion_mm` | mean `x` of the lip coils − `upper_incisor` `x` | mean `z` of the outer lip midpoints − upper incisor `z` (= `lip_protrusion_mm`) |
//! | `tongue_tip_height_mm` | `tongue_tip` `y` − `upper_incisor` `y` | `tongue_blade` (the tip coil's site, about 8 mm behind the tip) `y` − upper incisor `y` |
//! | `tongue_body_height_mm` | `tongue_body` `y` − `upper_incisor` `y` | `tongue_body` `y` − upper incisor `y` |
//! | `tongue_dorsum_height_mm` | `tongue_dorsum` `y` − `upper_incisor` `y` | `tongue_dorsum` `y` − upper incisor `y` |
//!
//! Without an `upper_incisor` coil the heights and the protrusion are the raw coordinates and the
//! jaw opening is the lower incisor's depth below 0. A channel whose coils the recording lacks
//! is left out.
//!
//! Both sides are sampled on one grid (`rate_hz`) over the speech span: from the start of the
//! first phone that is not a pause to the end of the last one, clipped to the recording. The
//! measured value at a grid time is the mean of the coil samples within half a grid step (the
//! linear interpolation of its neighbours where there are none). Per channel: Pearson `r` at
//! lag 0; `gain` and `offset` of the least-squares line `measured ≈ offset + gain · predicted`
//! and the `rmse_mm` of its residual; the lag within `±max_lag_s` whose `r` is highest (`lag > 0`:
//! the prediction is late, i.e. `predicted(t + lag)` matches `measured(t)`), refined by a
//! parabola through the best grid lag and its neighbours.

use glam::Vec3;
use serde::Serialize;

use crate::coart::Evaluator;
use crate::error::{Error, Result};
use crate::fit::recording::EmaRecording;
use crate::model::{Model, VertexRef};
use crate::phoneme::Timeline;

/// Names of the channels, in the order of every per-channel array here.
pub const CHANNELS: [&str; 6] = [
    "jaw_opening_mm",
    "lip_aperture_mm",
    "lip_protrusion_mm",
    "tongue_tip_height_mm",
    "tongue_body_height_mm",
    "tongue_dorsum_height_mm",
];

const NC: usize = CHANNELS.len();

/// Most grid samples one utterance may have (about 2.8 hours at 200 Hz).
pub const MAX_SAMPLES: usize = 2_000_000;

/// How to score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Grid rate, samples a second (positive, at most 2000).
    pub rate_hz: f64,
    /// Largest lag searched either way, seconds (0 to 0.5).
    pub max_lag_s: f64,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            rate_hz: 200.0,
            max_lag_s: 0.1,
        }
    }
}

/// One channel's score on one utterance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelScore {
    /// Channel name (one of [`CHANNELS`]).
    pub channel: &'static str,
    /// Pearson correlation at lag 0 over the speech span.
    pub r: f64,
    /// Measured millimetres per predicted millimetre (least-squares slope).
    pub gain: f64,
    /// Intercept of the least-squares line, millimetres.
    pub offset_mm: f64,
    /// Residual RMS of the fitted line, millimetres.
    pub rmse_mm: f64,
    /// Best lag, seconds (positive: the prediction is late).
    pub lag_s: f64,
    /// Pearson correlation at the best lag.
    pub r_at_lag: f64,
    /// Grid samples compared.
    pub samples: usize,
}

/// The score of one utterance, with the series it was computed from (for plots).
#[derive(Debug, Clone, PartialEq)]
pub struct UtteranceScore {
    /// Speech span, seconds.
    pub span: (f64, f64),
    /// Per channel, its score (`None`: the recording lacks its coils, or a side is constant).
    pub channels: [Option<ChannelScore>; NC],
    /// Grid times over the span, seconds.
    pub times: Vec<f64>,
    /// Per channel, measured values at `times` (NaN where missing).
    pub measured: [Vec<f64>; NC],
    /// Per channel, predicted values at `times` (model millimetres, before the linear fit).
    pub predicted: [Vec<f64>; NC],
}

/// Means over utterances of each channel's score (utterances without the channel are skipped).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanScore {
    /// Channel name.
    pub channel: &'static str,
    /// Utterances that had the channel.
    pub utterances: usize,
    /// Mean `r`.
    pub r: f64,
    /// Mean gain.
    pub gain: f64,
    /// Mean RMSE, millimetres.
    pub rmse_mm: f64,
    /// Mean lag, seconds.
    pub lag_s: f64,
    /// Mean absolute lag, seconds.
    pub abs_lag_s: f64,
}

/// The model points the predicted channels read, resolved once.
#[derive(Debug, Clone)]
pub struct VirtualCoils {
    ui: Option<VertexRef>,
    li: Option<VertexRef>,
    ul: Option<VertexRef>,
    ll: Option<VertexRef>,
    tongue: [Option<VertexRef>; 3],
}

impl VirtualCoils {
    /// Resolves the landmarks of `model` (missing ones make NaN channels).
    pub fn new(model: &Model) -> VirtualCoils {
        VirtualCoils {
            ui: model.landmark("upper_incisor_tip"),
            li: model.landmark("lower_incisor_tip"),
            ul: model.landmark("upper_lip_outer_mid"),
            ll: model.landmark("lower_lip_outer_mid"),
            tongue: [
                model
                    .landmark("tongue_blade")
                    .or_else(|| model.landmark("tongue_tip")),
                model.landmark("tongue_body"),
                model.landmark("tongue_dorsum"),
            ],
        }
    }

    /// The predicted channels of a deformed pose, millimetres (NaN where a landmark is missing).
    pub fn channels(&self, pose: &crate::model::Pose) -> [f64; NC] {
        let at = |r: Option<VertexRef>| -> Option<Vec3> {
            let r = r?;
            pose.positions.get(r.mesh)?.get(r.vertex as usize).copied()
        };
        let nan = f64::NAN;
        let ui = at(self.ui);
        let refy = ui.map_or(0.0, |u| u.y);
        let refz = ui.map_or(0.0, |u| u.z);
        let dist = |a: Option<Vec3>, b: Option<Vec3>| match (a, b) {
            (Some(a), Some(b)) => f64::from(a.distance(b)),
            _ => nan,
        };
        let (ul, ll) = (at(self.ul), at(self.ll));
        let protrusion = match (ul, ll) {
            (Some(u), Some(l)) => f64::from(0.5 * (u.z + l.z) - refz),
            _ => nan,
        };
        let h = |k: usize| at(self.tongue[k]).map_or(nan, |p| f64::from(p.y - refy));
        [
            dist(ui, at(self.li)),
            dist(ul, ll),
            protrusion,
            h(0),
            h(1),
            h(2),
        ]
    }
}

/// Coil indices of a recording for the measured channels.
struct Coils {
    ui: Option<usize>,
    li: Option<usize>,
    ul: Option<usize>,
    ll: Option<usize>,
    tongue: [Option<usize>; 3],
}

impl Coils {
    fn new(ema: &EmaRecording) -> Coils {
        Coils {
            ui: ema.index("upper_incisor"),
            li: ema.index("lower_incisor"),
            ul: ema.index("upper_lip"),
            ll: ema.index("lower_lip"),
            tongue: [
                ema.index("tongue_tip"),
                ema.index("tongue_body"),
                ema.index("tongue_dorsum"),
            ],
        }
    }

    /// Measured channels from one sample's coil positions (`get(coil)` → `(x, y)`).
    fn channels(&self, get: &dyn Fn(Option<usize>) -> Option<(f64, f64)>) -> [f64; NC] {
        let nan = f64::NAN;
        let ui = get(self.ui);
        let has_ui = self.ui.is_some();
        let (rx, ry) = ui.unwrap_or((0.0, 0.0));
        let dist = |a: Option<(f64, f64)>, b: Option<(f64, f64)>| match (a, b) {
            (Some(a), Some(b)) => (a.0 - b.0).hypot(a.1 - b.1),
            _ => nan,
        };
        // With a reference coil that is missing in this sample, every relative value is missing.
        if has_ui && ui.is_none() {
            return [nan; NC];
        }
        let jaw = if has_ui {
            dist(ui, get(self.li))
        } else {
            get(self.li).map_or(nan, |l| -l.1)
        };
        let (ul, ll) = (get(self.ul), get(self.ll));
        let protrusion = match (ul, ll) {
            (Some(u), Some(l)) => 0.5 * (u.0 + l.0) - rx,
            _ => nan,
        };
        let h = |k: usize| get(self.tongue[k]).map_or(nan, |p| p.1 - ry);
        [jaw, dist(ul, ll), protrusion, h(0), h(1), h(2)]
    }
}

/// The measured channels of `ema` at time `t` (see the module documentation), NaN where missing.
fn measured_at(ema: &EmaRecording, coils: &Coils, t: f64, half: f64) -> [f64; NC] {
    let times = &ema.times;
    let lo = times.partition_point(|&x| x < t - half);
    let hi = times.partition_point(|&x| x <= t + half);
    let mut sum = [0.0f64; NC];
    let mut n = [0usize; NC];
    for i in lo..hi {
        let get = |c: Option<usize>| {
            let v = ema.coils.get(c?)?.get(i).copied().flatten()?;
            Some((v.x, v.y))
        };
        for (k, v) in coils.channels(&get).iter().enumerate() {
            if v.is_finite() {
                sum[k] += v;
                n[k] += 1;
            }
        }
    }
    let mut out = [f64::NAN; NC];
    let j = times.partition_point(|&x| x < t);
    let interp = if j > 0 && j < times.len() {
        let (t0, t1) = (times[j - 1], times[j]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let get = |i: usize| {
            move |c: Option<usize>| {
                let v = ema.coils.get(c?)?.get(i).copied().flatten()?;
                Some((v.x, v.y))
            }
        };
        let a = coils.channels(&get(j - 1));
        let b = coils.channels(&get(j));
        let mut o = [f64::NAN; NC];
        for k in 0..NC {
            o[k] = a[k] + w * (b[k] - a[k]);
        }
        o
    } else {
        [f64::NAN; NC]
    };
    for k in 0..NC {
        out[k] = if n[k] > 0 {
            sum[k] / n[k] as f64
        } else {
            interp[k]
        };
    }
    out
}

/// Pearson correlation and least-squares line of `y ≈ a + g·x` over pairs with both finite:
/// `(r, g, a, rmse, n)`; `None` with fewer than 3 pairs or a constant side.
fn fit_line(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64, f64, usize)> {
    let pairs = || {
        x.iter()
            .zip(y)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
    };
    let n = pairs().count();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pairs().map(|p| p.0).sum::<f64>() / nf;
    let my = pairs().map(|p| p.1).sum::<f64>() / nf;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (a, b) in pairs() {
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
        sxy += (a - mx) * (b - my);
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = pairs().unzip();
    let r = crate::analysis::correlation(&xs, &ys)?;
    let g = sxy / sxx;
    let a = my - g * mx;
    let rss = (syy - g * sxy).max(0.0);
    Some((r, g, a, (rss / nf).sqrt(), n))
}

/// The speech span of `timeline`: first non-pause start to last non-pause end.
pub fn speech_span(timeline: &Timeline) -> Option<(f64, f64)> {
    let mut it = timeline.segments().iter().filter(|s| !s.is_pause());
    let first = it.next()?;
    let last = it.next_back().unwrap_or(first);
    Some((first.start, last.end))
}

fn check_options(o: &Options) -> Result<()> {
    if !(o.rate_hz.is_finite() && o.rate_hz > 0.0 && o.rate_hz <= 2000.0) {
        return Err(Error::Invalid(format!(
            "evaluation rate {} Hz must lie in (0, 2000]",
            o.rate_hz
        )));
    }
    if !(o.max_lag_s.is_finite() && (0.0..=0.5).contains(&o.max_lag_s)) {
        return Err(Error::Invalid(format!(
            "largest lag {} s must lie in [0, 0.5]",
            o.max_lag_s
        )));
    }
    Ok(())
}

/// Scores `evaluator` (whose timeline is the utterance's labels) against `ema` for `model`.
/// `name` names the utterance in errors.
pub fn evaluate(
    name: &str,
    model: &Model,
    evaluator: &Evaluator,
    timeline: &Timeline,
    ema: &EmaRecording,
    options: &Options,
) -> Result<UtteranceScore> {
    check_options(options)?;
    let (s0, s1) = speech_span(timeline).ok_or_else(|| {
        Error::Invalid(format!("{name}: the labels have no speech (only pauses)"))
    })?;
    let (e0, e1) = match (ema.times.first(), ema.times.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => {
            return Err(Error::Invalid(format!(
                "{name}: the recording has no samples"
            )))
        }
    };
    let (t0, t1) = (s0.max(e0), s1.min(e1));
    let step = 1.0 / options.rate_hz;
    if t1 - t0 < 3.0 * step {
        return Err(Error::Invalid(format!(
            "{name}: the labels' speech span {s0:.3}–{s1:.3} s and the recording's {e0:.3}–{e1:.3} s overlap by less than three samples"
        )));
    }
    let n = ((t1 - t0) / step).floor() as usize + 1;
    if n > MAX_SAMPLES {
        return Err(Error::Invalid(format!(
            "{name}: a speech span of {:.0} s at {} Hz is more than {MAX_SAMPLES} samples",
            t1 - t0,
            options.rate_hz
        )));
    }
    let k_lag = (options.max_lag_s / step).floor() as usize;
    let times: Vec<f64> = (0..n).map(|i| t0 + i as f64 * step).collect();
    let coils = Coils::new(ema);
    let mut measured: [Vec<f64>; NC] = Default::default();
    for &t in &times {
        let m = measured_at(ema, &coils, t, 0.5 * step);
        for k in 0..NC {
            measured[k].push(m[k]);
        }
    }
    // Predicted over the span widened by the lag range.
    let vc = VirtualCoils::new(model);
    let mut pose = model.rest_pose();
    let mut params = vec![0.0f32; evaluator.parameter_count()];
    let mut wide: [Vec<f64>; NC] = Default::default();
    for i in 0..n + 2 * k_lag {
        let t = t0 + (i as f64 - k_lag as f64) * step;
        evaluator.eval(t, &mut params);
        model.deform(&params, &mut pose);
        let c = vc.channels(&pose);
        for k in 0..NC {
            wide[k].push(c[k]);
        }
    }
    let mut predicted: [Vec<f64>; NC] = Default::default();
    let mut channels = [None; NC];
    for k in 0..NC {
        predicted[k] = wide[k][k_lag..k_lag + n].to_vec();
        let Some((r, gain, offset_mm, rmse_mm, samples)) = fit_line(&predicted[k], &measured[k])
        else {
            continue;
        };
        let rs: Vec<f64> = (0..=2 * k_lag)
            .map(|j| fit_line(&wide[k][j..j + n], &measured[k]).map_or(f64::NEG_INFINITY, |f| f.0))
            .collect();
        let (best, &rb) = rs
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((k_lag, &r));
        let mut lag = best as f64 - k_lag as f64;
        if best > 0 && best + 1 < rs.len() {
            let (a, b, c) = (rs[best - 1], rb, rs[best + 1]);
            let den = a - 2.0 * b + c;
            if a.is_finite() && c.is_finite() && den < 0.0 {
                lag += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        channels[k] = Some(ChannelScore {
            channel: CHANNELS[k],
            r,
            gain,
            offset_mm,
            rmse_mm,
            lag_s: lag * step,
            r_at_lag: rb,
            samples,
        });
    }
    Ok(UtteranceScore {
        span: (t0, t1),
        channels,
        times,
        measured,
        predicted,
    })
}

/// Per channel means over `scores`.
pub fn means(scores: &[UtteranceScore]) -> Vec<MeanScore> {
    (0..NC)
        .map(|k| {
            let list: Vec<&ChannelScore> = scores
                .iter()
                .filter_map(|s| s.channels[k].as_ref())
                .collect();
            let n = list.len();
            let mean = |f: &dyn Fn(&ChannelScore) -> f64| {
                if n == 0 {
                    f64::NAN
                } else {
                    list.iter().map(|c| f(c)).sum::<f64>() / n as f64
                }
            };
            MeanScore {
                channel: CHANNELS[k],
                utterances: n,
                r: mean(&|c| c.r),
                gain: mean(&|c| c.gain),
                rmse_mm: mean(&|c| c.rmse_mm),
                lag_s: mean(&|c| c.lag_s),
                abs_lag_s: mean(&|c| c.lag_s.abs()),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_is_exact_on_a_linear_relation() {
        let x: Vec<f64> = (0..50).map(|i| (i as f64 * 0.3).sin()).collect();
        let y: Vec<f64> = x.iter().map(|v| 2.0 + 0.5 * v).collect();
        let (r, g, a, rmse, n) = fit_line(&x, &y).unwrap();
        assert!((r - 1.0).abs() < 1e-12 && (g - 0.5).abs() < 1e-12 && (a - 2.0).abs() < 1e-12);
        assert!(rmse < 1e-9 && n == 50);
        let neg: Vec<f64> = x.iter().map(|v| -v).collect();
        assert!((fit_line(&x, &neg).unwrap().0 + 1.0).abs() < 1e-12);
        assert!(fit_line(&x, &vec![1.0; 50]).is_none());
    }
}
