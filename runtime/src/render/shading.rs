//! Per-material shading constants and the uniform block the shader reads.

use glam::{Mat4, Vec3};

use super::view::{Bounds, Camera, CutSide, View};
use crate::model::Material;

/// How the cut-away view draws the back faces of a material seen through the cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CutStyle {
    /// A lining (the mouth cavity): its inside is shaded like a surface, two-sided.
    Lining,
    /// A shell (the skin): a flat section colour at the depth of the faces themselves, so that
    /// the parts inside the shell stay visible in front of it.
    Shell,
    /// A solid (tongue, teeth): a flat section colour moved onto the cutting plane, so that it
    /// hides what lies behind the section.
    Solid,
}

/// Shading constants of one material (see `shader.wgsl`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialShading {
    /// Diffuse wrap: 0 is Lambert, 0.5 lets light bleed past the terminator as skin does.
    pub wrap: f32,
    /// Specular strength.
    pub specular: f32,
    /// Blinn-Phong exponent.
    pub shininess: f32,
    /// Rim-light strength.
    pub rim: f32,
    /// Red tint of the wrapped light (a hint of subsurface scattering).
    pub subsurface: f32,
    /// Ambient factor (less inside the mouth).
    pub ambient: f32,
    /// Linear-RGB colour of a cut through the material in the cut-away view.
    pub cut_color: [f32; 3],
    /// What the cut-away view makes of the back faces it sees through the cut.
    pub cut: CutStyle,
    /// Whether the x-ray view draws it translucent.
    pub translucent: bool,
    /// Brightness factor in the x-ray view (darker linings make the tongue stand out).
    pub xray_brightness: f32,
}

impl MaterialShading {
    /// The built-in shading of `material`.
    pub fn of(material: Material) -> MaterialShading {
        let skin = MaterialShading {
            wrap: 0.4,
            specular: 0.10,
            shininess: 24.0,
            rim: 0.06,
            subsurface: 0.55,
            ambient: 1.0,
            cut_color: [0.86, 0.66, 0.56],
            cut: CutStyle::Shell,
            translucent: true,
            xray_brightness: 1.0,
        };
        // The opaque inner parts (teeth, tongue, eyes): no rim light or subsurface tint, a
        // solid section; `Other` is this base with full ambient.
        let solid = MaterialShading {
            wrap: 0.3,
            specular: 0.1,
            shininess: 20.0,
            rim: 0.0,
            subsurface: 0.0,
            ambient: 0.9,
            cut_color: [0.5, 0.5, 0.5],
            cut: CutStyle::Solid,
            translucent: false,
            xray_brightness: 1.0,
        };
        match material {
            Material::Skin => skin,
            Material::Lips => MaterialShading {
                specular: 0.22,
                shininess: 40.0,
                cut_color: [0.60, 0.16, 0.18],
                ..skin
            },
            Material::Teeth => MaterialShading {
                wrap: 0.25,
                specular: 0.35,
                shininess: 60.0,
                cut_color: [0.95, 0.93, 0.86],
                xray_brightness: 1.1,
                ..solid
            },
            Material::Gums => MaterialShading {
                specular: 0.25,
                shininess: 40.0,
                rim: 0.0,
                ambient: 0.8,
                cut_color: [0.66, 0.20, 0.26],
                cut: CutStyle::Solid,
                translucent: false,
                ..skin
            },
            Material::Tongue => MaterialShading {
                wrap: 0.45,
                specular: 0.30,
                shininess: 36.0,
                rim: 0.04,
                subsurface: 0.35,
                cut_color: [0.55, 0.07, 0.10],
                xray_brightness: 1.25,
                ..solid
            },
            Material::Eye => MaterialShading {
                wrap: 0.2,
                specular: 0.6,
                shininess: 120.0,
                cut_color: [0.9, 0.9, 0.88],
                ..solid
            },
            Material::Cavity => MaterialShading {
                wrap: 0.5,
                specular: 0.15,
                shininess: 30.0,
                rim: 0.0,
                subsurface: 0.2,
                ambient: 0.55,
                cut_color: [0.55, 0.18, 0.20],
                cut: CutStyle::Lining,
                translucent: false,
                xray_brightness: 0.45,
            },
            Material::Other => MaterialShading {
                ambient: 1.0,
                ..solid
            },
        }
    }
}

/// Index of `material` in the shader's material table.
pub(crate) fn material_index(material: Material) -> u32 {
    Material::ALL
        .iter()
        .position(|&m| m == material)
        .unwrap_or(Material::ALL.len() - 1) as u32
}

/// Byte size of the uniform block.
pub(crate) const GLOBALS_SIZE: usize = 64 + 8 * 16 + 8 * 48;

/// X-ray skin opacity where it faces the camera and at grazing angles.
const XRAY_ALPHA: (f32, f32) = (0.18, 0.75);

/// Packs the uniform block for `view` seen through `camera`; `cap` is the box the
/// cut-away's cap quad spans.
pub(crate) fn globals(
    view: View,
    cut: CutSide,
    view_proj: Mat4,
    eye: Vec3,
    camera: &Camera,
    cap: &Bounds,
) -> Vec<u8> {
    let back = camera.backward();
    let right = Vec3::Y.cross(back).normalize();
    let up = back.cross(right);
    // Lights fixed to the camera: key from above on the camera's left, fill from the right,
    // a back light behind the head for the silhouette.
    let key = (-0.75 * right + 0.6 * up + 0.6 * back).normalize();
    let fill = (0.8 * right + 0.05 * up + 0.6 * back).normalize();
    let rim = (0.3 * right + 0.5 * up - 0.8 * back).normalize();
    let mode = match view {
        View::Xray => 1.0,
        View::Cutaway => 2.0,
        _ => 0.0,
    };
    // Clip plane: discard the half between the camera and x = 0.
    let clip = match cut {
        CutSide::Right => [1.0, 0.0, 0.0, -0.01],
        CutSide::Left => [-1.0, 0.0, 0.0, -0.01],
    };
    let mut f: Vec<f32> = Vec::with_capacity(GLOBALS_SIZE / 4);
    f.extend_from_slice(&view_proj.to_cols_array());
    f.extend_from_slice(&[eye.x, eye.y, eye.z, 1.0]);
    f.extend_from_slice(&[key.x, key.y, key.z, 1.0]);
    f.extend_from_slice(&[fill.x, fill.y, fill.z, 0.2]);
    f.extend_from_slice(&[rim.x, rim.y, rim.z, 0.30]);
    f.extend_from_slice(&clip);
    f.extend_from_slice(&[mode, XRAY_ALPHA.0, XRAY_ALPHA.1, 0.12]);
    f.extend_from_slice(&cap.min.extend(0.0).to_array());
    f.extend_from_slice(&cap.max.extend(0.0).to_array());
    for m in Material::ALL {
        let s = MaterialShading::of(m);
        f.extend_from_slice(&[s.wrap, s.specular, s.shininess, s.rim]);
        let c = s.cut_color;
        let style = match s.cut {
            CutStyle::Lining => 0.0,
            CutStyle::Shell => 1.0,
            CutStyle::Solid => 2.0,
        };
        f.extend_from_slice(&[c[0], c[1], c[2], style]);
        f.extend_from_slice(&[
            s.subsurface,
            s.ambient,
            if s.translucent { 1.0 } else { 0.0 },
            s.xray_brightness,
        ]);
    }
    debug_assert_eq!(f.len() * 4, GLOBALS_SIZE);
    f.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// sRGB-encoded 8-bit channel to linear.
pub fn srgb_to_linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
