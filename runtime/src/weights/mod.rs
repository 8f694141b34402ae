//! Standard animation weights from the model's state, per frame: ARKit's 52 blendshape
//! weights, the Oculus/Meta 15 visemes (soft, summing to 1) and Azure's 22 viseme IDs (a label
//! track). Computed from the parameters and the articulatory measures of the deformed pose
//! (not from the phone), so coarticulation and the tongue carry over.
//!
//! The mapping is a fitted data file (`data/weights-map.json`, made by [`fit`]; the method
//! and its measured error are in docs/weights.md): a clamped-linear map from the standardised
//! [`features`] to the 18 ARKit mouth and jaw shapes the ICT FaceKit head has, two softmax
//! classifiers for the visemes, plus ARKit channels taken by name from the expression
//! parameters (eyes, brows, cheeks, nose) where the model has them.

pub mod channels;
pub mod features;
pub mod fit;
pub mod track;

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

pub use channels::{ARKIT, AZURE, OCULUS};
pub use features::{FeatureReader, Features, FEATURE_COUNT, FEATURE_NAMES};

use crate::error::{Error, Result};
use crate::model::{Model, Pose};

/// The fitted map shipped with the library.
const BUILTIN: &str = include_str!("../../../data/weights-map.json");

/// Which standard's weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Standard {
    /// ARKit's 52 blendshapes, each 0..1.
    Arkit,
    /// Oculus/Meta's 15 visemes, each 0..1, summing to 1.
    Oculus,
    /// Azure's viseme ID (one channel, `azure_viseme`, an integer 0..21 as a float).
    Azure,
}

/// The channel of [`Standard::Azure`].
pub const AZURE_CHANNEL: [&str; 1] = ["azure_viseme"];

impl Standard {
    /// `arkit`, `oculus` or `azure` (case-insensitive).
    pub fn parse(name: &str) -> Result<Standard> {
        match name.trim().to_ascii_lowercase().as_str() {
            "arkit" => Ok(Standard::Arkit),
            "oculus" | "meta" | "ovr" => Ok(Standard::Oculus),
            "azure" => Ok(Standard::Azure),
            other => Err(Error::Invalid(format!(
                "unknown weight standard `{other}` (expected arkit, oculus or azure)"
            ))),
        }
    }

    /// The lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Standard::Arkit => "arkit",
            Standard::Oculus => "oculus",
            Standard::Azure => "azure",
        }
    }

    /// The channel names, in the order [`Solver::weights`] writes them.
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            Standard::Arkit => &ARKIT,
            Standard::Oculus => &OCULUS,
            Standard::Azure => &AZURE_CHANNEL,
        }
    }
}

/// One clamped-linear ARKit channel: `clamp(bias + coefficients · z, 0, 1)` on the
/// standardised features `z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearChannel {
    /// ARKit name.
    pub name: String,
    /// Constant term.
    pub bias: f32,
    /// One per feature.
    pub coefficients: Vec<f32>,
}

/// A softmax classifier: `p_c ∝ exp(bias_c + coefficients_c · z)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Softmax {
    /// Class names.
    pub classes: Vec<String>,
    /// One per class.
    pub bias: Vec<f32>,
    /// One row of one value per feature, per class.
    pub coefficients: Vec<Vec<f32>>,
}

impl Softmax {
    /// Class probabilities of the standardised features `z` into `out` (one per class).
    pub fn probabilities(&self, z: &[f32], out: &mut [f32]) {
        let mut best = f32::NEG_INFINITY;
        for (c, o) in out.iter_mut().enumerate().take(self.classes.len()) {
            let s: f32 = self.bias[c]
                + self.coefficients[c]
                    .iter()
                    .zip(z)
                    .map(|(a, b)| a * b)
                    .sum::<f32>();
            *o = s;
            best = best.max(s);
        }
        let mut sum = 0.0;
        for o in out.iter_mut().take(self.classes.len()) {
            *o = (*o - best).exp();
            sum += *o;
        }
        for o in out.iter_mut().take(self.classes.len()) {
            *o /= sum;
        }
    }
}

/// The weight map file (`talkinghead-weights-map`, version 1): how the features are
/// standardised, the fitted channels and classifiers, and the error measured when it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightMap {
    /// `talkinghead-weights-map`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// What it is and how it was made.
    pub description: String,
    /// The feature names ([`FEATURE_NAMES`]).
    pub features: Vec<String>,
    /// The default head's neutral features: the value of a feature a model cannot give.
    pub fill: Vec<f32>,
    /// Standardisation: `z = (feature − mean) / scale`.
    pub mean: Vec<f32>,
    /// Standardisation scale (positive).
    pub scale: Vec<f32>,
    /// The fitted ARKit channels.
    pub arkit: Vec<LinearChannel>,
    /// The Oculus viseme classifier (classes in [`OCULUS`] order).
    pub oculus: Softmax,
    /// The Azure viseme classifier (classes in [`AZURE`] order).
    pub azure: Softmax,
    /// The error measured by the generator (free-form figures; docs/weights.md explains them).
    pub error: serde_json::Value,
}

impl WeightMap {
    /// The map shipped with the library (`data/weights-map.json`).
    pub fn builtin() -> &'static WeightMap {
        static MAP: OnceLock<WeightMap> = OnceLock::new();
        MAP.get_or_init(|| {
            // The embedded file is checked by the tests; a broken one is a build defect.
            WeightMap::from_json(BUILTIN, "data/weights-map.json")
                .expect("the embedded weight map is valid")
        })
    }

    /// Parses and checks a map; errors name `source`.
    pub fn from_json(text: &str, source: &str) -> Result<WeightMap> {
        let map: WeightMap = serde_json::from_str(text)
            .map_err(|e| Error::Invalid(format!("{source}: line {}: {e}", e.line())))?;
        let bad = |what: String| Err(Error::Invalid(format!("{source}: {what}")));
        if map.format != "talkinghead-weights-map" || map.version != 1 {
            return bad("not a talkinghead-weights-map version 1".into());
        }
        if map.features != FEATURE_NAMES {
            return bad("its features are not this version's FEATURE_NAMES".into());
        }
        for (what, v) in [
            ("fill", &map.fill),
            ("mean", &map.mean),
            ("scale", &map.scale),
        ] {
            if v.len() != FEATURE_COUNT || v.iter().any(|x| !x.is_finite()) {
                return bad(format!("`{what}` needs {FEATURE_COUNT} finite values"));
            }
        }
        if map.scale.iter().any(|s| *s <= 0.0) {
            return bad("`scale` values must be positive".into());
        }
        for c in &map.arkit {
            if !ARKIT.contains(&c.name.as_str()) {
                return bad(format!("`{}` is not an ARKit blendshape", c.name));
            }
            if c.coefficients.len() != FEATURE_COUNT
                || !c.bias.is_finite()
                || c.coefficients.iter().any(|x| !x.is_finite())
            {
                return bad(format!(
                    "channel `{}`: needs {FEATURE_COUNT} finite coefficients",
                    c.name
                ));
            }
        }
        for (what, s, names) in [
            ("oculus", &map.oculus, &OCULUS[..]),
            ("azure", &map.azure, &AZURE[..]),
        ] {
            if s.classes != names
                || s.bias.len() != names.len()
                || s.coefficients.len() != names.len()
                || s.coefficients.iter().any(|r| r.len() != FEATURE_COUNT)
                || s.bias
                    .iter()
                    .chain(s.coefficients.iter().flatten())
                    .any(|x| !x.is_finite())
            {
                return bad(format!("`{what}`: needs the classes {names:?}, finite, {FEATURE_COUNT} coefficients each"));
            }
        }
        Ok(map)
    }

    /// The standardised features.
    pub fn standardise(&self, f: &Features) -> [f32; FEATURE_COUNT] {
        let mut z = [0.0; FEATURE_COUNT];
        for (i, z) in z.iter_mut().enumerate() {
            *z = (f.0[i] - self.mean[i]) / self.scale[i];
        }
        z
    }
}

/// The expression parameters the ARKit channels read by name.
const EXPRESSION: [&str; 15] = crate::model::EXPRESSION_PARAMETERS;

/// Computes a model's weights from its state. Made once per model; parameters are found by
/// name, and a model that lacks some (an imported head without expression parameters, say)
/// gets those channels at 0 — see [`Solver::missing`].
#[derive(Debug, Clone)]
pub struct Solver {
    map: &'static WeightMap,
    reader: FeatureReader,
    fill: [f32; FEATURE_COUNT],
    expression: [Option<usize>; 15],
    arkit_index: Vec<usize>,
}

impl Solver {
    /// A solver for `model` with the built-in map.
    pub fn new(model: &Model) -> Solver {
        let map = WeightMap::builtin();
        let mut fill = [0.0; FEATURE_COUNT];
        fill.copy_from_slice(&map.fill);
        let find = |n: &str| model.parameters.iter().position(|p| p.name == n);
        let mut expression = [None; 15];
        for (slot, name) in expression.iter_mut().zip(EXPRESSION) {
            *slot = find(name);
        }
        let arkit_index = map
            .arkit
            .iter()
            .map(|c| ARKIT.iter().position(|n| *n == c.name).unwrap_or(0))
            .collect();
        Solver {
            map,
            reader: FeatureReader::new(model),
            fill,
            expression,
            arkit_index,
        }
    }

    /// The expression parameters `model` lacks (their ARKit channels stay at 0; without the
    /// head ones there is no head rotation).
    pub fn missing(&self) -> Vec<&'static str> {
        EXPRESSION
            .iter()
            .zip(&self.expression)
            .filter(|(_, i)| i.is_none())
            .map(|(n, _)| *n)
            .collect()
    }

    /// The features of a state.
    pub fn features(&self, params: &[f32], pose: &Pose) -> Features {
        self.reader.read(params, pose, &self.fill)
    }

    /// Writes the weights of `standard` for the state (`params`, and `pose`: the model
    /// deformed by them) into `out`, which must hold `standard.channels().len()` values.
    pub fn weights(
        &self,
        standard: Standard,
        params: &[f32],
        pose: &Pose,
        out: &mut [f32],
    ) -> Result<()> {
        let n = standard.channels().len();
        if out.len() < n {
            return Err(Error::Invalid(format!(
                "{} weights need {n} values, the buffer holds {}",
                standard.name(),
                out.len()
            )));
        }
        let f = self.features(params, pose);
        self.weights_of(standard, &f, params, &mut out[..n]);
        Ok(())
    }

    /// [`Solver::weights`] from features already read.
    pub fn weights_of(&self, standard: Standard, f: &Features, params: &[f32], out: &mut [f32]) {
        let z = self.map.standardise(f);
        match standard {
            Standard::Arkit => self.arkit(f, &z, params, out),
            Standard::Oculus => self.map.oculus.probabilities(&z, out),
            Standard::Azure => {
                let mut p = [0.0f32; 22];
                self.map.azure.probabilities(&z, &mut p);
                let best = (0..22).fold(0, |b, i| if p[i] > p[b] { i } else { b });
                out[0] = best as f32;
            }
        }
    }

    fn arkit(&self, f: &Features, z: &[f32; FEATURE_COUNT], params: &[f32], out: &mut [f32]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for (c, &i) in self.map.arkit.iter().zip(&self.arkit_index) {
            let s = c.bias
                + c.coefficients
                    .iter()
                    .zip(z)
                    .map(|(a, b)| a * b)
                    .sum::<f32>();
            out[i] = s.clamp(0.0, 1.0);
        }
        let idx = |name: &str| ARKIT.iter().position(|n| *n == name).unwrap_or(0);
        // mouthClose: ARKit's lips-together-while-the-jaw-is-open, from the state.
        let jaw = out[idx("jawOpen")];
        out[idx("mouthClose")] = (jaw * f.get("lips_closed").unwrap_or(0.0)).clamp(0.0, 1.0);
        // tongueOut: the tongue tip past the upper incisors, full at 10 mm.
        out[idx("tongueOut")] =
            (f.get("tongue_tip_front_mm").unwrap_or(0.0) / 10.0).clamp(0.0, 1.0);
        // The expression parameters, by name (absent ones leave their channels at 0).
        let e = |k: usize| -> f32 {
            self.expression[k]
                .and_then(|i| params.get(i).copied())
                .filter(|v| v.is_finite())
                .unwrap_or(0.0)
        };
        let mut set = |name: &str, v: f32| {
            let o = &mut out[idx(name)];
            *o = o.max(v.clamp(0.0, 1.0));
        };
        set("eyeBlinkLeft", e(0));
        set("eyeBlinkRight", e(1));
        let (yaw, pitch, verg) = (e(2), e(3), e(4));
        // Each eye's yaw in units of 30°, positive to the subject's left; vergence turns both
        // inwards by atan(32 mm · v / 100 mm).
        let turn = (0.32 * verg).atan().to_degrees() / 30.0;
        let (left, right) = (yaw - turn, yaw + turn);
        set("eyeLookOutLeft", left);
        set("eyeLookInLeft", -left);
        set("eyeLookInRight", right);
        set("eyeLookOutRight", -right);
        for side in ["Left", "Right"] {
            set(&format!("eyeLookUp{side}"), pitch);
            set(&format!("eyeLookDown{side}"), -pitch);
            set(&format!("browDown{side}"), e(10));
            set(&format!("browOuterUp{side}"), e(9));
            set(&format!("mouthSmile{side}"), e(11));
            set(&format!("mouthFrown{side}"), e(12));
            set(&format!("noseSneer{side}"), e(14));
            set(&format!("cheekSquint{side}"), e(13));
            set(&format!("eyeSquint{side}"), e(13));
        }
        set("browInnerUp", e(8));
    }

    /// The head's rotation from `head_yaw`, `head_pitch`, `head_roll` (yaw about +y, pitch
    /// about −x so that chin up is positive, roll about −z so that the top of the head to the
    /// subject's left is positive; 1 = 30°, 20°, 15°),
    /// or `None` when the model has none of them.
    pub fn head_rotation(&self, params: &[f32]) -> Option<glam::Quat> {
        let get = |k: usize| {
            self.expression[k]
                .and_then(|i| params.get(i).copied())
                .filter(|v| v.is_finite())
        };
        let (y, p, r) = (get(5), get(6), get(7));
        if y.is_none() && p.is_none() && r.is_none() {
            return None;
        }
        let yaw = y.unwrap_or(0.0) * 30f32.to_radians();
        let pitch = p.unwrap_or(0.0) * 20f32.to_radians();
        let roll = r.unwrap_or(0.0) * 15f32.to_radians();
        // Chin up turns +z (forward) towards +y: a rotation about −x.
        Some(
            glam::Quat::from_rotation_y(yaw)
                * glam::Quat::from_rotation_x(-pitch)
                * glam::Quat::from_rotation_z(-roll),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(model: &Model, settings: &[&str], standard: Standard) -> Vec<f32> {
        let params = model.params_from_settings(settings).unwrap();
        let mut pose = model.rest_pose();
        model.deform(&params, &mut pose);
        let mut out = vec![f32::NAN; standard.channels().len()];
        Solver::new(model)
            .weights(standard, &params, &pose, &mut out)
            .unwrap();
        out
    }

    fn ch(w: &[f32], name: &str) -> f32 {
        w[ARKIT.iter().position(|n| *n == name).unwrap()]
    }

    #[test]
    fn builtin_map_is_valid_and_fitted() {
        let m = WeightMap::builtin();
        assert_eq!(m.arkit.len(), 18);
        assert!(m
            .arkit
            .iter()
            .any(|c| c.coefficients.iter().any(|x| *x != 0.0)));
        assert!(WeightMap::from_json("{}", "x.json").is_err());
        let broken = BUILTIN.replacen("\"jawOpen\"", "\"jawOpenWide\"", 1);
        let e = WeightMap::from_json(&broken, "w.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("w.json") && e.contains("jawOpenWide"), "{e}");
    }

    #[test]
    fn arkit_follows_the_articulation() {
        let m = Model::default_head();
        let rest = weights(&m, &[], Standard::Arkit);
        assert!(rest.iter().all(|w| (0.0..=1.0).contains(w)));
        assert!(ch(&rest, "jawOpen") < 0.1, "{}", ch(&rest, "jawOpen"));
        let open = weights(&m, &["jaw_open=1"], Standard::Arkit);
        assert!(ch(&open, "jawOpen") > 0.3, "{}", ch(&open, "jawOpen"));
        let round = weights(&m, &["lip_rounding=1"], Standard::Arkit);
        assert!(
            ch(&round, "mouthPucker") + ch(&round, "mouthFunnel")
                > ch(&rest, "mouthPucker") + ch(&rest, "mouthFunnel") + 0.2
        );
        let out = weights(
            &m,
            &["tongue_tip_advance=1", "jaw_open=0.6"],
            Standard::Arkit,
        );
        assert!(ch(&out, "tongueOut") >= ch(&rest, "tongueOut"));
    }

    #[test]
    fn visemes_sum_to_one_and_read_the_closure() {
        let m = Model::default_head();
        let w = weights(&m, &["jaw_open=0.1"], Standard::Oculus);
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        // The middle of the /p/ of /apa/ through the default mapping (its bilabial closure):
        // PP is the most probable viseme.
        use crate::phoneme::{Segment, Timeline};
        let tl = Timeline::from_segments([
            Segment::new("a", 0.0, 0.2),
            Segment::new("p", 0.2, 0.3),
            Segment::new("a", 0.3, 0.5),
        ])
        .unwrap();
        let ev = crate::coart::Evaluator::new(&crate::Mapping::default_mapping(), &m)
            .unwrap()
            .with_timeline(&tl);
        let mut p = m.neutral_values();
        ev.eval(0.25, &mut p);
        let mut pose = m.rest_pose();
        m.deform(&p, &mut pose);
        let solver = Solver::new(&m);
        assert!(solver.features(&p, &pose).get("lip_aperture_mm").unwrap() < 0.5);
        let mut closed = [0.0; 15];
        solver
            .weights(Standard::Oculus, &p, &pose, &mut closed)
            .unwrap();
        let best = (0..15).fold(0, |b, i| if closed[i] > closed[b] { i } else { b });
        assert_eq!(OCULUS[best], "PP", "{closed:?}");
        ev.eval(0.1, &mut p);
        m.deform(&p, &mut pose);
        solver
            .weights(Standard::Oculus, &p, &pose, &mut closed)
            .unwrap();
        assert_eq!(
            OCULUS[(0..15).fold(0, |b, i| if closed[i] > closed[b] { i } else { b })],
            "aa",
            "{closed:?}"
        );
        let open = weights(&m, &["jaw_open=1"], Standard::Oculus);
        assert!(open[1] < 0.2, "PP at an open jaw: {}", open[1]);
        let az = weights(&m, &["jaw_open=1"], Standard::Azure);
        assert!(az[0].fract() == 0.0 && (0.0..22.0).contains(&az[0]));
    }

    #[test]
    fn a_model_without_the_parameters_gets_fill_values() {
        let mut m = Model::default_head();
        for p in &mut m.parameters {
            p.name = format!("other_{}", p.name);
        }
        let params = m.neutral_values();
        let pose = m.rest_pose();
        let s = Solver::new(&m);
        assert_eq!(s.missing().len(), 15);
        assert!(s.head_rotation(&params).is_none());
        let mut out = [0.0; 52];
        s.weights(Standard::Arkit, &params, &pose, &mut out)
            .unwrap();
        assert!(out.iter().all(|w| w.is_finite()));
        assert!(s
            .weights(Standard::Arkit, &params, &pose, &mut [0.0; 3])
            .is_err());
    }

    #[test]
    fn standards_parse() {
        assert_eq!(Standard::parse("ARKit").unwrap(), Standard::Arkit);
        assert_eq!(Standard::parse("oculus").unwrap().channels().len(), 15);
        let e = Standard::parse("vrm").unwrap_err().to_string();
        assert!(e.contains("vrm"), "{e}");
    }
}
