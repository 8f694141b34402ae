//! Textures of an OBJ import: the MTL library's `map_Kd` images on the meshes whose faces use
//! them (`usemtl`), with the OBJ's texture coordinates.
//!
//! A mesh whose faces use several textured materials (ICT FaceKit's eyes: sclera and iris of
//! each eye) becomes one mesh per material: the first keeps the mesh's place and name, the
//! others are appended as `NAME.MATERIAL`. Texture coordinates are per face corner in an OBJ
//! and per vertex here, so a vertex used with several `vt` is duplicated (same position, same
//! displacements); landmarks and regions keep the first copy. Meshes without a textured
//! material are left exactly as the plain import made them.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use glam::Vec3;

use super::image::decode_image;
use super::split::split;
use super::{ImportReport, MeshLayout};
use crate::error::{Error, Result};
use crate::model::obj::{ObjMesh, NO_TEX};
use crate::model::surface::{Surface, Texture};
use crate::model::{DisplacementField, Mesh, Model, VertexRef};

/// One material of an MTL file: its name and its `map_Kd` file (as written).
#[derive(Debug, Clone, PartialEq)]
pub struct MtlMaterial {
    /// `newmtl` name.
    pub name: String,
    /// The diffuse texture file (`map_Kd`, options dropped), relative to the MTL file.
    pub map_kd: Option<String>,
}

/// Parses MTL text (`newmtl`, `map_Kd`; other statements are ignored). `name` names the file
/// in errors.
pub fn parse_mtl(text: &str, name: &str) -> Result<Vec<MtlMaterial>> {
    let mut out: Vec<MtlMaterial> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut it = line.split_whitespace();
        match it.next() {
            Some("newmtl") => out.push(MtlMaterial {
                name: it.collect::<Vec<_>>().join(" "),
                map_kd: None,
            }),
            Some(tag) if tag.eq_ignore_ascii_case("map_Kd") => {
                let m = out.last_mut().ok_or_else(|| {
                    Error::parse(name, format!("line {}: map_Kd before any newmtl", ln + 1))
                })?;
                // Options (`-s 1 1 1`, `-bm 0.5`, …) come first; the file name is last.
                let file = it.last().ok_or_else(|| {
                    Error::parse(name, format!("line {}: map_Kd without a file", ln + 1))
                })?;
                m.map_kd = Some(file.to_string());
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Puts the textures of the MTL file `mtl` onto the meshes of `model`, imported from `base`
/// (read from `source`) with `layout`. A texture file that is missing is reported, not fatal;
/// one that is there but cannot be decoded is an error naming it.
pub(super) fn apply_materials(
    model: &mut Model,
    base: &ObjMesh,
    source: &str,
    layout: Option<&MeshLayout>,
    mtl: &Path,
    report: &mut ImportReport,
) -> Result<()> {
    let bytes = crate::limits::read_text_file(mtl)?;
    let text = String::from_utf8_lossy(&bytes);
    let lib = parse_mtl(&text, &mtl.display().to_string())?;
    let dir = mtl.parent().unwrap_or(Path::new("."));
    // Decoded textures by OBJ material index.
    let mut textures: HashMap<u32, Arc<Texture>> = HashMap::new();
    for (mi, mname) in base.materials.iter().enumerate() {
        let Some(file) = lib
            .iter()
            .find(|m| m.name == *mname)
            .and_then(|m| m.map_kd.as_ref())
        else {
            continue;
        };
        let path = dir.join(file);
        if !path.is_file() {
            report.notes.push(format!(
                "material `{mname}`: texture {} is missing; left untextured",
                path.display()
            ));
            continue;
        }
        let data = crate::limits::read_binary_file(&path)?;
        let t = decode_image(&data, &path.display().to_string())
            .map_err(|e| Error::parse(mtl, format!("material `{mname}`: {e}")))?;
        textures.insert(mi as u32, Arc::new(t));
    }
    if textures.is_empty() {
        return Ok(());
    }
    if base.triangle_tex.len() != base.triangles.len() {
        report.notes.push(format!(
            "{source} has no texture coordinates (`vt`): its textures are left out"
        ));
        return Ok(());
    }
    let sp = split(base, source, layout)?;
    for mi in 0..sp.sources.len().min(model.meshes.len()) {
        // Classes: the textured materials of this mesh's triangles, in order of first use.
        let srcs = &sp.sources[mi];
        let mut classes: Vec<u32> = Vec::new();
        for &t in srcs {
            let m = base.triangle_material[t as usize];
            if textures.contains_key(&m) && !classes.contains(&m) {
                classes.push(m);
            }
        }
        if classes.is_empty() {
            continue;
        }
        split_mesh(model, mi, base, srcs, &classes, &textures, report);
    }
    report.meshes = model
        .meshes
        .iter()
        .map(|m| (m.name.clone(), m.positions.len(), m.triangles.len()))
        .collect();
    model.validate()
}

/// Remakes mesh `mi` as one mesh per class (triangles of other materials go with the first),
/// unwelded at texture seams, and remaps every reference to it.
fn split_mesh(
    model: &mut Model,
    mi: usize,
    base: &ObjMesh,
    srcs: &[u32],
    classes: &[u32],
    textures: &HashMap<u32, Arc<Texture>>,
    report: &mut ImportReport,
) {
    let old = model.meshes[mi].clone();
    let seams = Seams::new(&old, base, srcs, classes);
    let k = classes.len();
    // Mesh index of each class: the first keeps `mi`, the others are appended.
    let mut index = vec![mi];
    for _ in 1..k {
        index.push(model.meshes.len() + index.len() - 1);
    }
    let new_meshes = seams.meshes(&old, base, classes, textures, report);
    let dups: usize = seams.copies.iter().map(|c| c.len().saturating_sub(1)).sum();
    if dups > 0 {
        report.notes.push(format!(
            "mesh `{}`: {dups} vertices copied at texture seams{}",
            old.name,
            if k > 1 {
                format!(", split into {k} meshes by material")
            } else {
                String::new()
            }
        ));
    }
    seams.split_fields(model, mi, &index);
    seams.remap_places(model, mi, &index);
    let mut it = new_meshes.into_iter();
    if let Some(first) = it.next() {
        model.meshes[mi] = first;
    }
    model.meshes.extend(it);
}

/// A mesh's vertices split by material class and texture coordinate: per class its new
/// vertices (old vertex, UV) and triangles, and per old vertex its copies (class, new index;
/// the first is where its landmarks go).
struct Seams {
    verts: Vec<Vec<(u32, [f32; 2])>>,
    tris: Vec<Vec<[u32; 3]>>,
    copies: Vec<Vec<(usize, u32)>>,
}

impl Seams {
    /// Splits `old` (whose triangle `i` is OBJ triangle `srcs[i]` of `base`) by the material
    /// classes of its triangles; a vertex in no triangle stays, in the first class.
    fn new(old: &Mesh, base: &ObjMesh, srcs: &[u32], classes: &[u32]) -> Seams {
        let class_of = |t: u32| {
            let m = base.triangle_material[t as usize];
            classes.iter().position(|&c| c == m).unwrap_or(0)
        };
        // New vertices per class: (old vertex, vt) → index; and, per old vertex, its copies.
        let k = classes.len();
        let mut keys: Vec<HashMap<(u32, u32), u32>> = vec![HashMap::new(); k];
        let mut verts: Vec<Vec<(u32, [f32; 2])>> = vec![Vec::new(); k];
        let mut tris: Vec<Vec<[u32; 3]>> = vec![Vec::new(); k];
        let mut copies: Vec<Vec<(usize, u32)>> = vec![Vec::new(); old.positions.len()];
        for (tri, &t) in old.triangles.iter().zip(srcs) {
            let c = class_of(t);
            let vt = base.triangle_tex[t as usize];
            let mut out = [0u32; 3];
            for corner in 0..3 {
                let v = tri[corner];
                let tc = vt[corner];
                let next = verts[c].len() as u32;
                let idx = *keys[c].entry((v, tc)).or_insert_with(|| {
                    let uv = base
                        .tex_coords
                        .get(tc as usize)
                        .filter(|_| tc != NO_TEX)
                        .map_or([0.0, 0.0], |t| [t[0], 1.0 - t[1]]);
                    verts[c].push((v, uv));
                    copies[v as usize].push((c, next));
                    next
                });
                out[corner] = idx;
            }
            tris[c].push(out);
        }
        // Vertices in no triangle stay, in the first class.
        for v in 0..old.positions.len() as u32 {
            if copies[v as usize].is_empty() {
                let next = verts[0].len() as u32;
                verts[0].push((v, [0.0, 0.0]));
                copies[v as usize].push((0, next));
            }
        }
        Seams {
            verts,
            tris,
            copies,
        }
    }

    /// One textured mesh per class (the first keeps the name), each with a line in the
    /// report.
    fn meshes(
        &self,
        old: &Mesh,
        base: &ObjMesh,
        classes: &[u32],
        textures: &HashMap<u32, Arc<Texture>>,
        report: &mut ImportReport,
    ) -> Vec<Mesh> {
        let mut new_meshes = Vec::new();
        for c in 0..classes.len() {
            let verts = &self.verts[c];
            let positions: Vec<Vec3> = verts
                .iter()
                .map(|(v, _)| old.positions[*v as usize])
                .collect();
            let name = if c == 0 {
                old.name.clone()
            } else {
                format!("{}.{}", old.name, base.materials[classes[c] as usize])
            };
            let mut m = Mesh::new(&name, old.material, positions, self.tris[c].clone());
            m.uvs = verts.iter().map(|(_, uv)| *uv).collect();
            m.colors = if old.colors.is_empty() {
                vec![[1.0; 3]; m.positions.len()]
            } else {
                verts.iter().map(|(v, _)| old.colors[*v as usize]).collect()
            };
            let t = &textures[&classes[c]];
            report.textures.push(format!(
                "{name}: base colour {} ({} × {}), material `{}`",
                t.source, t.width, t.height, base.materials[classes[c] as usize]
            ));
            m.surface = Some(Surface {
                base_color: Some(t.clone()),
                ..Surface::default()
            });
            new_meshes.push(m);
        }
        new_meshes
    }

    /// The displacement fields of mesh `mi`: one per class mesh (`index`), every copy moving
    /// like its vertex.
    fn split_fields(&self, model: &mut Model, mi: usize, index: &[usize]) {
        let mut fields = Vec::new();
        for f in model.displacements.drain(..) {
            if f.mesh != mi {
                fields.push(f);
                continue;
            }
            let delta: HashMap<u32, Vec3> = f
                .vertices
                .iter()
                .copied()
                .zip(f.deltas.iter().copied())
                .collect();
            for (c, verts) in self.verts.iter().enumerate() {
                let mut moved: Vec<(u32, Vec3)> = verts
                    .iter()
                    .enumerate()
                    .filter_map(|(i, (v, _))| delta.get(v).map(|d| (i as u32, *d)))
                    .collect();
                if moved.is_empty() {
                    continue;
                }
                moved.sort_by_key(|m| m.0);
                fields.push(DisplacementField {
                    name: f.name.clone(),
                    param: f.param,
                    mesh: index[c],
                    vertices: moved.iter().map(|m| m.0).collect(),
                    deltas: moved.iter().map(|m| m.1).collect(),
                });
            }
        }
        model.displacements = fields;
    }

    /// The landmarks and the tongue root of mesh `mi` onto their vertices' first copies; each
    /// region onto the class mesh holding most of its vertices.
    fn remap_places(&self, model: &mut Model, mi: usize, index: &[usize]) {
        let k = self.verts.len();
        let copies = &self.copies;
        let remap = |r: VertexRef| -> VertexRef {
            if r.mesh != mi {
                return r;
            }
            let (c, v) = copies[r.vertex as usize][0];
            VertexRef {
                mesh: index[c],
                vertex: v,
            }
        };
        for l in &mut model.landmarks {
            l.at = remap(l.at);
        }
        for r in model.regions.iter_mut().filter(|r| r.mesh == mi) {
            // The class holding most of the region's vertices keeps it.
            let mut count = vec![0usize; k];
            for &v in &r.vertices {
                count[copies[v as usize][0].0] += 1;
            }
            let best = (0..k).max_by_key(|&c| count[c]).unwrap_or(0);
            let mut vs: Vec<u32> = r
                .vertices
                .iter()
                .flat_map(|&v| {
                    copies[v as usize]
                        .iter()
                        .filter(|x| x.0 == best)
                        .map(|x| x.1)
                })
                .collect();
            vs.sort_unstable();
            vs.dedup();
            r.mesh = index[best];
            r.vertices = vs;
        }
        if let Some(t) = &mut model.tongue {
            if t.mesh == mi {
                let r = remap(VertexRef {
                    mesh: mi,
                    vertex: t.root_vertex,
                });
                t.mesh = r.mesh;
                t.root_vertex = r.vertex;
            }
        }
    }
}
