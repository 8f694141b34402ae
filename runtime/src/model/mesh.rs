//! Triangle meshes in millimetres, with a material, per-vertex albedo and optionally texture
//! coordinates and a textured [`Surface`].

use glam::Vec3;

use super::surface::Surface;
use serde::{Deserialize, Serialize};

/// What a mesh is made of; the renderer picks a shading model from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    /// Facial skin (translucent in the x-ray view).
    Skin,
    /// Lip vermilion and mucosa.
    Lips,
    /// Enamel.
    Teeth,
    /// Gingiva.
    Gums,
    /// Tongue.
    Tongue,
    /// Eyeballs (sclera, iris and pupil by vertex colour).
    Eye,
    /// Lining of the mouth cavity (palate, cheeks, floor, pharynx).
    Cavity,
    /// Anything else.
    Other,
}

impl Material {
    /// All materials, in a fixed order.
    pub const ALL: [Material; 8] = [
        Material::Skin,
        Material::Lips,
        Material::Teeth,
        Material::Gums,
        Material::Tongue,
        Material::Eye,
        Material::Cavity,
        Material::Other,
    ];

    /// The material's name as written in files (`skin`, `lips`, …).
    pub fn name(self) -> &'static str {
        match self {
            Material::Skin => "skin",
            Material::Lips => "lips",
            Material::Teeth => "teeth",
            Material::Gums => "gums",
            Material::Tongue => "tongue",
            Material::Eye => "eye",
            Material::Cavity => "cavity",
            Material::Other => "other",
        }
    }

    /// Parses a material name; `None` when unknown.
    pub fn from_name(name: &str) -> Option<Material> {
        Material::ALL.into_iter().find(|m| m.name() == name)
    }

    /// A default linear-RGB albedo for meshes without vertex colours.
    pub fn default_albedo(self) -> [f32; 3] {
        match self {
            Material::Skin => [0.80, 0.55, 0.45],
            Material::Lips => [0.70, 0.30, 0.30],
            Material::Teeth => [0.90, 0.88, 0.80],
            Material::Gums => [0.80, 0.35, 0.40],
            Material::Tongue => [0.80, 0.35, 0.38],
            Material::Eye => [0.90, 0.90, 0.88],
            Material::Cavity => [0.45, 0.12, 0.14],
            Material::Other => [0.6, 0.6, 0.6],
        }
    }
}

/// A triangle mesh in its rest pose.
///
/// Positions are millimetres in the head frame: x towards the subject's left, y up, z forward
/// (out of the face); the midsagittal plane is x = 0. Triangles are counter-clockwise seen from
/// outside, so the right-hand normal points out of the surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Name, unique within a model (`skin`, `tongue`, `upper_teeth`, …).
    pub name: String,
    /// Material.
    pub material: Material,
    /// Rest positions, millimetres.
    pub positions: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex linear-RGB albedo in [0, 1]; empty means the material's default colour.
    pub colors: Vec<[f32; 3]>,
    /// Per-vertex texture coordinates (glTF's convention: u right, v down from the image's
    /// top-left corner); empty for an untextured mesh.
    pub uvs: Vec<[f32; 2]>,
    /// Textures and alpha (imported avatars); `None` draws the material's shading alone.
    pub surface: Option<Surface>,
}

impl Mesh {
    /// The triangles' vertex indices as little-endian `u32` bytes (a glTF index buffer).
    pub(crate) fn index_bytes(&self) -> Vec<u8> {
        self.triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect()
    }

    /// A mesh without vertex colours.
    pub fn new(
        name: &str,
        material: Material,
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
    ) -> Self {
        Mesh {
            name: name.to_string(),
            material,
            positions,
            triangles,
            colors: Vec::new(),
            uvs: Vec::new(),
            surface: None,
        }
    }

    /// Whether the renderer draws it through its textured path (it has a [`Surface`] that
    /// samples a texture or uses alpha or emission, and texture coordinates).
    pub fn is_textured(&self) -> bool {
        self.surface.as_ref().is_some_and(Surface::is_textured)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Checks that triangle indices are in range, no triangle repeats a vertex, positions are
    /// finite, colours and texture coordinates (if any) cover every vertex and the textures
    /// are within their bounds.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len() as u64;
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("mesh `{}`: vertex {i} is not finite", self.name));
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            if tri.iter().any(|&v| v as u64 >= n) {
                return Err(format!(
                    "mesh `{}`: triangle {t} refers to vertex {:?} but the mesh has {n} vertices",
                    self.name, tri
                ));
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(format!(
                    "mesh `{}`: triangle {t} repeats a vertex {:?}",
                    self.name, tri
                ));
            }
        }
        // Optional per-vertex attributes: absent, or one per vertex.
        for (len, what) in [
            (self.colors.len(), "colours"),
            (self.uvs.len(), "texture coordinates"),
        ] {
            if len != 0 && len != self.positions.len() {
                return Err(format!(
                    "mesh `{}`: {len} {what} for {} vertices",
                    self.name,
                    self.positions.len()
                ));
            }
        }
        if let Some(i) = self
            .uvs
            .iter()
            .position(|t| !(t[0].is_finite() && t[1].is_finite()))
        {
            return Err(format!(
                "mesh `{}`: texture coordinate {i} is not finite",
                self.name
            ));
        }
        if let Some(s) = &self.surface {
            if (s.base_color.is_some() || s.emissive_texture.is_some()) && self.uvs.is_empty() {
                return Err(format!(
                    "mesh `{}`: a texture but no texture coordinates",
                    self.name
                ));
            }
            for t in s.textures() {
                t.validate()
                    .map_err(|e| format!("mesh `{}`: {e}", self.name))?;
            }
        }
        Ok(())
    }

    /// Albedo of vertex `v` (the vertex colour, or the material default).
    pub fn albedo(&self, v: usize) -> [f32; 3] {
        self.colors
            .get(v)
            .copied()
            .unwrap_or_else(|| self.material.default_albedo())
    }
}

/// Recomputes area-weighted vertex normals of `positions` for `triangles` into `normals`.
///
/// `normals` must have the length of `positions`; it is overwritten. Vertices in no triangle (or
/// only in degenerate ones) get `+z`. Allocates nothing.
pub fn compute_normals(positions: &[Vec3], triangles: &[[u32; 3]], normals: &mut [Vec3]) {
    normals.fill(Vec3::ZERO);
    for tri in triangles {
        let [a, b, c] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let (pa, pb, pc) = (positions[a], positions[b], positions[c]);
        // The cross product's length is twice the area: area weighting for free.
        let n = (pb - pa).cross(pc - pa);
        normals[a] += n;
        normals[b] += n;
        normals[c] += n;
    }
    for n in normals.iter_mut() {
        let len2 = n.length_squared();
        *n = if len2 > 0.0 {
            *n / len2.sqrt()
        } else {
            Vec3::Z
        };
    }
}
