//! GLB bytes → Model, with errors that name the file, the place and the problem.

use std::collections::BTreeMap;

use glam::Vec3;

use super::document::{Glb, Primitive};
use super::schema::{Extras, MotionInfo};
use crate::error::Result;
use crate::model::{DisplacementField, Joint, JointWeights, Material, Mesh, Model, Motion};

fn vec3s(flat: &[f32]) -> Vec<Vec3> {
    flat.chunks_exact(3).map(Vec3::from_slice).collect()
}

/// Parses GLB bytes into a model. `file` names the input in error messages.
pub fn from_glb(bytes: &[u8], file: &str) -> Result<Model> {
    let g = Glb::parse(bytes, file)?;
    let x = g.extras()?;
    if x.meshes.len() != g.doc.meshes.len() {
        return Err(g.err(format!(
            "asset.extras.talkinghead.meshes lists {} meshes but the file has {}",
            x.meshes.len(),
            g.doc.meshes.len()
        )));
    }
    let r = Reader { g: &g, x: &x };
    let mesh_skin = r.mesh_skins()?;
    let (meshes, primitives) = r.meshes()?;
    let displacements = r.displacements(&meshes, &primitives)?;
    let mut joints = r.joints()?;
    for (mi, prim) in primitives.iter().enumerate() {
        if let Some(skin_index) = mesh_skin[mi] {
            r.joint_weights(mi, prim, skin_index, &meshes, &mut joints)?;
        }
    }
    let model = Model {
        name: x.name,
        parameters: x.parameters,
        meshes,
        displacements,
        joints,
        landmarks: x.landmarks,
        regions: x.regions,
        markers: x.markers,
        tongue: x.tongue,
    };
    model
        .validate()
        .map_err(|e| g.err(format!("the model it describes is inconsistent: {e}")))?;
    Ok(model)
}

/// The GLB's document and its `asset.extras.talkinghead`, read step by step.
struct Reader<'a, 'b> {
    g: &'a Glb<'b>,
    x: &'a Extras,
}

impl<'a> Reader<'a, '_> {
    /// The index of parameter `name` in the parameter table (`place` names the reference).
    fn param_index(&self, name: &str, place: &str) -> Result<usize> {
        self.x
            .parameters
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| {
                self.g.err(format!(
                    "{place}: parameter `{name}` is not in the parameter table"
                ))
            })
    }

    /// Per mesh, the skin of the node that shows it.
    fn mesh_skins(&self) -> Result<Vec<Option<usize>>> {
        let mut mesh_skin: Vec<Option<usize>> = vec![None; self.g.doc.meshes.len()];
        for (ni, node) in self.g.doc.nodes.iter().enumerate() {
            if let Some(m) = node.mesh {
                if m >= self.g.doc.meshes.len() {
                    return Err(self
                        .g
                        .err(format!("nodes[{ni}].mesh: mesh {m} does not exist")));
                }
                if node.skin.is_some() {
                    mesh_skin[m] = node.skin;
                }
            }
        }
        Ok(mesh_skin)
    }

    /// The meshes (positions, colours, triangles; one primitive each) and their primitives.
    fn meshes(&self) -> Result<(Vec<Mesh>, Vec<&'a Primitive>)> {
        let mut meshes = Vec::with_capacity(self.x.meshes.len());
        let mut primitives = Vec::with_capacity(self.x.meshes.len());
        for (mi, (info, gm)) in self.x.meshes.iter().zip(&self.g.doc.meshes).enumerate() {
            let place = format!("meshes[{mi}] `{}`", info.name);
            let material = Material::from_name(&info.material).ok_or_else(|| {
                self.g
                    .err(format!("{place}: unknown material `{}`", info.material))
            })?;
            let [prim] = gm.primitives.as_slice() else {
                return Err(self.g.err(format!(
                    "{place}: {} primitives, a talkinghead mesh has exactly one",
                    gm.primitives.len()
                )));
            };
            let attr = |name: &str| prim.attributes.get(name).copied();
            let pos_acc = attr("POSITION").ok_or_else(|| {
                self.g
                    .err(format!("{place}: the primitive has no POSITION"))
            })?;
            let positions = vec3s(&self.g.read_f32(
                pos_acc,
                "VEC3",
                &format!("{place} POSITION"),
            )?);
            let n = positions.len();
            let colors = match attr("COLOR_0") {
                Some(a) => {
                    let acc = self.g.accessor(a, "VEC3", &format!("{place} COLOR_0"))?;
                    let _ = acc;
                    let c = self.g.read_f32(a, "VEC3", &format!("{place} COLOR_0"))?;
                    c.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
                }
                None => Vec::new(),
            };
            let triangles = match (prim.mode.unwrap_or(4), prim.indices) {
                (4, Some(a)) => {
                    let idx = self.g.read_uint(a, "SCALAR", &format!("{place} indices"))?;
                    if idx.len() % 3 != 0 {
                        return Err(self.g.err(format!(
                            "{place} indices: {} indices is not a multiple of 3",
                            idx.len()
                        )));
                    }
                    idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
                }
                (4, None) => (0..n as u32 / 3)
                    .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                    .collect(),
                (0, _) => Vec::new(),
                (mode, _) => {
                    return Err(self.g.err(format!(
                "{place}: primitive mode {mode}, only triangles (4) and points (0) are supported"
            )))
                }
            };
            let mesh = Mesh {
                name: info.name.clone(),
                material,
                positions,
                triangles,
                colors,
                uvs: Vec::new(),
                surface: None,
            };
            mesh.validate().map_err(|m| self.g.err(m))?;
            meshes.push(mesh);
            primitives.push(prim);
        }

        Ok((meshes, primitives))
    }

    /// The displacement fields: each morph binding's target deltas (sparse ones as stored,
    /// dense ones without their zero rows) times its gain.
    fn displacements(
        &self,
        meshes: &[Mesh],
        primitives: &[&Primitive],
    ) -> Result<Vec<DisplacementField>> {
        let mut displacements = Vec::with_capacity(self.x.morph_targets.len());
        for (k, mt) in self.x.morph_targets.iter().enumerate() {
            let place = format!("asset.extras.talkinghead.morph_targets[{k}] `{}`", mt.name);
            let param = self.param_index(&mt.parameter, &place)?;
            let prim = primitives.get(mt.mesh).ok_or_else(|| {
                self.g
                    .err(format!("{place}: mesh {} does not exist", mt.mesh))
            })?;
            let target = prim.targets.get(mt.target).ok_or_else(|| {
                self.g.err(format!(
                    "{place}: mesh {} has {} morph targets, no target {}",
                    mt.mesh,
                    prim.targets.len(),
                    mt.target
                ))
            })?;
            let a = *target.get("POSITION").ok_or_else(|| {
                self.g.err(format!(
                    "{place}: morph target {} has no POSITION",
                    mt.target
                ))
            })?;
            let what = format!(
                "morph target {} of mesh `{}`",
                mt.target, meshes[mt.mesh].name
            );
            let deltas = vec3s(&self.g.read_f32(a, "VEC3", &what)?);
            if deltas.len() != meshes[mt.mesh].positions.len() {
                return Err(self.g.err(format!(
                    "{what}: {} deltas for {} vertices",
                    deltas.len(),
                    meshes[mt.mesh].positions.len()
                )));
            }
            if !mt.gain.is_finite() {
                return Err(self.g.err(format!("{place}: gain is not finite")));
            }
            let acc = self.g.accessor(a, "VEC3", &what)?;
            let vertices: Vec<u32> = match &acc.sparse {
                Some(sp) if acc.buffer_view.is_none() => {
                    self.g.sparse_indices(sp, acc.count, &what)?
                }
                _ => (0..deltas.len() as u32)
                    .filter(|&v| deltas[v as usize] != Vec3::ZERO)
                    .collect(),
            };
            let deltas = vertices
                .iter()
                .map(|&v| deltas[v as usize] * mt.gain)
                .collect();
            displacements.push(DisplacementField {
                name: mt.name.clone(),
                param,
                mesh: mt.mesh,
                vertices,
                deltas,
            });
        }

        Ok(displacements)
    }

    /// The joints and their motions (parents first; weights still empty).
    fn joints(&self) -> Result<Vec<Joint>> {
        let mut joints = Vec::with_capacity(self.x.joints.len());
        for (k, ji) in self.x.joints.iter().enumerate() {
            let place = format!("asset.extras.talkinghead.joints[{k}] `{}`", ji.name);
            let mut motions = Vec::with_capacity(ji.motions.len());
            for (mk, m) in ji.motions.iter().enumerate() {
                let place = format!("{place}.motions[{mk}]");
                motions.push(match m {
                    MotionInfo::Rotation {
                        parameter,
                        pivot,
                        axis,
                        radians_per_unit,
                    } => Motion::Rotation {
                        param: self.param_index(parameter, &place)?,
                        pivot: Vec3::from(*pivot),
                        axis: Vec3::from(*axis),
                        radians_per_unit: *radians_per_unit,
                    },
                    MotionInfo::Translation {
                        parameter,
                        mm_per_unit,
                    } => Motion::Translation {
                        param: self.param_index(parameter, &place)?,
                        mm_per_unit: Vec3::from(*mm_per_unit),
                    },
                });
            }
            if ji.skin_joint == 0 {
                return Err(self
                    .g
                    .err(format!("{place}: skin_joint 0 is the root joint")));
            }
            if let Some(p) = ji.parent {
                if p >= k {
                    return Err(self.g.err(format!(
                    "{place}: parent {p} is not an earlier joint (joints are listed parents first)"
                )));
                }
            }
            joints.push(Joint {
                name: ji.name.clone(),
                parent: ji.parent,
                motions,
                weights: Vec::new(),
            });
        }
        Ok(joints)
    }

    /// The weights of mesh `mi` on the joints, from its `JOINTS_n` / `WEIGHTS_n` over the
    /// skin's joints (the root joint takes the remainder).
    fn joint_weights(
        &self,
        mi: usize,
        prim: &Primitive,
        skin_index: usize,
        meshes: &[Mesh],
        joints: &mut [Joint],
    ) -> Result<()> {
        let skin = self.g.doc.skins.get(skin_index).ok_or_else(|| {
            self.g.err(format!(
                "mesh `{}`: skin {skin_index} does not exist",
                meshes[mi].name
            ))
        })?;
        let n = meshes[mi].positions.len();
        // skin joint index → model joint
        let mut model_joint: Vec<Option<usize>> = vec![None; skin.joints.len()];
        for (k, ji) in self.x.joints.iter().enumerate() {
            if let Some(slot) = model_joint.get_mut(ji.skin_joint) {
                if let Some(other) = slot.replace(k) {
                    return Err(self.g.err(format!(
                    "asset.extras.talkinghead.joints[{k}].skin_joint {} is also joints[{other}]'s",
                    ji.skin_joint
                )));
                }
            } else {
                return Err(self.g.err(format!(
                "asset.extras.talkinghead.joints[{k}].skin_joint {} is out of range: skin {skin_index} has {} joints",
                ji.skin_joint,
                skin.joints.len()
            )));
            }
        }
        let mut per_joint: Vec<BTreeMap<u32, f32>> = vec![BTreeMap::new(); joints.len()];
        for (set, ja, wa) in prim.skin_sets() {
            let place = format!("mesh `{}` JOINTS_{set}/WEIGHTS_{set}", meshes[mi].name);
            let js = self.g.read_uint(ja, "VEC4", &place)?;
            let ws = self.g.read_f32(wa, "VEC4", &place)?;
            if js.len() != 4 * n || ws.len() != 4 * n {
                return Err(self.g.err(format!(
                    "{place}: {} and {} values for {n} vertices",
                    js.len() / 4,
                    ws.len() / 4
                )));
            }
            for (i, (&j, &w)) in js.iter().zip(&ws).enumerate() {
                if w == 0.0 {
                    continue;
                }
                let v = (i / 4) as u32;
                match model_joint.get(j as usize) {
                    None => {
                        return Err(self.g.err(format!(
                            "{place}: vertex {v} uses joint {j}, the skin has {}",
                            skin.joints.len()
                        )))
                    }
                    Some(None) => {} // the root joint: the remainder
                    Some(Some(k)) => {
                        *per_joint[*k].entry(v).or_insert(0.0) += w;
                    }
                }
            }
        }
        for (k, weights) in per_joint.into_iter().enumerate() {
            if weights.is_empty() {
                continue;
            }
            joints[k].weights.push(JointWeights {
                mesh: mi,
                vertices: weights.keys().copied().collect(),
                weights: weights.values().copied().collect(),
            });
        }
        Ok(())
    }
}
