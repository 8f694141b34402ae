//! What a mesh looks like beyond its material and vertex colours: textures (base colour,
//! emissive, normal), alpha, and the texture-coordinate transform, as glTF 2.0 describes them.
//!
//! Texture coordinates follow glTF: `(0, 0)` is the image's top-left corner, u to the right,
//! v down. Images are RGBA, 8 bits per channel, rows top to bottom; the base-colour and
//! emissive images are sRGB-encoded, the normal map is linear.

use std::sync::Arc;

/// The most texels one texture image may have (64 Mi, a 8192 × 8192 image): checked before a
/// decoder allocates, so that a file declaring an absurd size is an error, not an abort.
pub const MAX_TEXTURE_TEXELS: u64 = 8192 * 8192;
/// The longest side of a texture image, texels (the renderer's limit on most adapters).
pub const MAX_TEXTURE_SIDE: u32 = 8192;

/// A decoded texture image.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Where it came from (a file, or `file.glb images[2]`), for messages.
    pub source: String,
    /// Width, texels.
    pub width: u32,
    /// Height, texels.
    pub height: u32,
    /// RGBA, 8 bits per channel, `width * height * 4` bytes, rows top to bottom.
    pub rgba: Vec<u8>,
}

impl Texture {
    /// Checks the size against the bounds and the pixel buffer against the size.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!("texture {}: empty image", self.source));
        }
        if self.width > MAX_TEXTURE_SIDE || self.height > MAX_TEXTURE_SIDE {
            return Err(format!(
                "texture {}: {} × {} texels, a side may have at most {MAX_TEXTURE_SIDE}",
                self.source, self.width, self.height
            ));
        }
        if self.rgba.len() as u64 != self.width as u64 * self.height as u64 * 4 {
            return Err(format!(
                "texture {}: {} bytes for {} × {} RGBA texels",
                self.source,
                self.rgba.len(),
                self.width,
                self.height
            ));
        }
        Ok(())
    }
}

/// How the base colour's alpha is used (glTF `alphaMode`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha is ignored.
    #[default]
    Opaque,
    /// Fragments with alpha below the cutoff are discarded, the rest are opaque.
    Mask(f32),
    /// Alpha blending (drawn without writing depth, in the mesh's order).
    Blend,
}

/// A mesh's textures and alpha. The base-colour factor's RGB is folded into the mesh's vertex
/// colours (linear RGB); its alpha is [`Surface::alpha`].
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Base-colour image (sRGB), multiplied with the vertex colour.
    pub base_color: Option<Arc<Texture>>,
    /// Base-colour factor alpha, multiplied with the image's alpha.
    pub alpha: f32,
    /// How alpha is used.
    pub alpha_mode: AlphaMode,
    /// Emissive factor (linear RGB), multiplied with the emissive image (white without one).
    pub emissive: [f32; 3],
    /// Emissive image (sRGB).
    pub emissive_texture: Option<Arc<Texture>>,
    /// Tangent-space normal map (linear). Kept on import; the renderer does not sample it yet.
    pub normal_texture: Option<Arc<Texture>>,
    /// Affine map of texture coordinates (KHR_texture_transform of the base colour), rows of a
    /// 2 × 3 matrix: `uv' = [r0 · (u, v, 1), r1 · (u, v, 1)]`.
    pub uv_transform: [[f32; 3]; 2],
}

impl Default for Surface {
    fn default() -> Self {
        Surface {
            base_color: None,
            alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            emissive: [0.0; 3],
            emissive_texture: None,
            normal_texture: None,
            uv_transform: IDENTITY_UV,
        }
    }
}

/// The identity texture-coordinate transform.
pub const IDENTITY_UV: [[f32; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

impl Surface {
    /// Whether the renderer needs texture coordinates and its textured path for it.
    pub fn is_textured(&self) -> bool {
        self.base_color.is_some()
            || self.emissive_texture.is_some()
            || self.emissive != [0.0; 3]
            || self.alpha_mode != AlphaMode::Opaque
    }

    /// The textures it holds.
    pub fn textures(&self) -> impl Iterator<Item = &Arc<Texture>> {
        [
            &self.base_color,
            &self.emissive_texture,
            &self.normal_texture,
        ]
        .into_iter()
        .flatten()
    }

    /// KHR_texture_transform's matrix `T · R · S` as two rows (rotation in radians; `R` is
    /// the extension's GLSL `mat3(cos, sin, 0, -sin, cos, 0, 0, 0, 1)`, column-major).
    pub fn texture_transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> [[f32; 3]; 2] {
        let (s, c) = rotation.sin_cos();
        [
            [c * scale[0], -s * scale[1], offset[0]],
            [s * scale[0], c * scale[1], offset[1]],
        ]
    }
}
