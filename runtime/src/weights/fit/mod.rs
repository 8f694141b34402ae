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

use std::path::Path;

use glam::Vec3;
use nalgebra::{DMatrix, Matrix3};
use serde_json::json;

use super::channels::{azure_class, oculus_class, AZURE, OCULUS};
use super::features::{FeatureReader, Features, FEATURE_COUNT, FEATURE_NAMES};
use super::{LinearChannel, Softmax, WeightMap};
use crate::coart::Mapping;
use crate::error::{Error, Result};
use crate::fit::innerlip::Rng;
use crate::model::obj::read_obj;
use crate::model::{Model, Pose};
use crate::tts::{speak, Espeak, EventTiming};

/// The ICT FaceKit shapes the fit uses (file names without `.obj.xz`) and their ARKit names.
pub const ICT_SHAPES: [(&str, &str); 18] = [
    ("jawOpen", "jawOpen"),
    ("jawForward", "jawForward"),
    ("jawLeft", "jawLeft"),
    ("jawRight", "jawRight"),
    ("mouthFunnel", "mouthFunnel"),
    ("mouthPucker", "mouthPucker"),
    ("mouthRollUpper", "mouthRollUpper"),
    ("mouthRollLower", "mouthRollLower"),
    ("mouthUpperUp_L", "mouthUpperUpLeft"),
    ("mouthUpperUp_R", "mouthUpperUpRight"),
    ("mouthLowerDown_L", "mouthLowerDownLeft"),
    ("mouthLowerDown_R", "mouthLowerDownRight"),
    ("mouthSmile_L", "mouthSmileLeft"),
    ("mouthSmile_R", "mouthSmileRight"),
    ("mouthPress_L", "mouthPressLeft"),
    ("mouthPress_R", "mouthPressRight"),
    ("mouthStretch_L", "mouthStretchLeft"),
    ("mouthStretch_R", "mouthStretchRight"),
];

/// The last polygon of the ICT head's skin (data/ict-facekit-layout.json).
const ICT_SKIN_LAST_FACE: u32 = 11143;

/// The landmarks both heads have, for the alignment.
const ALIGN_LANDMARKS: [&str; 7] = [
    "chin",
    "nose_tip",
    "nasion",
    "upper_lip_outer_mid",
    "lower_lip_outer_mid",
    "upper_lip_inner_mid",
    "lower_lip_inner_mid",
];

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

/// The ICT head's blendshape displacements at the vertices paired with the default head's,
/// in the default head's frame (mm).
#[derive(Debug, Clone)]
pub struct Pairing {
    /// Default-head skin vertex of each pair.
    pub vertices: Vec<u32>,
    /// Per shape (ICT_SHAPES order), the displacement of each pair's ICT vertex (mm).
    pub basis: Vec<Vec<Vec3>>,
    /// Mean distance of the pairs after alignment (mm).
    pub mean_pair_mm: f32,
    /// RMS residual of the landmark alignment (mm).
    pub landmark_rms_mm: f32,
    /// The similarity's scale (ICT centimetres to mm: about 10).
    pub scale: f32,
}

fn umeyama(src: &[Vec3], dst: &[Vec3]) -> (f32, Matrix3<f64>, Vec3) {
    let n = src.len() as f64;
    let ms = src.iter().copied().sum::<Vec3>() / src.len() as f32;
    let md = dst.iter().copied().sum::<Vec3>() / dst.len() as f32;
    let mut cov = Matrix3::<f64>::zeros();
    let mut var = 0.0f64;
    for (s, d) in src.iter().zip(dst) {
        let a = (*s - ms).as_dvec3();
        let b = (*d - md).as_dvec3();
        var += a.length_squared();
        for i in 0..3 {
            for j in 0..3 {
                cov[(i, j)] += b[i] * a[j];
            }
        }
    }
    cov /= n;
    var /= n;
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u.unwrap_or_default(), svd.v_t.unwrap_or_default());
    let mut sgn = Matrix3::<f64>::identity();
    if (u * vt).determinant() < 0.0 {
        sgn[(2, 2)] = -1.0;
    }
    let r = u * sgn * vt;
    let trace: f64 = (0..3).map(|i| svd.singular_values[i] * sgn[(i, i)]).sum();
    let s = (trace / var) as f32;
    let rm = apply(&r, ms) * s;
    (s, r, md - rm)
}

fn apply(r: &Matrix3<f64>, v: Vec3) -> Vec3 {
    let v = v.as_dvec3();
    Vec3::new(
        (r[(0, 0)] * v.x + r[(0, 1)] * v.y + r[(0, 2)] * v.z) as f32,
        (r[(1, 0)] * v.x + r[(1, 1)] * v.y + r[(1, 2)] * v.z) as f32,
        (r[(2, 0)] * v.x + r[(2, 1)] * v.y + r[(2, 2)] * v.z) as f32,
    )
}

/// Pairs the default head's mouth-region skin vertices with the ICT head's (`ict_dir`: the
/// folder of `generic_neutral_mesh.obj.xz` and the shapes; `layout`: its mesh layout JSON).
pub fn pair_ict(model: &Model, ict_dir: &Path, layout: &Path, o: &FitOptions) -> Result<Pairing> {
    let skin = model
        .mesh_index("skin")
        .ok_or_else(|| Error::Invalid("the model has no `skin` mesh".into()))?;
    let rest = model.rest_pose();
    let neutral = read_obj(&ict_dir.join("generic_neutral_mesh.obj.xz"))?;
    let layout_text = std::fs::read_to_string(layout).map_err(|e| Error::io(layout, e))?;
    let layout_json: serde_json::Value = serde_json::from_str(&layout_text)
        .map_err(|e| Error::parse(layout, format!("line {}: {e}", e.line())))?;
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for name in ALIGN_LANDMARKS {
        let i = layout_json["landmarks"][name]
            .as_u64()
            .ok_or_else(|| Error::parse(layout, format!("no landmark `{name}`")))?;
        let p = *neutral
            .positions
            .get(i as usize)
            .ok_or_else(|| Error::parse(layout, format!("landmark `{name}` out of range")))?;
        let at = model
            .landmark(name)
            .ok_or_else(|| Error::Invalid(format!("the model has no landmark `{name}`")))?;
        src.push(p);
        dst.push(model.position(&rest, at));
    }
    let (s, r, t) = umeyama(&src, &dst);
    let map = |p: Vec3| apply(&r, p) * s + t;
    let landmark_rms_mm = (src
        .iter()
        .zip(&dst)
        .map(|(a, b)| (map(*a) - *b).length_squared())
        .sum::<f32>()
        / src.len() as f32)
        .sqrt();
    // The ICT skin's vertices, aligned; the slit's height from the inner-lip landmarks.
    let mut used = vec![false; neutral.positions.len()];
    for (tri, face) in neutral.triangles.iter().zip(&neutral.triangle_face) {
        if *face <= ICT_SKIN_LAST_FACE {
            for &v in tri {
                used[v as usize] = true;
            }
        }
    }
    let ict: Vec<(usize, Vec3)> = used
        .iter()
        .enumerate()
        .filter(|(_, u)| **u)
        .map(|(i, _)| (i, map(neutral.positions[i])))
        .collect();
    let slit_ict = (map(src[5]).y + map(src[6]).y) / 2.0;
    let centre = (dst[5] + dst[6]) / 2.0;
    let mut vertices = Vec::new();
    let mut partners = Vec::new();
    let mut dist_sum = 0.0;
    for (v, p) in rest.positions[skin].iter().enumerate() {
        if p.distance(centre) > o.radius_mm || p.z < centre.z - 30.0 {
            continue;
        }
        let upper = p.y > centre.y;
        let best = ict
            .iter()
            .filter(|(_, q)| (q.y > slit_ict) == upper)
            .map(|(i, q)| (*i, q.distance(*p)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, d)) = best {
            if d <= o.max_pair_mm {
                vertices.push(v as u32);
                partners.push(i);
                dist_sum += d;
            }
        }
    }
    if vertices.len() < 50 {
        return Err(Error::Invalid(format!(
            "only {} vertices of the default head pair with the ICT head",
            vertices.len()
        )));
    }
    let mut basis = Vec::new();
    for (file, _) in ICT_SHAPES {
        let shape = read_obj(&ict_dir.join(format!("{file}.obj.xz")))?;
        if shape.positions.len() != neutral.positions.len() {
            return Err(Error::Invalid(format!(
                "{file}.obj.xz: {} vertices, the neutral has {}",
                shape.positions.len(),
                neutral.positions.len()
            )));
        }
        basis.push(
            partners
                .iter()
                .map(|&i| apply(&r, shape.positions[i] - neutral.positions[i]) * s)
                .collect(),
        );
    }
    Ok(Pairing {
        mean_pair_mm: dist_sum / vertices.len() as f32,
        vertices,
        basis,
        landmark_rms_mm,
        scale: s,
    })
}

/// Box-constrained least squares `min |B w − d|², 0 ≤ w ≤ 1` by projected coordinate
/// descent on the normal equations (`gram = BᵀB`, `rhs = Bᵀd`).
pub fn box_least_squares(gram: &[Vec<f64>], rhs: &[f64], sweeps: usize) -> Vec<f64> {
    let k = rhs.len();
    let mut w = vec![0.0; k];
    for _ in 0..sweeps {
        for i in 0..k {
            if gram[i][i] <= 0.0 {
                continue;
            }
            let gw: f64 = (0..k).map(|j| gram[i][j] * w[j]).sum();
            w[i] = (w[i] + (rhs[i] - gw) / gram[i][i]).clamp(0.0, 1.0);
        }
    }
    w
}

/// Ridge regression with a bias column: rows of `x` (standardised features) to rows of `y`;
/// returns per output (bias, coefficients).
fn ridge(x: &[[f32; FEATURE_COUNT]], y: &[Vec<f64>], lambda: f64) -> Result<Vec<(f64, Vec<f64>)>> {
    let n = x.len();
    let p = FEATURE_COUNT + 1;
    let k = y.first().map_or(0, Vec::len);
    let xm = DMatrix::from_fn(n, p, |i, j| if j == 0 { 1.0 } else { x[i][j - 1] as f64 });
    let ym = DMatrix::from_fn(n, k, |i, j| y[i][j]);
    let mut a = xm.transpose() * &xm;
    for j in 1..p {
        a[(j, j)] += lambda * n as f64;
    }
    let b = xm.transpose() * ym;
    let sol = a
        .lu()
        .solve(&b)
        .ok_or_else(|| Error::Invalid("the weight fit's normal equations are singular".into()))?;
    Ok((0..k)
        .map(|c| (sol[(0, c)], (1..p).map(|j| sol[(j, c)]).collect()))
        .collect())
}

/// A random pose: each of the twelve articulatory parameters (by name), with probability 0.6,
/// uniform in its valid interval, else neutral; every other parameter (expression) neutral, so
/// that the fit does not change when a model gains parameters.
fn random_params(model: &Model, rng: &mut Rng) -> Vec<f32> {
    let mut out = model.neutral_values();
    for name in crate::model::ARTICULATORY_PARAMETERS {
        if let Some(i) = model.parameters.iter().position(|p| p.name == name) {
            let p = &model.parameters[i];
            if rng.uniform() < 0.6 {
                out[i] = p.min + (p.max - p.min) * rng.uniform() as f32;
            }
        }
    }
    out
}

fn displacement(pose: &Pose, rest: &Pose, skin: usize, vertices: &[u32]) -> Vec<Vec3> {
    vertices
        .iter()
        .map(|&v| pose.positions[skin][v as usize] - rest.positions[skin][v as usize])
        .collect()
}

/// The ARKit part of a fit: the channels (on standardised features), the standardisation, and
/// the measured error.
#[derive(Debug, Clone)]
pub struct ArkitFit {
    /// Neutral features of the model (the fill values).
    pub fill: [f32; FEATURE_COUNT],
    /// Standardisation mean.
    pub mean: [f32; FEATURE_COUNT],
    /// Standardisation scale.
    pub scale: [f32; FEATURE_COUNT],
    /// The fitted channels.
    pub channels: Vec<LinearChannel>,
    /// The measured error (JSON).
    pub error: serde_json::Value,
    /// The vertex pairing the fit used.
    pub pairing: Pairing,
}

/// Displacement RMS (mm) over `poses` (parameter vectors of `model`): with no weights, with
/// the best ICT weights, and with `channels` (the fitted map, on features standardised by
/// `mean`, `scale`).
pub fn displacement_error(
    model: &Model,
    pairing: &Pairing,
    fit: &ArkitFit,
    poses: &[Vec<f32>],
) -> serde_json::Value {
    let skin = model.mesh_index("skin").unwrap_or(0);
    let rest = model.rest_pose();
    let mut pose = model.rest_pose();
    let reader = FeatureReader::new(model);
    let k = pairing.basis.len();
    let nv = pairing.vertices.len();
    let dot =
        |a: &[Vec3], b: &[Vec3]| -> f64 { a.iter().zip(b).map(|(x, y)| x.dot(*y) as f64).sum() };
    let gram: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            (0..k)
                .map(|j| dot(&pairing.basis[i], &pairing.basis[j]))
                .collect()
        })
        .collect();
    let recon = |w: &[f64]| -> Vec<Vec3> {
        (0..nv)
            .map(|v| (0..k).map(|s| pairing.basis[s][v] * w[s] as f32).sum())
            .collect()
    };
    let (mut e0, mut eb, mut ef) = (0.0f64, 0.0f64, 0.0f64);
    for params in poses {
        model.deform(params, &mut pose);
        let d = displacement(&pose, &rest, skin, &pairing.vertices);
        let rhs: Vec<f64> = (0..k).map(|i| dot(&pairing.basis[i], &d)).collect();
        let best = recon(&box_least_squares(&gram, &rhs, 200));
        let f = reader.read(params, &pose, &fit.fill);
        let w: Vec<f64> = fit
            .channels
            .iter()
            .map(|c| {
                let s: f32 = c.bias
                    + c.coefficients
                        .iter()
                        .enumerate()
                        .map(|(j, a)| a * (f.0[j] - fit.mean[j]) / fit.scale[j])
                        .sum::<f32>();
                s.clamp(0.0, 1.0) as f64
            })
            .collect();
        let got = recon(&w);
        for v in 0..nv {
            e0 += d[v].length_squared() as f64;
            eb += (best[v] - d[v]).length_squared() as f64;
            ef += (got[v] - d[v]).length_squared() as f64;
        }
    }
    let cnt = (poses.len().max(1) * nv) as f64;
    let rms = |e: f64| ((e / cnt).sqrt() * 1000.0).round() / 1000.0;
    json!({
        "poses": poses.len(),
        "no_weights": rms(e0),
        "best_ict_weights": rms(eb),
        "fitted_map": rms(ef),
    })
}

/// Fits the ARKit channels (see the module's documentation).
pub fn fit_arkit(model: &Model, ict_dir: &Path, layout: &Path, o: &FitOptions) -> Result<ArkitFit> {
    if o.held_out == 0 || o.held_out >= o.poses {
        return Err(Error::Invalid("the fit needs 0 < held_out < poses".into()));
    }
    let pairing = pair_ict(model, ict_dir, layout, o)?;
    let skin = model.mesh_index("skin").unwrap_or(0);
    let rest = model.rest_pose();
    let k = ICT_SHAPES.len();
    let nv = pairing.vertices.len();
    let dot =
        |a: &[Vec3], b: &[Vec3]| -> f64 { a.iter().zip(b).map(|(x, y)| x.dot(*y) as f64).sum() };
    let gram: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            (0..k)
                .map(|j| dot(&pairing.basis[i], &pairing.basis[j]))
                .collect()
        })
        .collect();
    let reader = FeatureReader::new(model);
    let mut fill = [0.0; FEATURE_COUNT];
    let neutral = model.neutral_values();
    let mut pose = model.rest_pose();
    model.deform(&neutral, &mut pose);
    let f0 = reader.read(&neutral, &pose, &[0.0; FEATURE_COUNT]);
    fill.copy_from_slice(f0.values());
    let mut rng = Rng::new(o.seed);
    let mut feats: Vec<Features> = Vec::with_capacity(o.poses);
    let mut targets: Vec<Vec<f64>> = Vec::with_capacity(o.poses);
    let mut disps: Vec<Vec<Vec3>> = Vec::with_capacity(o.poses);
    for _ in 0..o.poses {
        let params = random_params(model, &mut rng);
        model.deform(&params, &mut pose);
        feats.push(reader.read(&params, &pose, &fill));
        let d = displacement(&pose, &rest, skin, &pairing.vertices);
        let rhs: Vec<f64> = (0..k).map(|i| dot(&pairing.basis[i], &d)).collect();
        targets.push(box_least_squares(&gram, &rhs, 200));
        disps.push(d);
    }
    let mut mean = [0.0f32; FEATURE_COUNT];
    let mut scale = [0.0f32; FEATURE_COUNT];
    let n = feats.len() as f32;
    for j in 0..FEATURE_COUNT {
        mean[j] = feats.iter().map(|f| f.0[j]).sum::<f32>() / n;
        let var = feats
            .iter()
            .map(|f| (f.0[j] - mean[j]).powi(2))
            .sum::<f32>()
            / n;
        scale[j] = if var.sqrt() > 1e-6 { var.sqrt() } else { 1.0 };
    }
    let z: Vec<[f32; FEATURE_COUNT]> = feats
        .iter()
        .map(|f| {
            let mut z = [0.0; FEATURE_COUNT];
            for j in 0..FEATURE_COUNT {
                z[j] = (f.0[j] - mean[j]) / scale[j];
            }
            z
        })
        .collect();
    let train = o.poses - o.held_out;
    let coef = ridge(&z[..train], &targets[..train], o.ridge)?;
    let predict = |zi: &[f32; FEATURE_COUNT]| -> Vec<f64> {
        coef.iter()
            .map(|(b, c)| {
                (b + c.iter().zip(zi).map(|(a, x)| a * *x as f64).sum::<f64>()).clamp(0.0, 1.0)
            })
            .collect()
    };
    // Held-out error: displacement RMS (mm) with no weights, the best weights, the fitted.
    let recon = |w: &[f64]| -> Vec<Vec3> {
        (0..nv)
            .map(|v| (0..k).map(|s| pairing.basis[s][v] * w[s] as f32).sum())
            .collect()
    };
    let (mut e0, mut eb, mut ef) = (0.0f64, 0.0f64, 0.0f64);
    let mut werr = vec![0.0f64; k];
    for i in train..o.poses {
        let d = &disps[i];
        let best = recon(&targets[i]);
        let w = predict(&z[i]);
        let fit = recon(&w);
        for v in 0..nv {
            e0 += d[v].length_squared() as f64;
            eb += (best[v] - d[v]).length_squared() as f64;
            ef += (fit[v] - d[v]).length_squared() as f64;
        }
        for s in 0..k {
            werr[s] += (w[s] - targets[i][s]).powi(2);
        }
    }
    let cnt = (o.held_out * nv) as f64;
    let rms = |e: f64| ((e / cnt).sqrt() * 1000.0).round() / 1000.0;
    let per_shape: Vec<serde_json::Value> = ICT_SHAPES
        .iter()
        .enumerate()
        .map(|(s, (_, name))| {
            let w_rms = (werr[s] / o.held_out as f64).sqrt();
            let b_rms = (gram[s][s] / nv as f64).sqrt();
            let used = targets[train..].iter().map(|t| t[s]).sum::<f64>() / o.held_out as f64;
            json!({
                "shape": name,
                "mean_target_weight": (used * 1000.0).round() / 1000.0,
                "weight_rms": (w_rms * 1000.0).round() / 1000.0,
                "displacement_rms_mm": (w_rms * b_rms * 1000.0).round() / 1000.0,
            })
        })
        .collect();
    // Which side an ICT `_L` shape moves (x > 0 is the subject's left here).
    let side_of = |s: usize| -> f32 {
        let (mut wx, mut w) = (0.0, 0.0);
        for (v, b) in pairing.vertices.iter().zip(&pairing.basis[s]) {
            let l = b.length();
            wx += rest.positions[skin][*v as usize].x * l;
            w += l;
        }
        wx / w.max(1e-9)
    };
    let smile_l_x = side_of(12);
    let channels = coef
        .iter()
        .zip(ICT_SHAPES)
        .map(|((b, c), (_, name))| LinearChannel {
            name: name.to_string(),
            bias: *b as f32,
            coefficients: c.iter().map(|x| *x as f32).collect(),
        })
        .collect();
    let error = json!({
        "poses": o.poses,
        "held_out_poses": o.held_out,
        "seed": o.seed,
        "paired_vertices": nv,
        "mean_pair_distance_mm": (pairing.mean_pair_mm * 1000.0).round() / 1000.0,
        "landmark_alignment_rms_mm": (pairing.landmark_rms_mm * 1000.0).round() / 1000.0,
        "ict_scale": pairing.scale,
        "ict_mouthSmile_L_mean_x_mm": smile_l_x,
        "held_out_displacement_rms_mm": {
            "no_weights": rms(e0),
            "best_ict_weights": rms(eb),
            "fitted_map": rms(ef),
        },
        "per_shape": per_shape,
    });
    Ok(ArkitFit {
        fill,
        mean,
        scale,
        channels,
        error,
        pairing,
    })
}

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

fn standardise(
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

fn classifier(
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
