//! The frame-dump driver lives in [`crate::pipeline`]; these names stay for callers of
//! `render::dump`.

pub use crate::pipeline::driver::{dump, frame_count, DumpStats};
