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

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use base64::Engine as _;
use glam::{Mat3, Mat4, Vec3};
use serde_json::Value;

use super::accessor::{read_floats, read_uints};
use super::image::decode_image;
use super::split::split;
use super::{import_head, BlendshapeMapping, ImportOptions, ImportReport, Shape};
use crate::error::{Error, Result};
use crate::model::obj::ObjMesh;
use crate::model::surface::{AlphaMode, Surface, Texture, IDENTITY_UV};
use crate::model::{Landmark, Material, Model, VertexRef};

/// The most elements (vertices, indices) one accessor may have: 64 Mi.
pub const MAX_ELEMENTS: usize = 1 << 26;
/// The most vertices an avatar may have over all its primitives: 16 Mi.
pub const MAX_VERTICES: usize = 1 << 24;
/// The deepest node hierarchy followed (deeper, or a cycle, is an error).
const MAX_DEPTH: usize = 256;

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

/// One instance of a primitive in the scene, flattened.
struct Part {
    name: String,
    mesh: usize,
    material: Material,
    positions: Vec<Vec3>,
    /// The linear part of each vertex's rest transform (for the morph deltas).
    linear: Vec<Mat3>,
    triangles: Vec<[u32; 3]>,
    uvs: Vec<[f32; 2]>,
    colors: Vec<[f32; 3]>,
    surface: Option<Surface>,
    /// Morph target deltas (glTF units, before the vertex transform), by target index.
    targets: Vec<Vec<Vec3>>,
}

/// A morph target of a mesh with a weight: (mesh, target, weight).
type Bind = (usize, usize, f32);

/// A named shape: weighted morph targets of meshes.
#[derive(Debug, Clone, Default)]
struct ShapeDef {
    binds: Vec<Bind>,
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
    let (json, bin): (&[u8], Option<&[u8]>) = if bytes.starts_with(b"glTF") {
        let (j, b) = crate::model::file::unpack_glb(bytes).map_err(err)?;
        (j.as_bytes(), Some(b))
    } else if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        (bytes, None)
    } else {
        return Err(err(format!(
            "not a glTF file: neither the GLB magic `glTF` nor JSON at byte 0 (first bytes {:02x?})",
            &bytes[..bytes.len().min(8)]
        )));
    };
    let doc = gltf::Gltf::from_slice(json)
        .map_err(|e| err(format!("glTF document: {e}")))?
        .document;
    let buffers = load_buffers(&doc, bin, dir, source)?;
    let mut report = ImportReport::default();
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
    let root = Mat4::from_scale(Vec3::splat(options.scale)) * turn;

    // World matrices of every node reachable from the scene.
    let world = world_matrices(&doc, root).map_err(err)?;
    let mut images: HashMap<usize, Arc<Texture>> = HashMap::new();
    let mut parts = Vec::new();
    let mut total = 0usize;
    for node in doc.nodes() {
        let (Some(m), Some(w)) = (node.mesh(), world[node.index()]) else {
            continue;
        };
        let skin = match node.skin() {
            Some(s) => Some(skin_matrices(&s, &world, root, &buffers).map_err(err)?),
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
                &doc,
                &node,
                &m,
                &prim,
                w,
                skin.as_deref(),
                &buffers,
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

    // Named shapes: morph targets by name, then VRM groups / expressions.
    let mut shapes: Vec<(String, ShapeDef)> = Vec::new();
    let mut add =
        |name: &str, bind: (usize, usize, f32)| match shapes.iter_mut().find(|(n, _)| n == name) {
            Some((_, d)) => {
                if !d.binds.iter().any(|b| b.0 == bind.0 && b.1 == bind.1) {
                    d.binds.push(bind)
                }
            }
            None => shapes.push((name.to_string(), ShapeDef { binds: vec![bind] })),
        };
    for m in doc.meshes() {
        let names = target_names(&m);
        for (k, n) in names.iter().enumerate() {
            add(n, (m.index(), k, 1.0));
        }
    }
    let mut vrm_groups = 0;
    for (name, binds) in vrm_shapes(&doc) {
        vrm_groups += 1;
        for b in binds {
            add(&name, b);
        }
    }
    if vrm_groups > 0 {
        report.notes.push(format!(
            "{vrm_groups} VRM blend-shape groups / expressions read as named shapes"
        ));
    }

    // Flatten into one vertex array with one group per part, as the OBJ import sees a head.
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

    // Every term optional: the avatar's missing shapes are reported, not fatal.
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
                for (p, &off) in parts.iter().zip(&offsets) {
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

    // Per-vertex attributes in the split's vertex order (first use by a triangle).
    let sp = split(&base, source, None)?;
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
        .zip(&parts)
        .zip(&offsets)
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
        if let Some(s) = &mesh.surface {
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
            if !what.is_empty() {
                report
                    .textures
                    .push(format!("{}: {}", mesh.name, what.join(", ")));
            }
        }
    }
    let (landmarks, note) = find_mouth(&model);
    report.notes.push(note);
    model.landmarks = landmarks;
    model.validate()?;
    Ok((model, report))
}

/// Buffer data by index: the GLB's BIN chunk, `data:` URIs, or files beside the `.gltf`.
pub(super) fn load_buffers(
    doc: &gltf::Document,
    bin: Option<&[u8]>,
    dir: Option<&Path>,
    source: &str,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for b in doc.buffers() {
        let place = format!("buffers[{}]", b.index());
        let data = match b.source() {
            gltf::buffer::Source::Bin => bin
                .ok_or_else(|| {
                    Error::parse(
                        source,
                        format!("{place}: refers to the GLB's BIN chunk, which the file lacks"),
                    )
                })?
                .to_vec(),
            gltf::buffer::Source::Uri(uri) => read_uri(uri, dir, source, &place)?,
        };
        if data.len() < b.length() {
            return Err(Error::parse(
                source,
                format!(
                    "{place}: declares {} bytes but holds {} (truncated)",
                    b.length(),
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

/// The bytes of a `data:` URI or of a file relative to `dir`.
fn read_uri(uri: &str, dir: Option<&Path>, source: &str, place: &str) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest.split_once(";base64,").ok_or_else(|| {
            Error::parse(source, format!("{place}: a data: URI that is not base64"))
        })?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| Error::parse(source, format!("{place}: data: URI: {e}")));
    }
    if uri.contains("://") {
        return Err(Error::parse(
            source,
            format!("{place}: URI `{uri}` is not a file beside the glTF (no network access)"),
        ));
    }
    let dir = dir.ok_or_else(|| {
        Error::parse(
            source,
            format!("{place}: refers to the file `{uri}` but the glTF was not read from a folder"),
        )
    })?;
    let name = percent_decode(uri);
    crate::limits::read_binary_file(&dir.join(name))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// World matrices (millimetres, after `root`) of the nodes of the default scene (or of the
/// first scene, or of every root node without scenes); `None` for nodes outside it.
fn world_matrices(
    doc: &gltf::Document,
    root: Mat4,
) -> std::result::Result<Vec<Option<Mat4>>, String> {
    let n = doc.nodes().count();
    let mut world: Vec<Option<Mat4>> = vec![None; n];
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let mut child = vec![false; n];
            for node in doc.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            doc.nodes().filter(|x| !child[x.index()]).collect()
        }
    };
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        roots.into_iter().map(|r| (r, root, 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(format!(
                "nodes[{}]: the node hierarchy is deeper than {MAX_DEPTH} (or has a cycle)",
                node.index()
            ));
        }
        if world[node.index()].is_some() {
            return Err(format!(
                "nodes[{}]: reached twice (a node has two parents, or the hierarchy has a cycle)",
                node.index()
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let w = parent * local;
        if !w.is_finite() {
            return Err(format!(
                "nodes[{}]: its transform is not finite",
                node.index()
            ));
        }
        world[node.index()] = Some(w);
        for c in node.children() {
            stack.push((c, w, depth + 1));
        }
    }
    Ok(world)
}

/// The skinning matrices of `skin` at rest: joint world matrix times inverse bind matrix.
fn skin_matrices(
    skin: &gltf::Skin,
    world: &[Option<Mat4>],
    root: Mat4,
    buffers: &[Vec<u8>],
) -> std::result::Result<Vec<Mat4>, String> {
    let place = format!("skins[{}]", skin.index());
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let ibm = match skin.inverse_bind_matrices() {
        Some(a) => {
            let m = read_floats(&a, 16, buffers, &format!("{place}.inverseBindMatrices"))?;
            if m.len() / 16 < joints.len() {
                return Err(format!(
                    "{place}: {} inverse bind matrices for {} joints",
                    m.len() / 16,
                    joints.len()
                ));
            }
            m.chunks_exact(16).map(Mat4::from_cols_slice).collect()
        }
        None => vec![Mat4::IDENTITY; joints.len()],
    };
    joints
        .iter()
        .zip(ibm)
        .map(|(&j, b)| {
            // A joint outside the scene stays where the scene root puts it.
            let w = world[j].unwrap_or(root);
            Ok(w * b)
        })
        .collect()
}

/// Morph target names of a mesh: `mesh.extras.targetNames`, else the first primitive's.
fn target_names(m: &gltf::Mesh) -> Vec<String> {
    let from = |e: &gltf::json::Extras| -> Option<Vec<String>> {
        let raw = e.as_ref()?;
        let v: Value = serde_json::from_str(raw.get()).ok()?;
        let names = v.get("targetNames")?.as_array()?;
        Some(
            names
                .iter()
                .map(|n| n.as_str().unwrap_or("").to_string())
                .collect(),
        )
    };
    from(m.extras())
        .or_else(|| m.primitives().next().and_then(|p| from(p.extras())))
        .unwrap_or_default()
}

/// VRM 0.x blend-shape groups and VRM 1.0 expressions: name and binds (mesh, target,
/// weight 0..1).
fn vrm_shapes(doc: &gltf::Document) -> Vec<(String, Vec<Bind>)> {
    let mut out = Vec::new();
    let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    if let Some(groups) = doc
        .extension_value("VRM")
        .and_then(|v| v.pointer("/blendShapeMaster/blendShapeGroups"))
        .and_then(Value::as_array)
    {
        for g in groups {
            let binds: Vec<Bind> = g
                .get("binds")
                .and_then(Value::as_array)
                .map(|b| {
                    b.iter()
                        .filter_map(|b| {
                            Some((
                                num(b, "mesh")? as usize,
                                num(b, "index")? as usize,
                                (num(b, "weight").unwrap_or(100.0) / 100.0) as f32,
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default();
            for key in ["name", "presetName"] {
                if let Some(n) = g.get(key).and_then(Value::as_str) {
                    if !n.is_empty() && n != "unknown" {
                        out.push((n.to_string(), binds.clone()));
                    }
                }
            }
        }
    }
    if let Some(ex) = doc
        .extension_value("VRMC_vrm")
        .and_then(|v| v.get("expressions"))
    {
        let node_mesh: Vec<Option<usize>> =
            doc.nodes().map(|n| n.mesh().map(|m| m.index())).collect();
        for kind in ["preset", "custom"] {
            let Some(map) = ex.get(kind).and_then(Value::as_object) else {
                continue;
            };
            for (name, e) in map {
                let binds = e
                    .get("morphTargetBinds")
                    .and_then(Value::as_array)
                    .map(|b| {
                        b.iter()
                            .filter_map(|b| {
                                let node = num(b, "node")? as usize;
                                Some((
                                    (*node_mesh.get(node)?)?,
                                    num(b, "index")? as usize,
                                    num(b, "weight").unwrap_or(1.0) as f32,
                                ))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                out.push((name.clone(), binds));
            }
        }
    }
    out
}

fn guess_material(names: &[&str]) -> Material {
    let n = names.join(" ").to_ascii_lowercase();
    let has = |k: &str| n.contains(k);
    if has("teeth") || has("tooth") {
        Material::Teeth
    } else if has("tongue") {
        Material::Tongue
    } else if has("gum") {
        Material::Gums
    } else if has("lash") || has("brow") || has("hair") || has("cloth") || has("highlight") {
        Material::Other
    } else if has("lid") {
        // Eyelids are skin (checked before "eye").
        Material::Skin
    } else if has("eye") || has("iris") || has("pupil") || has("cornea") {
        Material::Eye
    } else if has("lip") {
        Material::Lips
    } else if has("mouth") || has("cavity") {
        Material::Cavity
    } else {
        Material::Skin
    }
}

#[allow(clippy::too_many_arguments)]
fn read_part(
    doc: &gltf::Document,
    node: &gltf::Node,
    m: &gltf::Mesh,
    prim: &gltf::Primitive,
    world: Mat4,
    skin: Option<&[Mat4]>,
    buffers: &[Vec<u8>],
    images: &mut HashMap<usize, Arc<Texture>>,
    dir: Option<&Path>,
    source: &str,
    place: &str,
) -> Result<Part> {
    let err = |m: String| Error::parse(source, m);
    let pos_acc = prim
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| err(format!("{place}: no POSITION attribute")))?;
    if pos_acc.count() > MAX_ELEMENTS {
        return Err(err(format!(
            "{place}: POSITION has {} elements, more than {MAX_ELEMENTS}",
            pos_acc.count()
        )));
    }
    let raw = read_floats(&pos_acc, 3, buffers, &format!("{place} POSITION")).map_err(err)?;
    let n = raw.len() / 3;
    // Per-vertex rest transform: the node's, or the blended skinning matrices.
    let matrices: Vec<Mat4> = match (
        skin,
        prim.get(&gltf::Semantic::Joints(0)),
        prim.get(&gltf::Semantic::Weights(0)),
    ) {
        (Some(joints), Some(ja), Some(wa)) => {
            let j = read_uints(&ja, 4, buffers, &format!("{place} JOINTS_0")).map_err(err)?;
            let w = read_floats(&wa, 4, buffers, &format!("{place} WEIGHTS_0")).map_err(err)?;
            if j.len() != n * 4 || w.len() != n * 4 {
                return Err(err(format!(
                    "{place}: JOINTS_0/WEIGHTS_0 have {}/{} elements for {n} vertices",
                    j.len() / 4,
                    w.len() / 4
                )));
            }
            (0..n)
                .map(|v| {
                    let mut sum = Mat4::ZERO;
                    let mut total = 0.0;
                    for k in 0..4 {
                        let wt = w[v * 4 + k];
                        if wt == 0.0 {
                            continue;
                        }
                        let joint = j[v * 4 + k] as usize;
                        let jm = joints.get(joint).ok_or_else(|| {
                            err(format!(
                                "{place} JOINTS_0: vertex {v} names joint {joint}, the skin has {}",
                                joints.len()
                            ))
                        })?;
                        sum += *jm * wt;
                        total += wt;
                    }
                    Ok(if total > 0.0 {
                        sum * (1.0 / total)
                    } else {
                        world
                    })
                })
                .collect::<Result<_>>()?
        }
        _ => vec![world; 1],
    };
    let mat = |v: usize| matrices[v.min(matrices.len() - 1)];
    let positions: Vec<Vec3> = (0..n)
        .map(|v| mat(v).transform_point3(Vec3::new(raw[3 * v], raw[3 * v + 1], raw[3 * v + 2])))
        .collect();
    if let Some(v) = positions.iter().position(|p| !p.is_finite()) {
        return Err(err(format!("{place} POSITION: vertex {v} is not finite")));
    }
    let linear: Vec<Mat3> = (0..n).map(|v| Mat3::from_mat4(mat(v))).collect();
    // A mirroring transform flips the winding.
    let flip = Mat3::from_mat4(world).determinant() < 0.0;
    let indices: Vec<u32> = match prim.indices() {
        Some(a) => read_uints(&a, 1, buffers, &format!("{place} indices")).map_err(err)?,
        None => (0..n as u32).collect(),
    };
    if indices.len() % 3 != 0 {
        return Err(err(format!(
            "{place} indices: {} indices is not a multiple of 3",
            indices.len()
        )));
    }
    let mut triangles = Vec::with_capacity(indices.len() / 3);
    for (t, c) in indices.chunks_exact(3).enumerate() {
        if let Some(&bad) = c.iter().find(|&&i| i as usize >= n) {
            return Err(err(format!(
                "{place} indices: triangle {t} names vertex {bad}, the primitive has {n}"
            )));
        }
        if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
            continue; // degenerate: drawn as nothing anyway
        }
        triangles.push(if flip {
            [c[0], c[2], c[1]]
        } else {
            [c[0], c[1], c[2]]
        });
    }
    let material = prim.material();
    let pbr = material.pbr_metallic_roughness();
    let factor = pbr.base_color_factor();
    let colors: Vec<[f32; 3]> = match prim.get(&gltf::Semantic::Colors(0)) {
        Some(a) => {
            let k = match a.dimensions() {
                gltf::accessor::Dimensions::Vec4 => 4,
                _ => 3,
            };
            let c = read_floats(&a, k, buffers, &format!("{place} COLOR_0")).map_err(err)?;
            if c.len() != n * k {
                return Err(err(format!(
                    "{place} COLOR_0: {} colours for {n} vertices",
                    c.len() / k
                )));
            }
            c.chunks_exact(k)
                .map(|c| [c[0] * factor[0], c[1] * factor[1], c[2] * factor[2]])
                .collect()
        }
        None => vec![[factor[0], factor[1], factor[2]]; n],
    };
    let (surface, uv_set) = read_surface(&material, buffers, images, dir, source, place)?;
    let uvs: Vec<[f32; 2]> = match uv_set.and_then(|s| prim.get(&gltf::Semantic::TexCoords(s))) {
        Some(a) => {
            let t = read_floats(&a, 2, buffers, &format!("{place} TEXCOORD")).map_err(err)?;
            if t.len() != n * 2 {
                return Err(err(format!(
                    "{place} TEXCOORD: {} coordinates for {n} vertices",
                    t.len() / 2
                )));
            }
            t.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
        }
        None if surface.base_color.is_some() || surface.emissive_texture.is_some() => {
            return Err(err(format!(
                "{place}: the material has a texture but the primitive has no TEXCOORD_{}",
                uv_set.unwrap_or(0)
            )))
        }
        None => Vec::new(),
    };
    let mut targets = Vec::new();
    for (k, t) in prim.morph_targets().enumerate() {
        match t.positions() {
            Some(a) => {
                let d = read_floats(&a, 3, buffers, &format!("{place} targets[{k}].POSITION"))
                    .map_err(err)?;
                if d.len() != n * 3 {
                    return Err(err(format!(
                        "{place} targets[{k}].POSITION: {} deltas for {n} vertices",
                        d.len() / 3
                    )));
                }
                targets.push(d.chunks_exact(3).map(Vec3::from_slice).collect());
            }
            None => targets.push(vec![Vec3::ZERO; n]),
        }
    }
    let _ = doc;
    let name = m
        .name()
        .or(node.name())
        .map(str::to_string)
        .unwrap_or_else(|| format!("mesh{}", m.index()));
    let name = if m.primitives().len() > 1 {
        format!("{name}.{}", prim.index())
    } else {
        name
    };
    let surface = (surface.is_textured() || surface.normal_texture.is_some()).then_some(surface);
    Ok(Part {
        material: guess_material(&[
            &name,
            material.name().unwrap_or(""),
            node.name().unwrap_or(""),
        ]),
        name,
        mesh: m.index(),
        positions,
        linear,
        triangles,
        uvs,
        colors,
        surface,
        targets,
    })
}

/// The [`Surface`] of a glTF material (base colour alpha, alpha mode, emission, textures and
/// the base colour's texture transform) and the texture-coordinate set it samples. Images are
/// decoded once per file (`images`).
pub(super) fn read_surface(
    material: &gltf::Material,
    buffers: &[Vec<u8>],
    images: &mut HashMap<usize, Arc<Texture>>,
    dir: Option<&Path>,
    source: &str,
    place: &str,
) -> Result<(Surface, Option<u32>)> {
    let err = |m: String| Error::parse(source, m);
    let pbr = material.pbr_metallic_roughness();
    let factor = pbr.base_color_factor();
    let mut surface = Surface {
        alpha: factor[3],
        alpha_mode: match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                AlphaMode::Mask(material.alpha_cutoff().unwrap_or(0.5))
            }
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        },
        emissive: material
            .emissive_factor()
            .map(|e| e * material.emissive_strength().unwrap_or(1.0)),
        ..Surface::default()
    };
    let mut texture = |info_tex: gltf::Texture, what: &str| -> Result<Arc<Texture>> {
        let img = info_tex.source();
        if let Some(t) = images.get(&img.index()) {
            return Ok(t.clone());
        }
        let iplace = format!("{place} {what}: images[{}]", img.index());
        let bytes = match img.source() {
            gltf::image::Source::View { view, .. } => {
                let b = buffers.get(view.buffer().index()).ok_or_else(|| {
                    err(format!(
                        "{iplace}: buffer {} is missing",
                        view.buffer().index()
                    ))
                })?;
                view.offset()
                    .checked_add(view.length())
                    .and_then(|end| b.get(view.offset()..end))
                    .ok_or_else(|| {
                        err(format!(
                            "{iplace}: bufferViews[{}] goes past the end of its buffer",
                            view.index()
                        ))
                    })?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => read_uri(uri, dir, source, &iplace)?,
        };
        let name = format!(
            "{source} images[{}]{}",
            img.index(),
            img.name().map(|n| format!(" `{n}`")).unwrap_or_default()
        );
        let t = Arc::new(decode_image(&bytes, &name).map_err(|e| err(format!("{iplace}: {e}")))?);
        images.insert(img.index(), t.clone());
        Ok(t)
    };
    let mut uv_set = None;
    if let Some(info) = pbr.base_color_texture() {
        surface.base_color = Some(texture(info.texture(), "base colour")?);
        uv_set = Some(info.tex_coord());
        if let Some(tt) = info.texture_transform() {
            surface.uv_transform =
                Surface::texture_transform(tt.offset(), tt.rotation(), tt.scale());
            if let Some(set) = tt.tex_coord() {
                uv_set = Some(set);
            }
        }
    }
    if let Some(info) = material.emissive_texture() {
        surface.emissive_texture = Some(texture(info.texture(), "emissive")?);
        uv_set.get_or_insert(info.tex_coord());
    }
    if let Some(info) = material.normal_texture() {
        surface.normal_texture = Some(texture(info.texture(), "normal")?);
    }
    Ok((surface, uv_set))
}

/// Finds the mouth of an imported head from its `jaw_open` displacement fields and returns
/// the landmarks `upper_lip_inner_mid`, `lower_lip_inner_mid`, `upper_lip_outer_mid`,
/// `lower_lip_outer_mid` and `chin`, with a line for the report.
///
/// Among the vertices of skin and lip meshes near the midline (|x| within 2 % of the head's
/// width, at least 1 mm), the lower lip's candidates are those `jaw_open` moves by at least a
/// quarter of its largest displacement, the upper lip's those it moves by at most a twentieth;
/// the inner-lip pair is the closest (upper, lower) pair (distance plus half their distances from
/// the midline, so that a pair on the midline wins a tie), and each outer-lip midpoint the most
/// forward candidate within 15 mm of its inner one. The chin is the vertex `jaw_open` moves
/// most. The head is assumed symmetric about x = 0 (as glTF avatars are modelled).
pub fn find_mouth(model: &Model) -> (Vec<Landmark>, String) {
    let none = |why: &str| (Vec::new(), format!("mouth: {why}; lip measures are NaN"));
    let Some(jaw) = model.parameters.iter().position(|p| p.name == "jaw_open") else {
        return none("no jaw_open parameter");
    };
    let face = |mi: usize| matches!(model.meshes[mi].material, Material::Skin | Material::Lips);
    let mut moved: HashMap<(usize, u32), f32> = HashMap::new();
    for d in model
        .displacements
        .iter()
        .filter(|d| d.param == jaw && face(d.mesh))
    {
        for (v, delta) in d.vertices.iter().zip(&d.deltas) {
            *moved.entry((d.mesh, *v)).or_default() += delta.length();
        }
    }
    let Some((&chin, &dmax)) = moved
        .iter()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0)))
    else {
        return none("no jaw_open morph on the face");
    };
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for m in model.meshes.iter().filter(|m| face_mat(m.material)) {
        for p in &m.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
    }
    let tol = (0.02 * (hi.x - lo.x)).max(1.0);
    let mut upper = Vec::new();
    let mut lower = Vec::new();
    for (mi, m) in model.meshes.iter().enumerate() {
        if !face(mi) {
            continue;
        }
        for (v, p) in m.positions.iter().enumerate() {
            if p.x.abs() > tol {
                continue;
            }
            let d = moved.get(&(mi, v as u32)).copied().unwrap_or(0.0);
            if d >= 0.25 * dmax {
                lower.push((mi, v as u32, *p));
            } else if d <= 0.05 * dmax {
                upper.push((mi, v as u32, *p));
            }
        }
    }
    // The closest pair (nearest the midline among equally close ones), the upper one not
    // below the lower one's level by more than 2 mm.
    let mut best: Option<(f32, usize, usize)> = None;
    for (i, u) in upper.iter().enumerate() {
        for (j, l) in lower.iter().enumerate() {
            if u.2.y < l.2.y - 2.0 {
                continue;
            }
            let cost = u.2.distance(l.2) + 0.5 * (u.2.x.abs() + l.2.x.abs());
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, i, j));
            }
        }
    }
    let Some((_, i, j)) = best else {
        return none("no midline vertices above and below the jaw's reach");
    };
    let (u, l) = (upper[i], lower[j]);
    let outer = |set: &[(usize, u32, Vec3)], inner: Vec3| {
        set.iter()
            .filter(|c| c.2.distance(inner) < 15.0)
            .max_by(|a, b| a.2.z.total_cmp(&b.2.z))
            .copied()
    };
    let at = |c: (usize, u32, Vec3)| VertexRef {
        mesh: c.0,
        vertex: c.1,
    };
    let mut marks = vec![
        ("upper_lip_inner_mid", at(u)),
        ("lower_lip_inner_mid", at(l)),
        (
            "chin",
            VertexRef {
                mesh: chin.0,
                vertex: chin.1,
            },
        ),
    ];
    if let Some(o) = outer(&upper, u.2) {
        marks.push(("upper_lip_outer_mid", at(o)));
    }
    if let Some(o) = outer(&lower, l.2) {
        marks.push(("lower_lip_outer_mid", at(o)));
    }
    let note = format!(
        "mouth from the jaw_open morph: inner lips at ({:.1}, {:.1}, {:.1}) and ({:.1}, {:.1}, {:.1}) mm, {:.2} mm apart at rest; jaw_open moves the face up to {dmax:.1} mm",
        u.2.x,
        u.2.y,
        u.2.z,
        l.2.x,
        l.2.y,
        l.2.z,
        u.2.distance(l.2)
    );
    (
        marks
            .into_iter()
            .map(|(name, at)| Landmark {
                name: name.to_string(),
                at,
            })
            .collect(),
        note,
    )
}

fn face_mat(m: Material) -> bool {
    matches!(m, Material::Skin | Material::Lips)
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
