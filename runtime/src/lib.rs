//! talkinghead: an embeddable talking-head synthesis runtime.
//!
//! A parametric 3D face and tongue (the articulatory model of Beskow, Engwall & Granström,
//! "Resynthesis of facial and intraoral articulation from simultaneous measurements") that a
//! program drives with phonemes or fitted trajectories, deforms at frame rate and renders
//! offscreen.
//!
//! Start with [`Model::default_head`], deform it with [`Model::deform`] into a [`Pose`].
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

pub mod error;
pub mod model;
pub mod render;

pub use error::{Error, Result};
pub use model::{Material, Mesh, Model, Parameter, Pose};

/// The crate's version string.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
