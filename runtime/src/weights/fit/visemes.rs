//! The viseme classifiers: softmax regressions on the features, trained on eSpeak NG
//! utterances labelled by the phone's viseme class, scored on held-out utterances.

use serde_json::json;

use super::FitOptions;
use crate::coart::Mapping;
use crate::error::Result;
use crate::model::Model;
use crate::tts::{speak, Espeak, EventTiming};
use crate::weights::channels::{azure_class, oculus_class};
use crate::weights::features::{FeatureReader, Features, FEATURE_COUNT};
use crate::weights::Softmax;

/// Labelled states of eSpeak NG utterances: per phone, the features at 30 %, 50 % and 70 % of
/// its segment, its Oculus and Azure class, and which utterance it came from.
pub struct Samples {
    /// Features.
    pub features: Vec<Features>,
    /// Oculus class per sample (`None`: the set does not name the phone).
    pub oculus: Vec<Option<usize>>,
    /// Azure class per sample.
    pub azure: Vec<Option<usize>>,
    /// Utterance index per sample.
    pub utterance: Vec<usize>,
    /// The sample's phone.
    pub phone: Vec<String>,
    /// The sample's parameter vector.
    pub params: Vec<Vec<f32>>,
}

/// Speaks `utterances` with eSpeak NG through `mapping` onto `model` and samples the states.
pub fn speech_samples(
    engine: &mut Espeak,
    model: &Model,
    mapping: &Mapping,
    utterances: &[(String, String)],
    fill: &[f32; FEATURE_COUNT],
) -> Result<Samples> {
    let reader = FeatureReader::new(model);
    let mut pose = model.rest_pose();
    let mut params = vec![0.0f32; model.parameters.len()];
    let mut out = Samples {
        features: Vec::new(),
        oculus: Vec::new(),
        azure: Vec::new(),
        utterance: Vec::new(),
        phone: Vec::new(),
        params: Vec::new(),
    };
    for (u, (voice, text)) in utterances.iter().enumerate() {
        engine.set_voice(voice)?;
        let utt = speak(engine, text, mapping, model, EventTiming::ESPEAK_NG)?;
        let end = utt.audio.duration();
        for (i, e) in utt.events.iter().enumerate() {
            let start = utt.onsets.get(i).copied().unwrap_or(e.time);
            let stop = utt.onsets.get(i + 1).copied().unwrap_or(end).min(end);
            if stop - start < 0.01 {
                continue;
            }
            for frac in [0.3, 0.5, 0.7] {
                let t = start + (stop - start) * frac;
                utt.stream.eval(t, &mut params);
                model.deform(&params, &mut pose);
                out.features.push(reader.read(&params, &pose, fill));
                out.oculus.push(oculus_class(&e.ipa));
                out.azure.push(azure_class(&e.ipa));
                out.utterance.push(u);
                out.phone.push(e.ipa.clone());
                out.params.push(params.clone());
            }
        }
    }
    Ok(out)
}

/// Multinomial logistic regression by gradient descent with an L2 penalty `lambda`.
pub fn fit_softmax(
    z: &[[f32; FEATURE_COUNT]],
    labels: &[usize],
    classes: &[&str],
    steps: usize,
    lambda: f64,
) -> Softmax {
    let c = classes.len();
    let n = z.len().max(1) as f64;
    let mut w = vec![vec![0.0f64; FEATURE_COUNT + 1]; c];
    // Empty classes keep a low bias so they are never chosen without evidence.
    let mut counts = vec![0usize; c];
    for &l in labels {
        counts[l] += 1;
    }
    let mut p = vec![0.0f64; c];
    let rate = 0.5;
    for _ in 0..steps {
        let mut g = vec![vec![0.0f64; FEATURE_COUNT + 1]; c];
        for (x, &l) in z.iter().zip(labels) {
            let mut best = f64::NEG_INFINITY;
            for k in 0..c {
                p[k] = w[k][0]
                    + (0..FEATURE_COUNT)
                        .map(|j| w[k][j + 1] * x[j] as f64)
                        .sum::<f64>();
                best = best.max(p[k]);
            }
            let mut sum = 0.0;
            for pk in p.iter_mut() {
                *pk = (*pk - best).exp();
                sum += *pk;
            }
            for k in 0..c {
                let r = p[k] / sum - if k == l { 1.0 } else { 0.0 };
                g[k][0] += r;
                for j in 0..FEATURE_COUNT {
                    g[k][j + 1] += r * x[j] as f64;
                }
            }
        }
        for k in 0..c {
            for j in 0..=FEATURE_COUNT {
                let reg = if j == 0 { 0.0 } else { lambda * w[k][j] };
                w[k][j] -= rate * (g[k][j] / n + reg);
            }
        }
    }
    for k in 0..c {
        if counts[k] == 0 {
            w[k] = vec![0.0; FEATURE_COUNT + 1];
            w[k][0] = -10.0;
        }
    }
    Softmax {
        classes: classes.iter().map(|s| s.to_string()).collect(),
        bias: w.iter().map(|r| r[0] as f32).collect(),
        coefficients: w
            .iter()
            .map(|r| r[1..].iter().map(|x| *x as f32).collect())
            .collect(),
    }
}

/// Agreement of the most probable class with the labels, and per class (recall).
pub fn agreement(
    s: &Softmax,
    z: &[[f32; FEATURE_COUNT]],
    labels: &[usize],
) -> (f64, Vec<(usize, f64)>) {
    let c = s.classes.len();
    let mut p = vec![0.0f32; c];
    let mut hit = vec![0usize; c];
    let mut all = vec![0usize; c];
    for (x, &l) in z.iter().zip(labels) {
        s.probabilities(x, &mut p);
        let best = (0..c).fold(0, |b, i| if p[i] > p[b] { i } else { b });
        all[l] += 1;
        if best == l {
            hit[l] += 1;
        }
    }
    let total = all.iter().sum::<usize>().max(1);
    let per = (0..c)
        .map(|k| (all[k], hit[k] as f64 / all[k].max(1) as f64))
        .collect();
    (hit.iter().sum::<usize>() as f64 / total as f64, per)
}

/// Features standardised by `mean` and `scale`.
pub(super) fn standardise(
    f: &[Features],
    mean: &[f32; FEATURE_COUNT],
    scale: &[f32; FEATURE_COUNT],
) -> Vec<[f32; FEATURE_COUNT]> {
    f.iter()
        .map(|f| {
            let mut z = [0.0; FEATURE_COUNT];
            for j in 0..FEATURE_COUNT {
                z[j] = (f.0[j] - mean[j]) / scale[j];
            }
            z
        })
        .collect()
}

/// A softmax classifier for `labels` (every third utterance held out) and its report.
pub(super) fn classifier(
    samples: &Samples,
    z: &[[f32; FEATURE_COUNT]],
    labels: &[Option<usize>],
    classes: &[&str],
    o: &FitOptions,
) -> (Softmax, serde_json::Value) {
    let pick = |test: bool| -> (Vec<[f32; FEATURE_COUNT]>, Vec<usize>) {
        let mut zs = Vec::new();
        let mut ls = Vec::new();
        for i in 0..z.len() {
            if let Some(l) = labels[i] {
                if (samples.utterance[i] % 3 == 2) == test {
                    zs.push(z[i]);
                    ls.push(l);
                }
            }
        }
        (zs, ls)
    };
    let (ztr, ltr) = pick(false);
    let (zte, lte) = pick(true);
    let s = fit_softmax(&ztr, &ltr, classes, o.softmax_steps, 1e-4);
    let (train_acc, _) = agreement(&s, &ztr, &ltr);
    let (test_acc, per) = agreement(&s, &zte, &lte);
    let mut counts = vec![0usize; classes.len()];
    for &l in &ltr {
        counts[l] += 1;
    }
    let majority = (0..classes.len()).fold(0, |b, i| if counts[i] > counts[b] { i } else { b });
    let chance = lte.iter().filter(|&&l| l == majority).count() as f64 / lte.len().max(1) as f64;
    let r3 = |x: f64| (x * 1000.0).round() / 1000.0;
    let report = json!({
        "train_samples": ltr.len(),
        "held_out_samples": lte.len(),
        "train_agreement": r3(train_acc),
        "held_out_agreement": r3(test_acc),
        "held_out_majority_class_agreement": r3(chance),
        "held_out_per_class": classes.iter().zip(per).map(|(n, (c, r))| json!({"class": n, "samples": c, "agreement": r3(r)})).collect::<Vec<_>>(),
    });
    (s, report)
}
