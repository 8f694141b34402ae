//! The built-in default head, generated procedurally and deterministically.

use super::{standard_parameters, Model};

/// Builds the default head.
pub fn build() -> Model {
    Model {
        name: "talkinghead default head".to_string(),
        parameters: standard_parameters(),
        meshes: Vec::new(),
        displacements: Vec::new(),
        joints: Vec::new(),
        landmarks: Vec::new(),
        regions: Vec::new(),
        markers: Vec::new(),
        tongue: None,
    }
}
