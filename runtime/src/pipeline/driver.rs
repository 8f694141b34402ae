//! The one frame driver: deforms, renders and writes a sequence of frames, keeping several
//! frames on the device so that the CPU's deformation and encoding overlap the rendering.
//! `say`, `render`, `still` and the C ABI's `th_head_dump` all render through [`dump`] (by
//! way of [`crate::Head::dump_to`]); `play` renders on the audio clock through
//! [`crate::Head::render_at`], the same per-frame path.
//!
//! How many frames a source gives, one rule everywhere: frame `i` shows `t = i / fps`, and the
//! frames cover `[0, d)` where `d` is [`duration`]: an explicit duration, else the later of
//! the source's end ([`super::ParamSource::end`]: a track of `n` frames at rate `r` from
//! `start` ends at `start + n / r`, a timeline at its last segment's end) and the audio's end.

use std::sync::mpsc;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::model::{Model, Pose};
use crate::render::readback::RawFrame;
use crate::render::{FrameSink, Renderer};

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

/// The span a render covers, seconds: `explicit` when given, else the later of `source_end`
/// and `audio_end` (the WAV's duration). Errors when it is not a positive finite time.
pub fn duration(explicit: Option<f64>, source_end: f64, audio_end: Option<f64>) -> Result<f64> {
    let d = match explicit {
        Some(d) => d,
        None => source_end.max(audio_end.unwrap_or(f64::NEG_INFINITY)),
    };
    if !(d.is_finite() && d > 0.0) {
        return Err(Error::Invalid(format!(
            "duration {d} s: the input lasts no time, nothing to render (push phonemes or load \
             a track first)"
        )));
    }
    if d > crate::limits::MAX_TIME_S {
        return Err(Error::Invalid(format!(
            "duration {d} s: longer than the {} s (24 h) a render may cover",
            crate::limits::MAX_TIME_S
        )));
    }
    Ok(d)
}

/// The duration of a WAV file, seconds (frames / rate, as [`crate::audio::Audio`] reads it):
/// the one way every front end measures audio.
pub fn wav_duration(path: &std::path::Path) -> Result<f64> {
    Ok(crate::audio::wav::WavHeader::read(path)?.duration())
}

/// Checks a frame rate: finite, in [1, 1000] (below 1 fps no video format writes the rate
/// exactly).
pub fn check_fps(fps: f64) -> Result<()> {
    if !(fps.is_finite() && (1.0..=1000.0).contains(&fps)) {
        return Err(Error::Invalid(format!(
            "frame rate {fps} must lie in [1, 1000]"
        )));
    }
    Ok(())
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
    let stride = renderer.settings().width as usize * 4;
    let frame_len = renderer.frame_len();
    // Frames of an earlier use of the renderer are not ours.
    let mut stale = RawFrame::default();
    while renderer.in_flight() > 0 {
        renderer.receive_raw(&mut stale)?;
    }
    let twin = twin_for(renderer, model, frames);
    // Both devices' frames are finished alike (same settings).
    let post = renderer.post();
    let (to_sink, queued) = mpsc::sync_channel::<RawFrame>(QUEUED);
    let (give_back, returned) = mpsc::channel::<RawFrame>();
    let worker_sink = &mut *sink;
    let (rendered, wrote) = std::thread::scope(|scope| {
        // The CPU's last steps (edge smoothing, YUV conversion, writing) on a thread of
        // their own, in frame order, while this one deforms and the device renders.
        let writer = scope.spawn(move || -> Result<()> {
            let mut frame = vec![0u8; frame_len];
            let mut luma = Vec::new();
            for raw in queued {
                post.finish(&raw, &mut frame, stride, &mut luma);
                worker_sink.write_frame(&frame, stride)?;
                if give_back.send(raw).is_err() {
                    break;
                }
            }
            Ok(())
        });
        let mut out = Written {
            to_sink,
            returned: &returned,
            made: 0,
            written: 0,
            progress: &mut *progress,
        };
        let rendered = render_all(renderer, twin, model, frames, fps, &mut params, &mut out);
        let written = out.written;
        drop(out);
        let wrote = writer
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (rendered.map(|()| written), wrote)
    });
    // The writer's error first: the renderer only saw the queue close.
    wrote?;
    let mut done = rendered?;
    for _ in returned.try_iter() {
        done += 1;
        progress(done);
    }
    sink.finish()?;
    Ok(DumpStats {
        frames: done,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Frames waiting for the writer thread.
const QUEUED: usize = 2;
/// Frame buffers in the loop: the queue, the writer's and the one being read back.
const BUFFERS: usize = QUEUED + 2;

/// The render loop's end of the queue to the writer thread.
struct Written<'a> {
    to_sink: mpsc::SyncSender<RawFrame>,
    returned: &'a mpsc::Receiver<RawFrame>,
    /// Buffers made so far (at most [`BUFFERS`]).
    made: usize,
    /// Frames the writer has written (its buffers returned).
    written: u64,
    progress: &'a mut dyn FnMut(u64),
}

impl Written<'_> {
    /// A buffer to read a frame into: one the writer is done with, else a new one while
    /// fewer than [`BUFFERS`] exist, else the next the writer returns.
    fn buffer(&mut self) -> Result<RawFrame> {
        if let Ok(b) = self.returned.try_recv() {
            return Ok(self.took(b));
        }
        if self.made < BUFFERS {
            self.made += 1;
            return Ok(RawFrame::default());
        }
        match self.returned.recv() {
            Ok(b) => Ok(self.took(b)),
            Err(_) => Err(writer_gone()),
        }
    }

    fn took(&mut self, b: RawFrame) -> RawFrame {
        self.written += 1;
        (self.progress)(self.written);
        b
    }

    fn send(&mut self, raw: RawFrame) -> Result<()> {
        self.to_sink.send(raw).map_err(|_| writer_gone())
    }
}

fn writer_gone() -> Error {
    Error::Render("the frame writer stopped".into())
}

/// Deforms, submits and reads back `frames` frames, queueing each for the writer.
fn render_all<F>(
    renderer: &mut Renderer,
    mut twin: Option<Renderer>,
    model: &Model,
    frames: u64,
    fps: f64,
    params: &mut F,
    out: &mut Written<'_>,
) -> Result<()>
where
    F: FnMut(f64, &mut [f32]),
{
    let neutral = model.neutral_values();
    let mut values = neutral.clone();
    let mut pose: Pose = model.rest_pose();
    let lanes: u64 = if twin.is_some() { 2 } else { 1 };
    let depth = renderer.settings().frames_in_flight;
    let mut done = 0u64;
    for i in 0..frames {
        let t = i as f64 / fps;
        values.copy_from_slice(&neutral);
        params(t, &mut values);
        // Runs while the device renders the frames in flight.
        model.deform(&values, &mut pose);
        // Frame `i` is rendered by lane `i % lanes`; frames are received in order (frame
        // `done` from lane `done % lanes`) until that lane has room.
        let lane = (i % lanes) as usize;
        while lane_of(renderer, twin.as_mut(), lane).in_flight() >= depth {
            let oldest = (done % lanes) as usize;
            let mut raw = out.buffer()?;
            if !lane_of(renderer, twin.as_mut(), oldest).receive_raw(&mut raw)? {
                return Err(Error::Render(format!("frame {done} was never rendered")));
            }
            out.send(raw)?;
            done += 1;
        }
        lane_of(renderer, twin.as_mut(), lane).submit(&pose)?;
    }
    // The rest, oldest first: frame `done` is in lane `done % lanes`.
    while done < frames {
        let lane = lane_of(renderer, twin.as_mut(), (done % lanes) as usize);
        let mut raw = out.buffer()?;
        if !lane.receive_raw(&mut raw)? {
            break;
        }
        out.send(raw)?;
        done += 1;
    }
    Ok(())
}

/// Frames from which a dump on a software rasterizer renders on two devices.
const TWIN_FRAMES: u64 = 120;

/// A second renderer like `renderer` on a device of its own, for a dump of `frames` frames on
/// a software rasterizer (lavapipe): its device works through one command buffer at a time
/// (vertex work and binning on its queue thread, then rasterization on its worker threads,
/// then the copy back), so that a second device rendering every other frame keeps the CPU's
/// cores busy where one device leaves them idle half the time. `None` on a real GPU (which
/// overlaps frames on its own), for short dumps (a second device's setup would cost more
/// than it saves), or when the second device cannot be made (then one renders all).
fn twin_for(renderer: &Renderer, model: &Model, frames: u64) -> Option<Renderer> {
    if frames < TWIN_FRAMES || !renderer.gpu().is_software() {
        return None;
    }
    let gpu = crate::render::Gpu::new().ok()?;
    Renderer::new(&gpu, model, renderer.settings().clone()).ok()
}

fn lane_of<'a>(
    renderer: &'a mut Renderer,
    twin: Option<&'a mut Renderer>,
    lane: usize,
) -> &'a mut Renderer {
    match (lane, twin) {
        (1, Some(t)) => t,
        _ => renderer,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_take_the_later_end_or_the_explicit_one() {
        assert_eq!(duration(None, 1.0, Some(2.0)).unwrap(), 2.0);
        assert_eq!(duration(None, 3.0, Some(2.0)).unwrap(), 3.0);
        assert_eq!(duration(Some(0.5), 3.0, None).unwrap(), 0.5);
        assert!(duration(None, 0.0, None).is_err());
        assert!(duration(None, f64::NAN, None).is_err());
        // A 60-frame track at 60 fps from 0 lasts 1 s: 60 frames at its own rate.
        let mut t = crate::Track::new(vec!["jaw_open".into()], 60.0, 0.0).unwrap();
        for _ in 0..60 {
            t.push_frame(&[0.1]).unwrap();
        }
        assert_eq!(
            frame_count(duration(None, t.span_end(), None).unwrap(), 60.0),
            60
        );
        assert!(check_fps(0.0).is_err() && check_fps(60.0).is_ok());
    }

    #[test]
    fn frame_counts_cover_the_duration() {
        assert_eq!(frame_count(1.0, 60.0), 60);
        assert_eq!(frame_count(1.001, 60.0), 61);
        assert_eq!(frame_count(10.0, 25.0), 250);
        assert_eq!(frame_count(0.0, 25.0), 0);
        assert_eq!(frame_count(f64::NAN, 25.0), 0);
    }

    /// Keeps every frame it is given.
    struct Frames(Vec<Vec<u8>>);

    impl FrameSink for Frames {
        fn write_frame(&mut self, rgba: &[u8], _stride: usize) -> Result<()> {
            self.0.push(rgba.to_vec());
            Ok(())
        }
        fn finish(&mut self) -> Result<()> {
            Ok(())
        }
        fn frames_written(&self) -> u64 {
            self.0.len() as u64
        }
    }

    #[test]
    fn a_dump_on_two_devices_gives_the_frames_in_order() {
        let gpu = crate::render::Gpu::new().expect("a Vulkan adapter (lavapipe)");
        let model = Model::default_head();
        let settings = crate::render::RenderSettings {
            width: 48,
            height: 36,
            samples: 1,
            ..Default::default()
        };
        let mut r = Renderer::new(&gpu, &model, settings).unwrap();
        let jaw = model.param_index("jaw_open").unwrap();
        let frames = TWIN_FRAMES + 3;
        let shape = |t: f64, v: &mut [f32]| v[jaw] = (t * 7.0).sin().abs() as f32;
        let mut sink = Frames(Vec::new());
        let stats = dump(&mut r, &model, frames, 60.0, shape, &mut sink, &mut |_| {}).unwrap();
        assert_eq!(stats.frames, frames);
        assert_eq!(sink.0.len() as u64, frames);
        // Each frame is the one its time gives, rendered alone on the first device.
        let mut pose = model.rest_pose();
        let distinct = sink.0.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(distinct > frames as usize / 2, "{distinct}");
        for i in [0, 1, 2, 61, 62, frames - 2, frames - 1] {
            let mut values = model.neutral_values();
            shape(i as f64 / 60.0, &mut values);
            model.deform(&values, &mut pose);
            let alone = r.render_image(&pose).unwrap();
            assert!(alone.rgba == sink.0[i as usize], "frame {i}");
        }
    }
}
