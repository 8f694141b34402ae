//! The paper's pipeline (sections 4–5): recording readers, a simulated speaker and session,
//! pre-processing, inner-lip estimation (eq. 1–6), the objective (eq. 7–12) on a sparse
//! evaluator with analytic Jacobians, the per-frame optimiser, and the session pipeline.
//!
//! Formats: `docs/recordings.md`.

pub mod c3d;
pub mod corpus;
pub mod formats;
pub mod innerlip;
pub mod labels;
pub mod objective;
pub mod optimiser;
pub mod pipeline;
pub mod preprocess;
pub mod recording;
pub mod report;
pub mod simulate;
pub mod sparse;

pub use formats::{read_ema, read_markers, EmaFormat, EmaOptions};
pub use objective::{Distance, Objective, Target, Weights};
pub use optimiser::{FrameFit, Optimiser, Settings};
pub use pipeline::{Prepared, Recording, Session};
pub use recording::{EmaRecording, MarkerRecording};
pub use sparse::SparseModel;
