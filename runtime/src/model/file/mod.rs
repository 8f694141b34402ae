//! Model files: glTF 2.0 binary (`.glb`) export and load.
//!
//! The layout (documented for users in `docs/model-format.md`):
//!
//! - one glTF mesh per model mesh (same order), one triangle primitive with `POSITION`, `NORMAL`
//!   (rest normals), `COLOR_0` (when the mesh has vertex colours) and `indices`; vertex data is in
//!   **millimetres**;
//! - every [`DisplacementField`](super::DisplacementField) is a morph target of its mesh, stored
//!   as a sparse accessor (only the vertices it moves); `mesh.extras.targetNames` names them;
//! - the weighted transformations are one skin: joint 0 is the root node (an implicit identity
//!   joint that takes the remainder `1 − Σ w` of every vertex), then one joint node per model
//!   [`Joint`](super::Joint), placed at its pivot; `JOINTS_n`/`WEIGHTS_n` hold the weights;
//! - the root node scales millimetres to metres (`scale` 0.001); joints live under it, and the
//!   inverse bind matrices map mesh space (mm) into joint space (mm, under the scaled root), so a
//!   skinned mesh comes out in metres like the unskinned ones (which are children of the root);
//! - `asset.extras.talkinghead` holds everything glTF has no place for: the parameter table, the
//!   bindings (which morph target each parameter drives and with which gain; the motions of
//!   every joint with their parameter and radians or millimetres per unit), landmarks, regions,
//!   virtual markers and the tongue-volume root vertex. See [`schema`].

pub mod anim;
mod document;
mod gl;
mod glb;
mod read;
pub mod schema;
mod write;

pub(crate) use write::gltf_mesh;

use std::path::Path;

pub use read::from_glb;
pub use write::to_glb;

use super::Model;
use crate::error::{Error, Result};

/// Splits GLB bytes into the JSON text and the BIN chunk (for the avatar import); errors say
/// which part of the container is wrong, with byte offsets.
pub(crate) fn unpack_glb(bytes: &[u8]) -> std::result::Result<(&str, &[u8]), String> {
    glb::unpack(bytes)
}

/// Packs a JSON document and a binary buffer into GLB bytes (for the sample avatar).
pub(crate) fn pack_glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    glb::pack(json, bin)
}

/// Writes `model` to `path` as a `.glb` file.
pub fn write_glb(model: &Model, path: &Path) -> Result<()> {
    let bytes = to_glb(model)?;
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// Reads a `.glb` model file written by [`write_glb`] (or by any tool that keeps its extras).
pub fn read_glb(path: &Path) -> Result<Model> {
    let bytes = crate::limits::read_binary_file(path)?;
    from_glb(&bytes, &path.display().to_string())
}

#[cfg(test)]
pub(crate) mod tests;
