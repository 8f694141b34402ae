//! The generator of the weight map (`data/weights-map.json`) and its measured error.
//!
//! ARKit: the ICT FaceKit head's 18 mouth and jaw blendshapes (MIT; `data/third_party/
//! ict-facekit/`) are aligned to the default head by a similarity transform of seven
//! landmarks, and each default-head skin vertex around the mouth is paired with the nearest
//! ICT skin vertex on the same side of the mouth slit. At randomly sampled poses of the
//! default head, the ICT weights in 0..1 whose displacements best reproduce the default
//! head's displacements at the paired vertices are found (box-constrained least squares);
//! a linear map from the state's standardised features to those weights is fitted by ridge
//! regression, and at run time clamped to 0..1. The error is measured on held-out poses.
//!
//! Visemes: softmax classifiers on the same features, trained on eSpeak NG utterances (the
//! state at three points of every phone, labelled by the phone's viseme class), scored on
//! held-out utterances by the agreement of the most probable viseme with the phone's.

mod arkit;
mod pairing;
mod visemes;

use std::path::Path;

use serde_json::json;

pub use arkit::{box_least_squares, displacement_error, fit_arkit, ArkitFit};
pub use pairing::{pair_ict, Pairing, ICT_SHAPES};
pub use visemes::{agreement, fit_softmax, speech_samples, Samples};

use super::channels::{AZURE, OCULUS};
use super::features::FEATURE_NAMES;
use super::WeightMap;
use crate::coart::Mapping;
use crate::error::Result;
use crate::model::Model;
use crate::tts::Espeak;
use visemes::{classifier, standardise};

/// The generator's settings.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Random poses for the ARKit fit.
    pub poses: usize,
    /// How many of them are held out for the error.
    pub held_out: usize,
    /// Seed of the poses.
    pub seed: u64,
    /// Default-head skin vertices within this distance of the mouth's centre are paired (mm).
    pub radius_mm: f32,
    /// Pairs further apart than this after the alignment are dropped (mm).
    pub max_pair_mm: f32,
    /// Ridge penalty of the linear maps (per sample, on standardised features).
    pub ridge: f64,
    /// Utterances for the viseme classifiers: (eSpeak NG voice, text); every third is held
    /// out.
    pub utterances: Vec<(String, String)>,
    /// Gradient steps of the softmax fit.
    pub softmax_steps: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        let en = [
            "The birch canoe slid on the smooth planks.",
            "Glue the sheet to the dark blue background.",
            "It's easy to tell the depth of a well.",
            "These days a chicken leg is a rare dish.",
            "Rice is often served in round bowls.",
            "The juice of lemons makes fine punch.",
            "The box was thrown beside the parked truck.",
            "The hogs were fed chopped corn and garbage.",
            "Four hours of steady work faced us.",
            "A large size in stockings is hard to sell.",
            "The boy was there when the sun rose.",
            "A rod is used to catch pink salmon.",
            "The source of the huge river is the clear spring.",
            "Kick the ball straight and follow through.",
            "Help the woman get back to her feet.",
            "A pot of tea helps to pass the evening.",
            "Smoky fires lack flame and heat.",
            "The soft cushion broke the man's fall.",
            "The salt breeze came across from the sea.",
            "The girl at the booth sold fifty bonds.",
            "Thick thistles thrive in the south.",
            "Mother, bring the other thimble, then breathe.",
            "Judge the vision of the measure by the church chimes.",
            "Bob paid Pam for the map of Oman.",
        ];
        let sv = [
            "Katten lekte med ett nystan.",
            "Han åkte buss till jobbet varje morgon.",
            "Vi fiskade abborre vid sjön i går.",
            "Flickan köpte sju gula tulpaner.",
            "Det regnar ofta på hösten i Göteborg.",
            "Pojken sprang fort över den gröna ängen.",
        ];
        let utterances = en
            .iter()
            .map(|t| ("en-us".to_string(), t.to_string()))
            .chain(sv.iter().map(|t| ("sv".to_string(), t.to_string())))
            .collect();
        FitOptions {
            poses: 800,
            held_out: 200,
            seed: 15,
            radius_mm: 45.0,
            max_pair_mm: 5.0,
            ridge: 1e-3,
            utterances,
            softmax_steps: 3000,
        }
    }
}

/// Makes the whole weight map: [`fit_arkit`] on the ICT head, the viseme classifiers on
/// eSpeak NG utterances of `o.utterances` through `mapping`.
pub fn generate(
    model: &Model,
    mapping: &Mapping,
    ict_dir: &Path,
    layout: &Path,
    engine: &mut Espeak,
    o: &FitOptions,
) -> Result<WeightMap> {
    let ark = fit_arkit(model, ict_dir, layout, o)?;
    let samples = speech_samples(engine, model, mapping, &o.utterances, &ark.fill)?;
    let z = standardise(&samples.features, &ark.mean, &ark.scale);
    let (oculus, oculus_report) = classifier(&samples, &z, &samples.oculus, &OCULUS, o);
    let (azure, azure_report) = classifier(&samples, &z, &samples.azure, &AZURE, o);
    // The ARKit map on speech: the states of the held-out utterances (the ARKit fit saw none).
    let speech: Vec<Vec<f32>> = (0..samples.params.len())
        .filter(|&i| samples.utterance[i] % 3 == 2)
        .map(|i| samples.params[i].clone())
        .collect();
    let speech_error = displacement_error(model, &ark.pairing, &ark, &speech);
    let mut arkit_error = ark.error.clone();
    arkit_error["speech_displacement_rms_mm"] = speech_error;
    Ok(WeightMap {
        format: "talkinghead-weights-map".into(),
        version: 1,
        description: format!(
            "Made by talkinghead::weights::fit::generate (hand-run: cargo test --release -p talkinghead-cli --test control -- --ignored write_weight_map; eSpeak NG {}). ARKit: clamped-linear map from the standardised features to the weights of the ICT FaceKit head's 18 mouth/jaw shapes that best reproduce the default head's skin displacements (box-constrained least squares at random poses, ridge regression). Visemes: softmax classifiers trained on eSpeak NG utterances labelled by phone class (every third utterance held out). See docs/weights.md.",
            engine.version()
        ),
        features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        fill: ark.fill.to_vec(),
        mean: ark.mean.to_vec(),
        scale: ark.scale.to_vec(),
        arkit: ark.channels,
        oculus,
        azure,
        error: json!({
            "arkit": arkit_error,
            "oculus": oculus_report,
            "azure": azure_report,
        }),
    })
}
