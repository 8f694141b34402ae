//! Clocks: the time, in seconds of audio, that the listener is hearing now.
//!
//! [`Playback`](super::Playback) is the audio clock (the device's presented sample);
//! [`VirtualClock`] is the wall clock from a start instant, used when there is no audio device
//! and in tests. Both add a user offset (`--av-offset-ms`): the frame rendered for presented
//! audio time `t` shows the articulation at `t + offset`, so a positive offset makes the lips
//! lead the sound, a negative one makes them lag.

use std::time::Instant;

/// A source of presented audio time.
pub trait Clock {
    /// Presented audio time plus the offset, seconds (may be negative before playback starts).
    fn time(&self) -> f64;
}

/// Wall-clock time since [`VirtualClock::start`], plus an offset, seconds.
#[derive(Debug, Clone, Copy)]
pub struct VirtualClock {
    start: Instant,
    offset_s: f64,
}

impl VirtualClock {
    /// A clock reading `offset_s` now and advancing in real time.
    pub fn start(offset_s: f64) -> VirtualClock {
        VirtualClock {
            start: Instant::now(),
            offset_s: if offset_s.is_finite() { offset_s } else { 0.0 },
        }
    }
}

impl Clock for VirtualClock {
    fn time(&self) -> f64 {
        self.start.elapsed().as_secs_f64() + self.offset_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_clock_advances_from_its_offset() {
        let c = VirtualClock::start(-0.5);
        let a = c.time();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let b = c.time();
        assert!((-0.5..-0.45).contains(&a), "{a}");
        assert!(b - a >= 0.019 && b - a < 0.5, "{a} {b}");
        assert!(VirtualClock::start(f64::NAN).time() < 0.1);
    }
}
