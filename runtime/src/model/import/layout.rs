//! Mesh layouts: how an imported OBJ splits into meshes (by ranges of its faces and vertices), with
//! landmarks, regions and the tongue given by vertex index (file format
//! `talkinghead-mesh-layout`, version 1; see `docs/model-format.md`).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::model::Material;

/// The file's `format` tag (version 1).
const FORMAT: &str = "talkinghead-mesh-layout";

/// One mesh of a layout: a name, a material and inclusive `[first, last]` ranges (0-based) of
/// OBJ faces and of OBJ vertices. The mesh holds the triangles of its faces, plus every
/// triangle whose three vertices lie in its vertex ranges, and the vertices they use (a vertex
/// that two meshes use is copied into both, and moves the same in both).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshRanges {
    /// Mesh name.
    pub name: String,
    /// Material.
    pub material: Material,
    /// Face (polygon) index ranges, in file order.
    pub faces: Vec<[u32; 2]>,
    /// Vertex index ranges.
    pub vertices: Vec<[u32; 2]>,
}

/// A parsed mesh layout. Vertex indices are 0-based indices into the neutral OBJ.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshLayout {
    /// Where it came from (for error messages).
    pub source: String,
    /// The meshes; vertices in none of them are left out, with their faces.
    pub meshes: Vec<MeshRanges>,
    /// Landmark name → vertex.
    pub landmarks: Vec<(String, u32)>,
    /// Region name → inclusive vertex ranges (all in one mesh).
    pub regions: Vec<(String, Vec<[u32; 2]>)>,
    /// The tongue's mesh name and root vertex, if the head has a separate tongue.
    pub tongue: Option<(String, u32)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    name: String,
    material: String,
    #[serde(default)]
    faces: Vec<[u32; 2]>,
    #[serde(default)]
    vertices: Vec<[u32; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TongueFile {
    mesh: String,
    root_vertex: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayoutFile {
    format: String,
    version: u32,
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    meshes: Vec<MeshFile>,
    #[serde(default)]
    landmarks: BTreeMap<String, u32>,
    #[serde(default)]
    regions: BTreeMap<String, Vec<[u32; 2]>>,
    #[serde(default)]
    tongue: Option<TongueFile>,
}

impl MeshLayout {
    /// Reads a layout file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::json_file::read_text(path)?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Parses layout JSON; `source` names it in errors. Ranges must be ordered and must not
    /// overlap between meshes.
    pub fn from_json(text: &str, source: &str) -> Result<Self> {
        let name = Path::new(source);
        let f: LayoutFile = crate::json_file::parse(name, text)?;
        crate::json_file::check_format(name, &f.format, f.version, FORMAT)?;
        let mut meshes = Vec::new();
        let mut faces: Vec<([u32; 2], usize)> = Vec::new();
        let mut verts: Vec<([u32; 2], usize)> = Vec::new();
        for (i, m) in f.meshes.into_iter().enumerate() {
            let material = Material::from_name(&m.material).ok_or_else(|| {
                Error::parse(
                    source,
                    format!(
                        "meshes[{i}] `{}`: unknown material `{}` (one of {})",
                        m.name,
                        m.material,
                        Material::ALL.map(|m| m.name()).join(", ")
                    ),
                )
            })?;
            if m.faces.is_empty() && m.vertices.is_empty() {
                return Err(Error::parse(
                    source,
                    format!(
                        "meshes[{i}] `{}`: needs `faces` or `vertices` ranges",
                        m.name
                    ),
                ));
            }
            for (kind, ranges, all) in [
                ("faces", &m.faces, &mut faces),
                ("vertices", &m.vertices, &mut verts),
            ] {
                for r in ranges {
                    if r[0] > r[1] {
                        return Err(Error::parse(
                            source,
                            format!("meshes[{i}] `{}`: {kind} range {r:?} is reversed", m.name),
                        ));
                    }
                    all.push((*r, i));
                }
            }
            meshes.push(MeshRanges {
                name: m.name,
                material,
                faces: m.faces,
                vertices: m.vertices,
            });
        }
        for (kind, all) in [("faces", &mut faces), ("vertices", &mut verts)] {
            all.sort();
            for w in all.windows(2) {
                if w[1].0[0] <= w[0].0[1] {
                    return Err(Error::parse(
                        source,
                        format!(
                            "{kind} range {:?} of mesh `{}` overlaps range {:?} of mesh `{}`",
                            w[1].0, meshes[w[1].1].name, w[0].0, meshes[w[0].1].name
                        ),
                    ));
                }
            }
        }
        Ok(MeshLayout {
            source: source.to_string(),
            meshes,
            landmarks: f.landmarks.into_iter().collect(),
            regions: f.regions.into_iter().collect(),
            tongue: f.tongue.map(|t| (t.mesh, t.root_vertex)),
        })
    }
}
