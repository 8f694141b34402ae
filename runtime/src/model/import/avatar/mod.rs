//! Importing a user's avatar: a glTF 2.0 file (`.glb`, `.gltf`) or a VRM 0.x / 1.0 file
//! (`.vrm`, which is a GLB) whose morph targets have ARKit names, or VRM blend-shape groups /
//! expressions with such names, mapped onto our parameters by a [`BlendshapeMapping`].
//!
//! - Every triangle primitive of every mesh node of the default scene becomes one model mesh,
//!   in millimetres (`ImportOptions::scale` millimetres per glTF unit: 1000 for glTF's
//!   metres), node transforms applied. A skinned primitive is baked in its rest pose (the
//!   joints' world matrices times the inverse bind matrices, blended by `WEIGHTS_0`); the
//!   import keeps no joints (jaw motion comes from the jaw morphs). VRM 0.x avatars face −z;
//!   they are turned about y to face +z like ours.
//! - Morph targets are named by `mesh.extras.targetNames` (or the primitive's, as UniVRM
//!   writes them); VRM 0.x blend-shape groups and VRM 1.0 expressions add named shapes made of
//!   their weighted binds. A name the mapping asks for matches exactly, else ignoring case
//!   (`JawOpen` of "perfect sync" VRMs). Shapes the avatar lacks are reported, not fatal.
//! - Materials: the base-colour factor (into the vertex colours, with `COLOR_0`) and texture,
//!   the emissive factor (with `KHR_materials_emissive_strength`) and texture, the normal
//!   texture (kept, not rendered), `alphaMode` and `alphaCutoff`, `KHR_texture_transform` of
//!   the base colour. Images: PNG and JPEG, in buffer views, `data:` URIs or files beside a
//!   `.gltf`.
//! - The mouth (the landmarks the articulatory measures read) is found from the `jaw_open`
//!   field the mapping made: see [`find_mouth`].
//!
//! Everything a file declares is checked before it is used: the GLB container
//! (`model::file`'s reader, with byte offsets), the document (the `gltf` crate's validation),
//! every accessor against its buffer view and buffer ([`super::accessor`]), every index
//! against its vertex count, every image's size against the texture bounds.

mod buffers;
mod mouth;
mod part;
mod scene;
mod shapes;

use std::collections::HashMap;
use std::path::Path;

use glam::{Mat4, Vec3};
use serde_json::Value;

use super::split::split;
use super::{import_head, BlendshapeMapping, ImportOptions, ImportReport, Shape};
use crate::error::{Error, Result};
use crate::model::obj::ObjMesh;
use crate::model::surface::{AlphaMode, IDENTITY_UV};
use crate::model::{Mesh, Model};

pub(super) use buffers::load_buffers;
pub use mouth::find_mouth;
pub(super) use part::read_surface;
use part::{read_part, Part};
use scene::{skin_matrices, world_matrices};
use shapes::{named_shapes, ShapeDef};

/// The most elements (vertices, indices) one accessor may have: 64 Mi.
pub const MAX_ELEMENTS: usize = 1 << 26;
/// The most vertices an avatar may have over all its primitives: 16 Mi.
pub const MAX_VERTICES: usize = 1 << 24;

impl ImportOptions {
    /// Options for a glTF/VRM avatar: metres to millimetres.
    pub fn gltf() -> ImportOptions {
        ImportOptions {
            name: "imported avatar".to_string(),
            scale: 1000.0,
            ..ImportOptions::default()
        }
    }
}

/// Whether a file name is one [`import_gltf_file`] reads (`.glb`, `.gltf`, `.vrm`).
pub fn is_gltf_name(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "glb" | "gltf" | "vrm"))
}

/// Reads and imports a `.glb`, `.gltf` or `.vrm` file (external buffers and images of a
/// `.gltf` are read beside it).
pub fn import_gltf_file(
    path: &Path,
    mapping: &BlendshapeMapping,
    options: &ImportOptions,
) -> Result<(Model, ImportReport)> {
    let bytes = crate::limits::read_binary_file(path)?;
    import_gltf(
        &bytes,
        &path.display().to_string(),
        path.parent(),
        mapping,
        options,
    )
}

/// Imports glTF/VRM bytes. `source` names the file in errors; `dir` is where a `.gltf`'s
/// external buffers and images are (none for bytes from elsewhere: such references are an
/// error). All mapping terms are optional here: a shape the avatar lacks is reported.
pub fn import_gltf(
    bytes: &[u8],
    source: &str,
    dir: Option<&Path>,
    mapping: &BlendshapeMapping,
    options: &ImportOptions,
) -> Result<(Model, ImportReport)> {
    let err = |m: String| Error::parse(source, m);
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::Invalid(format!(
            "import scale {} must be a positive number",
            options.scale
        )));
    }
    let (json, bin) = split_container(bytes).map_err(err)?;
    let doc = gltf::Gltf::from_slice(json)
        .map_err(|e| err(format!("glTF document: {e}")))?
        .document;
    let buffers = buffers::load_buffers(&doc, bin, dir, source)?;
    let mut report = ImportReport::default();
    let root = scene_root(&doc, options.scale, &mut report);
    let parts = read_parts(&doc, root, &buffers, dir, source, &mut report)?;
    let shapes = named_shapes(&doc, &mut report);
    let (base, offsets) = flatten(&parts);
    let (mapping, built, used_names) =
        build_shapes(mapping, &shapes, &parts, &offsets, &base, source);
    let head_options = ImportOptions {
        scale: 1.0,
        layout: None,
        ..options.clone()
    };
    let (mut model, r) = import_head(&base, source, &built, &mapping, &head_options)?;
    report.meshes = r.meshes;
    report.obj_vertices = r.obj_vertices;
    report.shared = r.shared;
    report.shapes_used = r.shapes_used;
    report.skipped_optional = r.skipped_optional;
    report.fields = r.fields;
    report.undriven = r.undriven;
    report.two_sided_residual = r.two_sided_residual;
    report.expression_missing = r.expression_missing;
    report.shapes_unused = shapes
        .iter()
        .map(|(n, _)| n.clone())
        .filter(|n| !used_names.contains(n))
        .collect();
    apply_attributes(&mut model, &base, &parts, &offsets, source, &mut report)?;
    let (landmarks, note) = find_mouth(&model);
    report.notes.push(note);
    model.landmarks = landmarks;
    model.validate()?;
    Ok((model, report))
}

/// The JSON document and the BIN chunk of GLB bytes, or the bytes themselves when they are
/// glTF JSON.
fn split_container(bytes: &[u8]) -> std::result::Result<(&[u8], Option<&[u8]>), String> {
    if bytes.starts_with(b"glTF") {
        let (j, b) = crate::model::file::unpack_glb(bytes)?;
        Ok((j.as_bytes(), Some(b)))
    } else if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        Ok((bytes, None))
    } else {
        Err(format!(
            "not a glTF file: neither the GLB magic `glTF` nor JSON at byte 0 (first bytes {:02x?})",
            &bytes[..bytes.len().min(8)]
        ))
    }
}

/// The scene root's transform: `scale` millimetres per glTF unit, and a VRM 0.x avatar
/// turned about y to face +z (noted in the report, as a VRM 1.0 file is).
fn scene_root(doc: &gltf::Document, scale: f32, report: &mut ImportReport) -> Mat4 {
    let vrm0 = doc.extension_value("VRM").is_some();
    let vrm1 = doc.extension_value("VRMC_vrm").is_some();
    if vrm0 {
        report
            .notes
            .push("VRM 0.x: turned 180° about y to face +z".into());
    } else if vrm1 {
        report.notes.push("VRM 1.0".into());
    }
    let turn = if vrm0 {
        Mat4::from_rotation_y(std::f32::consts::PI)
    } else {
        Mat4::IDENTITY
    };
    Mat4::from_scale(Vec3::splat(scale)) * turn
}

/// Every triangle primitive of every mesh node reachable from the scene, as a [`Part`] (at
/// most [`MAX_VERTICES`] vertices in all); other primitive modes are noted and left out.
fn read_parts(
    doc: &gltf::Document,
    root: Mat4,
    buffers: &[Vec<u8>],
    dir: Option<&Path>,
    source: &str,
    report: &mut ImportReport,
) -> Result<Vec<Part>> {
    let err = |m: String| Error::parse(source, m);
    // World matrices of every node reachable from the scene.
    let world = world_matrices(doc, root).map_err(err)?;
    let mut images = HashMap::new();
    let mut parts = Vec::new();
    let mut total = 0usize;
    for node in doc.nodes() {
        let (Some(m), Some(w)) = (node.mesh(), world[node.index()]) else {
            continue;
        };
        let skin = match node.skin() {
            Some(s) => Some(skin_matrices(&s, &world, root, buffers).map_err(err)?),
            None => None,
        };
        for prim in m.primitives() {
            let place = format!(
                "meshes[{}].primitives[{}] (node {} `{}`)",
                m.index(),
                prim.index(),
                node.index(),
                node.name().unwrap_or("")
            );
            if prim.mode() != gltf::mesh::Mode::Triangles {
                report.notes.push(format!(
                    "{place}: mode {:?} left out (only triangles are imported)",
                    prim.mode()
                ));
                continue;
            }
            let part = read_part(
                &node,
                &m,
                &prim,
                w,
                skin.as_deref(),
                buffers,
                &mut images,
                dir,
                source,
                &place,
            )?;
            if part.triangles.is_empty() {
                continue;
            }
            total += part.positions.len();
            if total > MAX_VERTICES {
                return Err(err(format!(
                    "{place}: more than {MAX_VERTICES} vertices in all, the most an avatar may have"
                )));
            }
            if skin.is_some() {
                report
                    .notes
                    .push(format!("{place}: skinned, baked in its rest pose"));
            }
            parts.push(part);
        }
    }
    if parts.is_empty() {
        return Err(err("no triangle mesh in the default scene".into()));
    }
    Ok(parts)
}

/// The parts flattened into one vertex array with one group per part (as the OBJ import sees a
/// head; repeated names get `_2`, `_3`, ...), and each part's first vertex in it.
fn flatten(parts: &[Part]) -> (ObjMesh, Vec<usize>) {
    let total = parts.iter().map(|p| p.positions.len()).sum();
    let mut base = ObjMesh {
        positions: Vec::with_capacity(total),
        ..ObjMesh::default()
    };
    let mut offsets = Vec::with_capacity(parts.len());
    for (pi, p) in parts.iter().enumerate() {
        let off = base.positions.len() as u32;
        offsets.push(off as usize);
        base.positions.extend_from_slice(&p.positions);
        for t in &p.triangles {
            base.triangle_face.push(base.triangles.len() as u32);
            base.triangles.push(t.map(|v| v + off));
            base.triangle_group.push(pi as u32);
        }
        let mut name = p.name.clone();
        let mut k = 2;
        while base.groups.contains(&name) {
            name = format!("{}_{k}", p.name);
            k += 1;
        }
        base.groups.push(name);
    }
    (base, offsets)
}

/// The mapping with every term optional (the avatar's missing shapes are reported, not fatal)
/// and spelt as the avatar spells its shapes; the shapes it uses, built as whole-head meshes
/// (the weighted morph deltas through each vertex's rest transform); and their names.
fn build_shapes(
    mapping: &BlendshapeMapping,
    shapes: &[(String, ShapeDef)],
    parts: &[Part],
    offsets: &[usize],
    base: &ObjMesh,
    source: &str,
) -> (BlendshapeMapping, Vec<Shape>, Vec<String>) {
    let mut mapping = mapping.clone();
    for (_, terms) in &mut mapping.terms {
        for t in terms {
            t.optional = true;
        }
    }
    let resolve = |wanted: &str| -> Option<&(String, ShapeDef)> {
        shapes
            .iter()
            .find(|(n, _)| n == wanted)
            .or_else(|| shapes.iter().find(|(n, _)| n.eq_ignore_ascii_case(wanted)))
    };
    let mut built: Vec<Shape> = Vec::new();
    let mut used_names: Vec<String> = Vec::new();
    for (_, terms) in &mut mapping.terms {
        for t in terms.iter_mut() {
            for alt in t.shapes.iter_mut() {
                let Some((name, def)) = resolve(alt) else {
                    continue;
                };
                // The import matches by exact name: use the avatar's spelling.
                *alt = name.clone();
                if used_names.contains(name) {
                    continue;
                }
                used_names.push(name.clone());
                let mut positions = base.positions.clone();
                for (p, &off) in parts.iter().zip(offsets) {
                    for &(mesh, target, weight) in &def.binds {
                        if mesh != p.mesh {
                            continue;
                        }
                        let Some(d) = p.targets.get(target) else {
                            continue;
                        };
                        for (v, delta) in d.iter().enumerate() {
                            positions[off + v] += p.linear[v] * (*delta * weight);
                        }
                    }
                }
                built.push(Shape {
                    name: name.clone(),
                    source: format!("{source} shape `{name}`"),
                    mesh: ObjMesh {
                        positions,
                        ..ObjMesh::default()
                    },
                });
            }
        }
    }
    (mapping, built, used_names)
}

/// The parts' materials, colours, texture coordinates and surfaces onto the model's meshes,
/// in the split's vertex order (first use by a triangle); each textured mesh gets a line in
/// the report.
fn apply_attributes(
    model: &mut Model,
    base: &ObjMesh,
    parts: &[Part],
    offsets: &[usize],
    source: &str,
    report: &mut ImportReport,
) -> Result<()> {
    let sp = split(base, source, None)?;
    if sp.meshes.len() != model.meshes.len() || sp.meshes.len() != parts.len() {
        return Err(Error::Invalid(format!(
            "{source}: {} parts became {} meshes",
            parts.len(),
            model.meshes.len()
        )));
    }
    for (((mesh, (_, _, verts, _)), p), &off) in model
        .meshes
        .iter_mut()
        .zip(&sp.meshes)
        .zip(parts)
        .zip(offsets)
    {
        mesh.material = p.material;
        let local = |v: u32| v as usize - off;
        if !p.colors.is_empty() {
            mesh.colors = verts.iter().map(|&v| p.colors[local(v)]).collect();
        }
        if !p.uvs.is_empty() {
            mesh.uvs = verts.iter().map(|&v| p.uvs[local(v)]).collect();
        }
        mesh.surface = p.surface.clone();
        if let Some(line) = describe_surface(mesh) {
            report.textures.push(line);
        }
    }
    Ok(())
}

/// The report's line for a mesh's surface (its textures, alpha mode and texture transform);
/// `None` when it has nothing to tell.
fn describe_surface(mesh: &Mesh) -> Option<String> {
    let s = mesh.surface.as_ref()?;
    let mut what = Vec::new();
    if let Some(t) = &s.base_color {
        what.push(format!(
            "base colour {} ({} × {})",
            t.source, t.width, t.height
        ));
    }
    if let Some(t) = &s.emissive_texture {
        what.push(format!("emissive {}", t.source));
    }
    if let Some(t) = &s.normal_texture {
        what.push(format!("normal map {} (not rendered)", t.source));
    }
    match s.alpha_mode {
        AlphaMode::Opaque => {}
        AlphaMode::Mask(c) => what.push(format!("alpha mask < {c}")),
        AlphaMode::Blend => what.push("alpha blend".into()),
    }
    if s.uv_transform != IDENTITY_UV {
        what.push("texture transform".into());
    }
    (!what.is_empty()).then(|| format!("{}: {}", mesh.name, what.join(", ")))
}

/// Whether GLB or glTF JSON bytes are a talkinghead model file (`asset.extras.talkinghead`)
/// rather than a user's avatar.
pub fn is_talkinghead_file(bytes: &[u8]) -> bool {
    let json: &[u8] = if bytes.starts_with(b"glTF") {
        match crate::model::file::unpack_glb(bytes) {
            Ok((j, _)) => j.as_bytes(),
            Err(_) => return true, // let the model reader name the problem
        }
    } else {
        bytes
    };
    serde_json::from_slice::<Value>(json)
        .ok()
        .is_none_or(|v| v.pointer("/asset/extras/talkinghead").is_some())
}

/// Loads a model file: a talkinghead `.glb` (as `model export` and `model import` write
/// them), or any other glTF 2.0 / VRM avatar, imported through the shipped ARKit mapping
/// (its report returned).
pub fn load_model_file(path: &Path) -> Result<(Model, Option<ImportReport>)> {
    let bytes = crate::limits::read_binary_file(path)?;
    if is_talkinghead_file(&bytes)
        && !path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("vrm"))
    {
        let source = path.display().to_string();
        let mut model = crate::model::file::from_glb(&bytes, &source)?;
        super::surfaces::read_surfaces(&mut model, &bytes, &source)?;
        return Ok((model, None));
    }
    let (model, report) = import_gltf(
        &bytes,
        &path.display().to_string(),
        path.parent(),
        &BlendshapeMapping::arkit(),
        &ImportOptions::gltf(),
    )?;
    Ok((model, Some(report)))
}
