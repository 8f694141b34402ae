//! Deformers: sparse linear displacement fields and weighted rigid transformations (joints),
//! and the allocation-free evaluation of a model's pose.
//!
//! Order of application, for every vertex: first every displacement field (in the rest frame,
//! which is the jaw's frame for the tongue and lips), then the joints by linear blend skinning
//! `v' = Σ_j w_j G_j v + (1 − Σ_j w_j) v`. That is how the tongue's components apply in the jaw's
//! frame and the jaw then carries them, and it is exactly glTF's morph-then-skin order.
//!
//! Joints form a hierarchy: a joint's global transform is its parent's global transform times
//! its own, `G_j = G_parent(j) · M_j` (a root joint has `G_j = M_j`), exactly glTF's node
//! hierarchy. Every transform is expressed in the rest (model) frame, in which every joint's
//! rest transform is the identity: the head joint carries the jaw, which carries the lower lip.

use glam::{Affine3A, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::mesh::compute_normals;
use super::Model;

/// A linear displacement field: `Δv = value · delta_v` for the vertices it moves, millimetres
/// per unit of its parameter. Sparse: vertices it does not list stay put.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplacementField {
    /// Name (becomes the glTF morph target's name).
    pub name: String,
    /// Index of the driving parameter in [`Model::parameters`].
    pub param: usize,
    /// Index of the mesh it moves in [`Model::meshes`].
    pub mesh: usize,
    /// Vertices moved, ascending, without repeats.
    pub vertices: Vec<u32>,
    /// Displacement per unit parameter value for each listed vertex, millimetres.
    pub deltas: Vec<Vec3>,
}

/// One elementary rigid motion of a joint, driven linearly by a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Motion {
    /// Rotation by `radians_per_unit · value` about the axis through `pivot` (millimetres)
    /// along the unit vector `axis` (right-hand rule).
    Rotation {
        /// Driving parameter index.
        param: usize,
        /// A point on the axis, millimetres.
        pivot: Vec3,
        /// Unit axis direction.
        axis: Vec3,
        /// Angle per unit parameter value, radians.
        radians_per_unit: f32,
    },
    /// Translation by `value · mm_per_unit`.
    Translation {
        /// Driving parameter index.
        param: usize,
        /// Translation per unit parameter value, millimetres.
        mm_per_unit: Vec3,
    },
}

impl Motion {
    /// The parameter that drives this motion.
    pub fn param(&self) -> usize {
        match *self {
            Motion::Rotation { param, .. } | Motion::Translation { param, .. } => param,
        }
    }

    /// The rigid transform for a parameter value.
    pub fn transform(&self, value: f32) -> Affine3A {
        match *self {
            Motion::Rotation {
                pivot,
                axis,
                radians_per_unit,
                ..
            } => {
                let r = Affine3A::from_quat(Quat::from_axis_angle(axis, radians_per_unit * value));
                Affine3A::from_translation(pivot) * r * Affine3A::from_translation(-pivot)
            }
            Motion::Translation { mm_per_unit, .. } => {
                Affine3A::from_translation(mm_per_unit * value)
            }
        }
    }
}

/// Per-vertex weights of a joint on one mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct JointWeights {
    /// Mesh index.
    pub mesh: usize,
    /// Vertices with a non-zero weight, ascending, without repeats.
    pub vertices: Vec<u32>,
    /// Weight of each listed vertex, in (0, 1].
    pub weights: Vec<f32>,
}

/// A weighted transformation (a skinning joint): a rigid motion composed of elementary
/// [`Motion`]s, applied in their listed order, blended per vertex by weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (becomes the glTF joint node's name), e.g. `jaw`.
    pub name: String,
    /// The parent joint (an index into [`Model::joints`] smaller than this joint's own), whose
    /// global transform this joint's motions compose with; `None` for a root joint.
    pub parent: Option<usize>,
    /// Motions, applied first to last.
    pub motions: Vec<Motion>,
    /// Weights per mesh.
    pub weights: Vec<JointWeights>,
}

impl Joint {
    /// The joint's own rigid transform `M_j` for a full parameter vector (values already
    /// clamped), without its parent's; see [`Model::joint_global`].
    pub fn transform(&self, params: &[f32]) -> Affine3A {
        let mut m = Affine3A::IDENTITY;
        for motion in &self.motions {
            m = motion.transform(params[motion.param()]) * m;
        }
        m
    }
}

/// The deformed state of a model: positions and normals of every mesh. Made once by
/// [`Model::rest_pose`] and reused: [`Model::deform`] allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// The clamped parameter values this pose was computed for.
    pub params: Vec<f32>,
    /// Deformed positions per mesh, millimetres.
    pub positions: Vec<Vec<Vec3>>,
    /// Unit vertex normals per mesh.
    pub normals: Vec<Vec<Vec3>>,
    joint_transforms: Vec<Affine3A>,
    displaced: Vec<Vec<Vec3>>,
    normal_plans: Vec<NormalPlan>,
}

/// Which normals of a mesh can change, and the triangles that determine them: the vertices of
/// every triangle that touches a vertex some deformer moves, and every triangle touching those.
/// Other normals keep their rest values.
#[derive(Debug, Clone, PartialEq)]
struct NormalPlan {
    vertices: Vec<u32>,
    triangles: Vec<[u32; 3]>,
    planned: Vec<bool>,
}

impl NormalPlan {
    fn for_mesh(model: &Model, mi: usize) -> NormalPlan {
        let mesh = &model.meshes[mi];
        let n = mesh.positions.len();
        let mut moving = vec![false; n];
        for f in model.displacements.iter().filter(|f| f.mesh == mi) {
            for &v in &f.vertices {
                moving[v as usize] = true;
            }
        }
        for w in model
            .joints
            .iter()
            .flat_map(|j| &j.weights)
            .filter(|w| w.mesh == mi)
        {
            for &v in &w.vertices {
                moving[v as usize] = true;
            }
        }
        let mut affected = vec![false; n];
        for t in &mesh.triangles {
            if t.iter().any(|&v| moving[v as usize]) {
                for &v in t {
                    affected[v as usize] = true;
                }
            }
        }
        NormalPlan {
            vertices: (0..n as u32).filter(|&v| affected[v as usize]).collect(),
            triangles: mesh
                .triangles
                .iter()
                .filter(|t| t.iter().any(|&v| affected[v as usize]))
                .copied()
                .collect(),
            planned: affected,
        }
    }

    /// Recomputes the planned normals (area-weighted, like [`compute_normals`]).
    fn apply(&self, positions: &[Vec3], normals: &mut [Vec3]) {
        for &v in &self.vertices {
            normals[v as usize] = Vec3::ZERO;
        }
        for tri in &self.triangles {
            let [a, b, c] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
            let nrm = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
            for v in [a, b, c] {
                if self.planned[v] {
                    normals[v] += nrm;
                }
            }
        }
        for &v in &self.vertices {
            let n = &mut normals[v as usize];
            let len2 = n.length_squared();
            *n = if len2 > 0.0 {
                *n / len2.sqrt()
            } else {
                Vec3::Z
            };
        }
    }
}

impl Pose {
    pub(crate) fn for_model(model: &Model) -> Pose {
        Pose {
            params: model.neutral_values(),
            positions: model.meshes.iter().map(|m| m.positions.clone()).collect(),
            normals: model
                .meshes
                .iter()
                .map(|m| vec![Vec3::Z; m.positions.len()])
                .collect(),
            joint_transforms: vec![Affine3A::IDENTITY; model.joints.len()],
            displaced: model.meshes.iter().map(|m| m.positions.clone()).collect(),
            normal_plans: (0..model.meshes.len())
                .map(|mi| NormalPlan::for_mesh(model, mi))
                .collect(),
        }
    }
}

impl Model {
    /// The global transform `G_j = G_parent · M_j` of joint `ji` for a full parameter vector
    /// (values already clamped). Allocates nothing.
    pub fn joint_global(&self, ji: usize, params: &[f32]) -> Affine3A {
        let mut m = self.joints[ji].transform(params);
        let mut at = self.joints[ji].parent;
        while let Some(p) = at {
            let pm = self.joints[p].transform(params);
            if pm != Affine3A::IDENTITY {
                m = pm * m;
            }
            at = self.joints[p].parent;
        }
        m
    }

    /// A pose buffer for this model, deformed to the neutral values.
    pub fn rest_pose(&self) -> Pose {
        let mut pose = Pose::for_model(self);
        let neutral = self.neutral_values();
        self.deform_positions(&neutral, &mut pose);
        for (mi, mesh) in self.meshes.iter().enumerate() {
            compute_normals(&pose.positions[mi], &mesh.triangles, &mut pose.normals[mi]);
        }
        pose
    }

    /// Deforms the model to `params` (one value per parameter, in model order) into `pose`,
    /// recomputing normals. Values are clamped to the hard limits and NaN becomes neutral; a
    /// short `params` slice leaves the missing parameters neutral. Allocates nothing.
    ///
    /// `pose` must come from [`Model::rest_pose`] of this model.
    pub fn deform(&self, params: &[f32], pose: &mut Pose) {
        self.deform_positions(params, pose);
        // Only normals that a deformer can change are recomputed; the rest keep their rest
        // values (identical to recomputing them, since their triangles never move).
        for (mi, plan) in pose.normal_plans.iter().enumerate() {
            plan.apply(&pose.positions[mi], &mut pose.normals[mi]);
        }
    }

    /// Like [`Model::deform`] but leaves the normals as they were (for fitting, where only
    /// positions are read).
    pub fn deform_positions(&self, params: &[f32], pose: &mut Pose) {
        for (i, p) in self.parameters.iter().enumerate() {
            pose.params[i] = p.clamp_hard(params.get(i).copied().unwrap_or(p.neutral));
        }
        for (mi, mesh) in self.meshes.iter().enumerate() {
            pose.positions[mi].copy_from_slice(&mesh.positions);
        }
        for field in &self.displacements {
            let value = pose.params[field.param];
            if value == 0.0 {
                continue;
            }
            let out = &mut pose.positions[field.mesh];
            for (&v, &d) in field.vertices.iter().zip(&field.deltas) {
                out[v as usize] += d * value;
            }
        }
        for (ji, joint) in self.joints.iter().enumerate() {
            let own = joint.transform(&pose.params);
            // Parents come first (validated), so their global transforms are ready.
            pose.joint_transforms[ji] = match joint.parent {
                Some(p) if pose.joint_transforms[p] != Affine3A::IDENTITY => {
                    pose.joint_transforms[p] * own
                }
                _ => own,
            };
        }
        // Linear blend skinning with an implicit identity root joint:
        // v' = d + Σ_j w_j (G_j d − d), where d is the displaced rest position.
        if self.joints.is_empty() {
            return;
        }
        for (mi, out) in pose.positions.iter().enumerate() {
            pose.displaced[mi].copy_from_slice(out);
        }
        for (ji, joint) in self.joints.iter().enumerate() {
            let m = pose.joint_transforms[ji];
            if m == Affine3A::IDENTITY {
                continue;
            }
            for jw in &joint.weights {
                let d = &pose.displaced[jw.mesh];
                let out = &mut pose.positions[jw.mesh];
                for (&v, &w) in jw.vertices.iter().zip(&jw.weights) {
                    let p = d[v as usize];
                    out[v as usize] += (m.transform_point3(p) - p) * w;
                }
            }
        }
    }
}
