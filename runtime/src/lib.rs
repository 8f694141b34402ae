//! talkinghead: an embeddable talking-head synthesis runtime.
//!
//! A parametric 3D face and tongue (the articulatory model of Beskow, Engwall & Granström,
//! "Resynthesis of facial and intraoral articulation from simultaneous measurements") that a
//! program drives with phonemes or fitted trajectories, deforms at frame rate and renders
//! offscreen.
//!
//! Start with [`Model::default_head`], deform it with [`Model::deform`] into a [`Pose`]. Drive it
//! from phonemes with a [`Timeline`] (read by [`phoneme::read_file`]) and an [`Evaluator`] over a
//! [`Mapping`] (or live, with a [`Stream`]), or from a fitted [`Track`]; read articulatory
//! [`Measures`] off a pose with a [`MeasureSet`].
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

/// `Debug` for a struct some of whose fields have none (or are too large to print): the
/// struct's name and the fields listed.
macro_rules! debug_fields {
    ($ty:ident { $($field:ident),+ $(,)? }) => {
        impl std::fmt::Debug for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.debug_struct(stringify!($ty))
                    $(.field(stringify!($field), &self.$field))+
                    .finish()
            }
        }
    };
}

pub mod analysis;
pub mod audio;
pub mod behaviour;
pub mod coart;
pub mod error;
pub mod evaluate;
pub mod fit;
pub mod head;
mod json_file;
pub mod limits;
pub mod measures;
pub mod model;
pub mod phoneme;
pub mod pipeline;
pub mod render;
pub mod send;
pub mod track;
pub mod tts;
pub mod weights;

pub use coart::{Evaluator, Mapping, Stream};
pub use error::{DeviceFailure, Error, Result};
pub use head::{Head, Source};
pub use measures::{MeasureSet, Measures};
pub use model::{Material, Mesh, Model, Parameter, Pose};
pub use phoneme::{Segment, Timeline};
pub use track::Track;

/// The crate's version string.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
