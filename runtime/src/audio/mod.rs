//! Audio: WAV I/O, device playback on the presented-sample clock, virtual clocks, the A/V
//! offset report and acoustic closure detection.
//!
//! Audio time is the master clock: `t = 0` is the first sample of the utterance, and frame `i`
//! of a dump shows `t = i / fps`. Live playback reads the clock from the device's presented
//! sample ([`Playback::time`]); with no device a [`VirtualClock`] stands in.

pub mod clock;
pub mod closure;
pub mod playback;
pub mod report;
pub mod wav;

pub use clock::{Clock, VirtualClock};
pub use closure::{find_closures, Closure, ClosureOptions};
pub use playback::Playback;
pub use report::OffsetReport;
pub use wav::{Audio, WavFormat};
