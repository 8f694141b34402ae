//! The `asset.extras.talkinghead` object of a model file (schema [`SCHEMA`], version
//! [`VERSION`]).
//!
//! Mesh references are indices into the model's meshes, which are also the glTF mesh indices.
//! Parameters are referred to by name. Lengths are millimetres, angles radians.

use serde::{Deserialize, Serialize};

use crate::model::{Landmark, Parameter, Region, TongueInfo, VirtualMarker};

/// The value of the `schema` field.
pub const SCHEMA: &str = "talkinghead-model";
/// The version this runtime writes and reads. Readers reject other major versions.
pub const VERSION: u32 = 1;

/// The whole extras object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Extras {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Schema version ([`VERSION`]).
    pub version: u32,
    /// Model name.
    pub name: String,
    /// Unit of the vertex data and of every length here: always `millimetres`.
    pub units: String,
    /// The parameter table, in model order.
    pub parameters: Vec<Parameter>,
    /// One entry per glTF mesh (the model's meshes, in order).
    pub meshes: Vec<MeshInfo>,
    /// The displacement fields, in model order: which morph target each is and what drives it.
    pub morph_targets: Vec<MorphBinding>,
    /// The weighted transformations, in model order.
    pub joints: Vec<JointInfo>,
    /// Named vertices.
    #[serde(default)]
    pub landmarks: Vec<Landmark>,
    /// Named vertex sets.
    #[serde(default)]
    pub regions: Vec<Region>,
    /// Virtual markers (eq. 7).
    #[serde(default)]
    pub markers: Vec<VirtualMarker>,
    /// Tongue mesh and its volume root vertex `v0` (eq. 9), if the model has a tongue.
    #[serde(default)]
    pub tongue: Option<TongueInfo>,
}

/// What glTF does not say about a mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshInfo {
    /// Mesh name (also the glTF mesh's name).
    pub name: String,
    /// Material name (`skin`, `lips`, `teeth`, `gums`, `tongue`, `eye`, `cavity`, `other`).
    pub material: String,
}

/// A displacement field: morph target `target` of mesh `mesh`, driven by `parameter`:
/// `Δv = gain · value · target_delta_v` (millimetres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MorphBinding {
    /// Field name (also in the mesh's `extras.targetNames`).
    pub name: String,
    /// Mesh index.
    pub mesh: usize,
    /// Morph target index within the mesh's primitive.
    pub target: usize,
    /// Driving parameter's name.
    pub parameter: String,
    /// Morph weight per unit of the parameter (1 in files this runtime writes).
    pub gain: f32,
}

/// A weighted transformation: a skin joint and the motions that pose it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointInfo {
    /// Joint name (also the joint node's name).
    pub name: String,
    /// Index of the joint's node.
    pub node: usize,
    /// Index of the joint in `skins[0].joints` (0 is the root joint, so this is ≥ 1).
    pub skin_joint: usize,
    /// The parent joint, an index into this `joints` list smaller than this joint's own
    /// (its node is the parent node of this joint's node); absent for a root joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<usize>,
    /// Elementary motions, applied first to last.
    pub motions: Vec<MotionInfo>,
}

/// One elementary motion of a joint, linear in its parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionInfo {
    /// Rotation by `radians_per_unit · value` about the axis through `pivot` along `axis`.
    Rotation {
        /// Driving parameter's name.
        parameter: String,
        /// A point on the axis, millimetres in the head frame.
        pivot: [f32; 3],
        /// Unit axis direction (right-hand rule).
        axis: [f32; 3],
        /// Radians per unit parameter value.
        radians_per_unit: f32,
    },
    /// Translation by `value · mm_per_unit`.
    Translation {
        /// Driving parameter's name.
        parameter: String,
        /// Millimetres per unit parameter value.
        mm_per_unit: [f32; 3],
    },
}
