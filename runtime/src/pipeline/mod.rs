//! The frame pipeline, one for every front end (the CLI, the C ABI):
//!
//! ```text
//! ParamSource (Stream, Evaluator, Player, a callback) ── eval(t) ──┐
//!                                                                  ▼
//!          a head's behaviour layer (crate::behaviour; off unless enabled)
//!                                                                  ▼
//!                           Stack of layers (Offset, Override, generators) in order
//!                                                                  ▼
//!                         the source's constraints (closures, contact) applied last
//!                                                                  ▼
//!     Model::deform ─> Renderer (frames in flight) ─> FrameSink (staged, renamed into place)
//! ```
//!
//! [`source`] is what gives parameters at `t`, [`layer`] what goes over it, [`driver`] the
//! frame loop and the frame-count rule, [`live`] the live loop on the audio clock, [`output`]
//! the staged outputs (temporary file beside the final one, renamed into place when complete;
//! removed on failure or interruption).

pub mod driver;
pub mod layer;
pub mod layer_file;
pub mod live;
pub mod output;
pub mod source;

pub use driver::{check_fps, dump, duration, frame_count, wav_duration, DumpStats};
pub use layer::{parse_layer_arg, Envelope, FnLayer, Layer, Offset, Override, Stack};
pub use layer_file::read_layers;
pub use output::{abandon_pending, refuse_overwrite, Staged};
pub use source::{FnSource, ParamSource};
