//! The frame-dump driver: deforms, renders and writes a sequence of frames, keeping several
//! frames on the device so that the CPU's deformation and encoding overlap the rendering.

use std::time::Instant;

use super::renderer::Renderer;
use super::sink::FrameSink;
use crate::error::{Error, Result};
use crate::model::{Model, Pose};

/// What a dump did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumpStats {
    /// Frames written to the sink.
    pub frames: u64,
    /// Wall-clock time of the whole dump, seconds.
    pub seconds: f64,
}

impl DumpStats {
    /// Frames per second of wall-clock time.
    pub fn frames_per_second(&self) -> f64 {
        if self.seconds > 0.0 {
            self.frames as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// The number of frames that cover `duration` seconds at `fps`: frame `i` shows `t = i / fps`,
/// and the last frame is the last one with `t < duration` (so 1 s at 60 fps is 60 frames).
pub fn frame_count(duration: f64, fps: f64) -> u64 {
    if !(duration.is_finite() && fps.is_finite()) || duration <= 0.0 || fps <= 0.0 {
        return 0;
    }
    (duration * fps - 1e-9).ceil().max(0.0) as u64
}

/// Renders `frames` frames at `fps` into `sink`. Frame `i` shows `t = i / fps` seconds:
/// `params(t, values)` fills the parameter vector (it starts at the model's neutral values
/// every frame), the model is deformed, and the frame is rendered with `renderer` (made for
/// `model`). `progress(done)` is called after each frame is written. The sink is finished at
/// the end.
pub fn dump<F>(
    renderer: &mut Renderer,
    model: &Model,
    frames: u64,
    fps: f64,
    mut params: F,
    sink: &mut dyn FrameSink,
    progress: &mut dyn FnMut(u64),
) -> Result<DumpStats>
where
    F: FnMut(f64, &mut [f32]),
{
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::Invalid(format!(
            "frame rate {fps} must be a positive number"
        )));
    }
    let start = Instant::now();
    let neutral = model.neutral_values();
    let mut values = neutral.clone();
    let mut pose: Pose = model.rest_pose();
    let stride = renderer.settings().width as usize * 4;
    let mut frame = vec![0u8; renderer.frame_len()];
    let depth = renderer.settings().frames_in_flight;
    // Frames of an earlier use of the renderer are not ours.
    while renderer.in_flight() > 0 {
        renderer.receive(&mut frame, stride)?;
    }
    let mut done = 0u64;
    for i in 0..frames {
        let t = i as f64 / fps;
        values.copy_from_slice(&neutral);
        params(t, &mut values);
        // Runs while the device renders the frames in flight.
        model.deform(&values, &mut pose);
        if renderer.in_flight() >= depth {
            renderer.receive(&mut frame, stride)?;
            sink.write_frame(&frame, stride)?;
            done += 1;
            progress(done);
        }
        renderer.submit(&pose)?;
    }
    while renderer.receive(&mut frame, stride)? {
        sink.write_frame(&frame, stride)?;
        done += 1;
        progress(done);
    }
    sink.finish()?;
    Ok(DumpStats {
        frames: done,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_counts_cover_the_duration() {
        assert_eq!(frame_count(1.0, 60.0), 60);
        assert_eq!(frame_count(1.001, 60.0), 61);
        assert_eq!(frame_count(10.0, 25.0), 250);
        assert_eq!(frame_count(0.0, 25.0), 0);
        assert_eq!(frame_count(f64::NAN, 25.0), 0);
    }
}
