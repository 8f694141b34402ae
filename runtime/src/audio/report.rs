//! The A/V offset report: how far each frame's articulation time was from the audio time
//! presented when the frame was ready.

/// Accumulates `|frame time − presented audio time|` over frames, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OffsetReport {
    /// Frames measured.
    pub frames: u64,
    sum: f64,
    /// Largest absolute offset, seconds.
    pub max_s: f64,
    /// Signed sum, for the mean signed offset.
    signed: f64,
}

impl OffsetReport {
    /// Adds one frame: its articulation time and the presented audio time (offset applied) when
    /// it was ready, seconds. Non-finite values are ignored.
    pub fn add(&mut self, frame_time: f64, presented_time: f64) {
        let d = frame_time - presented_time;
        if !d.is_finite() {
            return;
        }
        self.frames += 1;
        self.sum += d.abs();
        self.signed += d;
        self.max_s = self.max_s.max(d.abs());
    }

    /// Mean absolute offset, seconds (0 with no frames).
    pub fn mean_s(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.sum / self.frames as f64
        }
    }

    /// Mean signed offset (frame − audio), seconds: positive means the frames were ahead.
    pub fn mean_signed_s(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.signed / self.frames as f64
        }
    }
}

impl std::fmt::Display for OffsetReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "A/V offset over {} frames: mean |frame − audio| {:.1} ms, largest {:.1} ms (mean signed {:+.1} ms)",
            self.frames,
            self.mean_s() * 1e3,
            self.max_s * 1e3,
            self.mean_signed_s() * 1e3
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_largest() {
        let mut r = OffsetReport::default();
        r.add(1.0, 1.01);
        r.add(2.0, 1.97);
        r.add(f64::NAN, 1.0);
        assert_eq!(r.frames, 2);
        assert!((r.mean_s() - 0.02).abs() < 1e-9);
        assert!((r.max_s - 0.03).abs() < 1e-9);
        assert!((r.mean_signed_s() - 0.01).abs() < 1e-9);
        assert!(r.to_string().contains("largest 30.0 ms"));
    }
}
