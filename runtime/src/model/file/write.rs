//! Model → GLB bytes.

use glam::{Mat4, Vec3};
use serde_json::{json, Value};

use super::gl::{
    ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT,
};
use super::glb;
use super::schema::{self, Extras, JointInfo, MeshInfo, MorphBinding, MotionInfo};
use crate::error::{Error, Result};
use crate::model::{compute_normals, Joint, Mesh, Model, Motion};

/// Millimetres to metres, the scale on the root node.
pub(crate) const MM_TO_M: f32 = 0.001;

/// The binary buffer being assembled, with its buffer views and accessors.
#[derive(Default)]
pub(super) struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    pub(super) fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let mut v = json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
        });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    pub(super) fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn vec3(&mut self, data: &[Vec3], with_bounds: bool) -> usize {
        let view = self.view(
            &f32_bytes(data.iter().flat_map(|v| v.to_array())),
            Some(ARRAY_BUFFER),
        );
        let mut a = json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": data.len(),
            "type": "VEC3",
        });
        if with_bounds {
            let (lo, hi) = bounds(data.iter().copied());
            a["min"] = vec3_json(lo);
            a["max"] = vec3_json(hi);
        }
        self.accessor(a)
    }
}

pub(super) fn f32_bytes(values: impl Iterator<Item = f32>) -> Vec<u8> {
    values.flat_map(f32::to_le_bytes).collect()
}

/// Exact JSON for an f32 (written through f64 so that readers get the same float back).
pub(super) fn num(x: f32) -> Value {
    json!(x as f64)
}

fn vec3_json(v: Vec3) -> Value {
    json!([num(v.x), num(v.y), num(v.z)])
}

/// Component-wise minimum and maximum (zeros for no points).
fn bounds(points: impl Iterator<Item = Vec3>) -> (Vec3, Vec3) {
    let mut it = points.peekable();
    if it.peek().is_none() {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    it.fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(p), hi.max(p)),
    )
}

/// Where a joint node sits: the pivot of its first rotation, else the weighted centroid of the
/// vertices it moves, else the origin (millimetres).
pub(crate) fn joint_pivot(model: &Model, joint: &Joint) -> Vec3 {
    for m in &joint.motions {
        if let Motion::Rotation { pivot, .. } = *m {
            return pivot;
        }
    }
    let (mut sum, mut total) = (Vec3::ZERO, 0.0f32);
    for jw in &joint.weights {
        for (&v, &w) in jw.vertices.iter().zip(&jw.weights) {
            sum += model.meshes[jw.mesh].positions[v as usize] * w;
            total += w;
        }
    }
    if total > 0.0 {
        sum / total
    } else {
        Vec3::ZERO
    }
}

/// The skin joints that move one vertex, with their weights.
type Influences = Vec<(u16, f32)>;

/// Per-vertex skin influences of mesh `mi`: `(skin joint index, weight)`, the root joint 0
/// taking `1 − Σ w`. `None` when no joint moves the mesh.
fn skin_influences(model: &Model, mi: usize) -> Result<Option<Vec<Influences>>> {
    let n = model.meshes[mi].positions.len();
    let mut per_vertex: Vec<Vec<(u16, f32)>> = vec![Vec::new(); n];
    let mut any = false;
    for (ji, joint) in model.joints.iter().enumerate() {
        let skin_joint = u16::try_from(ji + 1)
            .map_err(|_| Error::Model("more than 65,534 joints cannot be written".into()))?;
        for jw in joint.weights.iter().filter(|jw| jw.mesh == mi) {
            for (&v, &w) in jw.vertices.iter().zip(&jw.weights) {
                if w > 0.0 {
                    per_vertex[v as usize].push((skin_joint, w));
                    any = true;
                }
            }
        }
    }
    if !any {
        return Ok(None);
    }
    for (v, inf) in per_vertex.iter_mut().enumerate() {
        let sum: f32 = inf.iter().map(|&(_, w)| w).sum();
        if sum > 1.0 + 1e-5 {
            return Err(Error::Model(format!(
                "mesh `{}` vertex {v}: joint weights sum to {sum}, more than 1; a glTF skin needs \
                 non-negative weights that sum to 1 with the root joint",
                model.meshes[mi].name
            )));
        }
        let root = (1.0 - sum).max(0.0);
        if root > 0.0 {
            inf.insert(0, (0, root));
        }
    }
    Ok(Some(per_vertex))
}

/// Serialises `model` as GLB bytes (see the module documentation of [`super`] for the layout).
/// Fails when the model does not validate or cannot be expressed (joint weights summing past 1).
pub fn to_glb(model: &Model) -> Result<Vec<u8>> {
    let (doc, b) = document(model)?;
    finish(doc, b)
}

/// The glTF document of `model` and its binary buffer so far (before [`finish`]): nodes are
/// the root (0), the joints (`1..=joints`), then one node per mesh.
pub(super) fn document(model: &Model) -> Result<(Value, Builder)> {
    model.validate()?;
    let mut b = Builder::default();
    let nj = model.joints.len();

    // Nodes: 0 is the scaled root, 1..=nj the joints, then one node per mesh.
    let mut nodes: Vec<Value> = Vec::new();
    nodes.push(json!({
        "name": "talkinghead_root",
        "scale": [num(MM_TO_M), num(MM_TO_M), num(MM_TO_M)],
    }));
    let (mut root_children, ibms, joint_infos) = joint_nodes(model, &mut nodes);

    let mut meshes = Vec::with_capacity(model.meshes.len());
    let mut materials = Vec::with_capacity(model.meshes.len());
    let mut scene_nodes = vec![0usize];
    let mut skinned_any = false;
    let mut morph_targets = Vec::with_capacity(model.displacements.len());
    let mut next_target = vec![0usize; model.meshes.len()];
    for field in &model.displacements {
        morph_targets.push(MorphBinding {
            name: field.name.clone(),
            mesh: field.mesh,
            target: next_target[field.mesh],
            parameter: model.parameters[field.param].name.clone(),
            gain: 1.0,
        });
        next_target[field.mesh] += 1;
    }
    for (mi, mesh) in model.meshes.iter().enumerate() {
        let n = mesh.positions.len();
        let mut attributes = serde_json::Map::new();
        attributes.insert("POSITION".into(), json!(b.vec3(&mesh.positions, true)));
        let mut normals = vec![Vec3::Z; n];
        compute_normals(&mesh.positions, &mesh.triangles, &mut normals);
        attributes.insert("NORMAL".into(), json!(b.vec3(&normals, false)));
        if !mesh.colors.is_empty() {
            let view = b.view(
                &f32_bytes(mesh.colors.iter().flatten().map(|c| c.clamp(0.0, 1.0))),
                Some(ARRAY_BUFFER),
            );
            let a = b.accessor(json!({
                "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3",
            }));
            attributes.insert("COLOR_0".into(), json!(a));
        }
        let skin = skin_influences(model, mi)?;
        if let Some(per_vertex) = &skin {
            skin_attributes(&mut b, per_vertex, nj, &mut attributes);
        }
        let mut primitive = json!({ "attributes": attributes, "material": mi });
        if mesh.triangles.is_empty() {
            primitive["mode"] = json!(0); // points: a mesh without triangles
        } else {
            let idx = mesh.index_bytes();
            let view = b.view(&idx, Some(ELEMENT_ARRAY_BUFFER));
            let a = b.accessor(json!({
                "bufferView": view, "componentType": UNSIGNED_INT,
                "count": mesh.triangles.len() * 3, "type": "SCALAR",
            }));
            primitive["indices"] = json!(a);
            primitive["mode"] = json!(4);
        }
        let mut targets = Vec::new();
        let mut target_names = Vec::new();
        for field in model.displacements.iter().filter(|f| f.mesh == mi) {
            targets.push(
                json!({ "POSITION": sparse_target(&mut b, n, &field.vertices, &field.deltas) }),
            );
            target_names.push(field.name.clone());
        }
        meshes.push(gltf_mesh(&mesh.name, primitive, targets, &target_names));
        materials.push(material_json(mesh));
        let node_index = nodes.len();
        let mut node = json!({ "name": mesh.name, "mesh": mi });
        if skin.is_some() {
            // glTF ignores a skinned mesh node's own transform: keep it at the scene root.
            node["skin"] = json!(0);
            scene_nodes.push(node_index);
            skinned_any = true;
        } else {
            root_children.push(node_index);
        }
        nodes.push(node);
    }
    if !root_children.is_empty() {
        nodes[0]["children"] = json!(root_children);
    }

    let extras = extras(model, morph_targets, joint_infos);
    let mut doc = json!({
        "asset": {
            "version": "2.0",
            "generator": format!("talkinghead {}", crate::VERSION),
            "extras": { "talkinghead": extras },
        },
        "scene": 0,
        "scenes": [{ "name": model.name, "nodes": scene_nodes }],
        "nodes": nodes,
    });
    if !meshes.is_empty() {
        doc["meshes"] = json!(meshes);
        doc["materials"] = json!(materials);
    }
    if skinned_any {
        let ibm_bytes = f32_bytes(ibms.iter().flat_map(|m| m.to_cols_array()));
        let view = b.view(&ibm_bytes, None);
        let a = b.accessor(json!({
            "bufferView": view, "componentType": FLOAT, "count": ibms.len(), "type": "MAT4",
        }));
        doc["skins"] = json!([{
            "name": "articulation",
            "skeleton": 0,
            "joints": (0..=nj).collect::<Vec<_>>(),
            "inverseBindMatrices": a,
        }]);
    }
    Ok((doc, b))
}

/// The joints' nodes (`1..=joints`, each under its parent's, translated from the parent's
/// pivot) appended to `nodes`, with the root's joint children, the inverse bind matrices (the
/// root's first) and the joints' descriptions for the extras.
fn joint_nodes(model: &Model, nodes: &mut Vec<Value>) -> (Vec<usize>, Vec<Mat4>, Vec<JointInfo>) {
    let nj = model.joints.len();
    let mut root_children: Vec<usize> = Vec::new();
    let mut ibms: Vec<Mat4> = vec![Mat4::IDENTITY];
    let mut joint_infos = Vec::with_capacity(nj);
    let pivots: Vec<Vec3> = model.joints.iter().map(|j| joint_pivot(model, j)).collect();
    let mut joint_children: Vec<Vec<usize>> = vec![Vec::new(); nj];
    for (ji, joint) in model.joints.iter().enumerate() {
        // A child joint's node sits under its parent's, translated from the parent's pivot.
        let pivot = pivots[ji];
        let local = match joint.parent {
            Some(p) => {
                joint_children[p].push(ji + 1);
                pivot - pivots[p]
            }
            None => {
                root_children.push(ji + 1);
                pivot
            }
        };
        nodes.push(json!({ "name": joint.name, "translation": vec3_json(local) }));
        ibms.push(Mat4::from_translation(-pivot));
        joint_infos.push(JointInfo {
            name: joint.name.clone(),
            node: ji + 1,
            skin_joint: ji + 1,
            parent: joint.parent,
            motions: joint
                .motions
                .iter()
                .map(|m| motion_info(model, m))
                .collect(),
        });
    }

    for (ji, children) in joint_children.into_iter().enumerate() {
        if !children.is_empty() {
            nodes[ji + 1]["children"] = json!(children);
        }
    }
    (root_children, ibms, joint_infos)
}

/// The `JOINTS_k`/`WEIGHTS_k` attribute pairs of a skinned mesh's `per_vertex` influences, four
/// to a set (joint indices as bytes, or as shorts past 256 joints).
fn skin_attributes(
    b: &mut Builder,
    per_vertex: &[Influences],
    nj: usize,
    attributes: &mut serde_json::Map<String, Value>,
) {
    let n = per_vertex.len();
    let max_inf = per_vertex.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let sets = max_inf.div_ceil(4);
    let wide = nj + 1 > 256;
    for set in 0..sets {
        let mut joints_bytes = Vec::with_capacity(n * 8);
        let mut weights = Vec::with_capacity(n * 4);
        for inf in per_vertex {
            for slot in 0..4 {
                let (j, w) = inf.get(set * 4 + slot).copied().unwrap_or((0, 0.0));
                if wide {
                    joints_bytes.extend_from_slice(&j.to_le_bytes());
                } else {
                    joints_bytes.push(j as u8);
                }
                weights.push(w);
            }
        }
        let jv = b.view(&joints_bytes, Some(ARRAY_BUFFER));
        let ja = b.accessor(json!({
            "bufferView": jv,
            "componentType": if wide { UNSIGNED_SHORT } else { UNSIGNED_BYTE },
            "count": n, "type": "VEC4",
        }));
        let wv = b.view(&f32_bytes(weights.into_iter()), Some(ARRAY_BUFFER));
        let wa = b.accessor(json!({
            "bufferView": wv, "componentType": FLOAT, "count": n, "type": "VEC4",
        }));
        attributes.insert(format!("JOINTS_{set}"), json!(ja));
        attributes.insert(format!("WEIGHTS_{set}"), json!(wa));
    }
}

/// The material of `mesh`: its kind's albedo (white where the mesh has vertex colours).
fn material_json(mesh: &Mesh) -> Value {
    let base = if mesh.colors.is_empty() {
        mesh.material.default_albedo()
    } else {
        [1.0; 3]
    };
    json!({
        "name": mesh.material.name(),
        "pbrMetallicRoughness": {
            "baseColorFactor": [num(base[0]), num(base[1]), num(base[2]), 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 0.6,
        },
    })
}

/// The `talkinghead` extras: what a glTF document cannot say of the model.
fn extras(model: &Model, morph_targets: Vec<MorphBinding>, joint_infos: Vec<JointInfo>) -> Extras {
    Extras {
        schema: schema::SCHEMA.to_string(),
        version: schema::VERSION,
        name: model.name.clone(),
        units: "millimetres".to_string(),
        parameters: model.parameters.clone(),
        meshes: model
            .meshes
            .iter()
            .map(|m| MeshInfo {
                name: m.name.clone(),
                material: m.material.name().to_string(),
            })
            .collect(),
        morph_targets,
        joints: joint_infos,
        landmarks: model.landmarks.clone(),
        regions: model.regions.clone(),
        markers: model.markers.clone(),
        tongue: model.tongue,
    }
}

/// Adds the buffer, views and accessors to `doc` and packs the GLB.
pub(super) fn finish(mut doc: Value, b: Builder) -> Result<Vec<u8>> {
    if !b.bin.is_empty() {
        doc["buffers"] = json!([{ "byteLength": b.bin.len() }]);
        doc["bufferViews"] = json!(b.views);
        doc["accessors"] = json!(b.accessors);
    }
    let json = serde_json::to_vec(&doc)
        .map_err(|e| Error::Model(format!("cannot serialise the glTF document: {e}")))?;
    Ok(glb::pack(&json, &b.bin))
}

fn motion_info(model: &Model, m: &Motion) -> MotionInfo {
    match *m {
        Motion::Rotation {
            param,
            pivot,
            axis,
            radians_per_unit,
        } => MotionInfo::Rotation {
            parameter: model.parameters[param].name.clone(),
            pivot: pivot.to_array(),
            axis: axis.to_array(),
            radians_per_unit,
        },
        Motion::Translation { param, mm_per_unit } => MotionInfo::Translation {
            parameter: model.parameters[param].name.clone(),
            mm_per_unit: mm_per_unit.to_array(),
        },
    }
}

/// A morph target's POSITION accessor: sparse over the moved vertices (all zeros, without any
/// buffer view, when it moves none).
fn sparse_target(b: &mut Builder, n: usize, vertices: &[u32], deltas: &[Vec3]) -> usize {
    let (mut lo, mut hi) = bounds(deltas.iter().copied());
    if vertices.len() < n {
        lo = lo.min(Vec3::ZERO);
        hi = hi.max(Vec3::ZERO);
    }
    let mut a = json!({
        "componentType": FLOAT, "count": n, "type": "VEC3",
        "min": vec3_json(lo), "max": vec3_json(hi),
    });
    if !vertices.is_empty() {
        let iv = b.view(
            &vertices
                .iter()
                .flat_map(|i| i.to_le_bytes())
                .collect::<Vec<u8>>(),
            None,
        );
        let vv = b.view(&f32_bytes(deltas.iter().flat_map(|d| d.to_array())), None);
        a["sparse"] = json!({
            "count": vertices.len(),
            "indices": { "bufferView": iv, "componentType": UNSIGNED_INT },
            "values": { "bufferView": vv },
        });
    }
    b.accessor(a)
}

/// A glTF mesh of one `primitive` with morph `targets` named `names` (weights 0; the names in
/// `extras.targetNames`, as glTF tools read them).
pub(crate) fn gltf_mesh<N: serde::Serialize>(
    name: &str,
    mut primitive: serde_json::Value,
    targets: Vec<serde_json::Value>,
    names: &[N],
) -> serde_json::Value {
    let mut gmesh = json!({ "name": name, "primitives": [] });
    if !targets.is_empty() {
        primitive["targets"] = json!(targets);
        gmesh["weights"] = json!(vec![0.0; names.len()]);
        gmesh["extras"] = json!({ "targetNames": names });
    }
    gmesh["primitives"] = json!([primitive]);
    gmesh
}
