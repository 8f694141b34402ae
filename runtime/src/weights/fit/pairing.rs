//! The ICT FaceKit head aligned to the default head (a similarity of seven landmarks) and
//! its mouth-region skin vertices paired with the default head's.

use std::path::Path;

use glam::Vec3;
use nalgebra::Matrix3;

use super::FitOptions;
use crate::error::{Error, Result};
use crate::model::import::MeshLayout;
use crate::model::obj::read_obj;
use crate::model::Model;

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
    let layout_file = MeshLayout::read(layout)?;
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for name in ALIGN_LANDMARKS {
        let i = layout_file
            .landmarks
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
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
