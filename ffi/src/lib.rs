//! C ABI of the talkinghead runtime.
#![deny(unsafe_op_in_unsafe_fn)]

/// ABI version.
pub const TH_ABI_VERSION: u32 = 1;
