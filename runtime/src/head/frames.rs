//! A head's frames: the attached renderer, frames rendered at once or in flight, and the
//! frame driver every front end renders through.

use std::path::Path;

use super::Head;
use crate::audio::Audio;
use crate::error::{Error, Result};
use crate::pipeline::{self, DumpStats};
use crate::render::{FrameSink, Gpu, RenderSettings, Renderer, VideoFormat};

impl Head {
    /// Opens the GPU (or software Vulkan) and attaches a renderer with `settings`, replacing
    /// any earlier one.
    pub fn attach_renderer(&mut self, settings: RenderSettings) -> Result<()> {
        settings.validate()?;
        let gpu = Gpu::new()?;
        self.attach_renderer_on(&gpu, settings)
    }

    /// Attaches a renderer on an open `gpu` (see [`Head::attach_renderer`]).
    pub fn attach_renderer_on(&mut self, gpu: &Gpu, settings: RenderSettings) -> Result<()> {
        settings.validate()?;
        self.renderer = Some(Renderer::new(gpu, &self.model, settings)?);
        self.in_flight.clear();
        Ok(())
    }

    /// Drops the renderer (its GPU memory is freed, frames in flight are dropped).
    pub fn detach_renderer(&mut self) {
        self.renderer = None;
        self.in_flight.clear();
    }

    /// The renderer, if one is attached.
    pub fn renderer(&self) -> Option<&Renderer> {
        self.renderer.as_ref()
    }

    /// The renderer, mutably (to change its view or background).
    pub fn renderer_mut(&mut self) -> Option<&mut Renderer> {
        self.renderer.as_mut()
    }

    /// Renders the head at `t` seconds into `out`: RGBA8 sRGB, rows `stride` bytes apart
    /// (`stride >= width * 4`, `out.len() >= stride * (height - 1) + width * 4`).
    pub fn render_at(&mut self, t: f64, out: &mut [u8], stride: usize) -> Result<()> {
        if self.renderer.is_none() {
            return Err(Error::Invalid("no renderer: attach one first".into()));
        }
        self.pose_at(t)?;
        let Some(r) = self.renderer.as_mut() else {
            return Err(Error::Invalid("no renderer: attach one first".into()));
        };
        let result = r.render(&self.pose, out, stride);
        // The renderer drops frames in flight (oldest first) before it renders.
        let left = r.in_flight();
        while self.in_flight.len() > left {
            self.in_flight.pop_front();
        }
        result
    }

    /// Deforms the head at `t` seconds and queues its frame on the device without waiting, so
    /// that the CPU prepares the next frame while the device renders this one. At most the
    /// renderer's `frames_in_flight` frames wait; receive them in order with
    /// [`Head::receive`].
    pub fn submit_at(&mut self, t: f64) -> Result<()> {
        if self.renderer.is_none() {
            return Err(Error::Invalid("no renderer: attach one first".into()));
        }
        self.pose_at(t)?;
        if let Some(r) = self.renderer.as_mut() {
            r.submit(&self.pose)?;
        }
        self.in_flight.push_back(t);
        Ok(())
    }

    /// Waits for the oldest submitted frame and copies it into `out` (as
    /// [`Head::render_at`]); returns its time, or `None` when no frame is in flight.
    pub fn receive(&mut self, out: &mut [u8], stride: usize) -> Result<Option<f64>> {
        let Some(r) = self.renderer.as_mut() else {
            return Err(Error::Invalid("no renderer: attach one first".into()));
        };
        if self.in_flight.is_empty() {
            return Ok(None);
        }
        let got = r.receive(out, stride);
        let left = r.in_flight();
        let mut t = None;
        while self.in_flight.len() > left {
            t = self.in_flight.pop_front();
        }
        got?;
        Ok(t)
    }

    /// Frames submitted and not yet received.
    pub fn frames_in_flight(&self) -> usize {
        self.in_flight.len()
    }

    /// The number of frames the source gives at `fps` (the one rule of
    /// [`crate::pipeline::driver`]): over `duration` when given, else to the later of
    /// [`Head::end`] and `audio_end`.
    pub fn frame_count(
        &self,
        fps: f64,
        duration: Option<f64>,
        audio_end: Option<f64>,
    ) -> Result<u64> {
        pipeline::check_fps(fps)?;
        let d = pipeline::duration(duration, self.end(), audio_end)?;
        Ok(pipeline::frame_count(d, fps))
    }

    /// Renders `frames` frames at `fps` (frame `i` at `t = i / fps`) with the attached
    /// renderer into `sink` (finished at the end), keeping the renderer's frames in flight;
    /// `progress(done)` after each frame. The one frame driver every front end uses.
    pub fn dump_to(
        &mut self,
        frames: u64,
        fps: f64,
        sink: &mut dyn FrameSink,
        progress: &mut dyn FnMut(u64),
    ) -> Result<DumpStats> {
        pipeline::check_fps(fps)?;
        let Some(mut renderer) = self.renderer.take() else {
            return Err(Error::Invalid("no renderer: attach one first".into()));
        };
        self.in_flight.clear();
        let me = &*self;
        let result = pipeline::dump(
            &mut renderer,
            &me.model,
            frames,
            fps,
            |t, values| me.eval(t, values),
            sink,
            progress,
        );
        self.renderer = Some(renderer);
        result
    }

    /// Renders the source from 0 at `fps` into `out` (any output of
    /// [`crate::render::sink::open_staged_sink_with_alpha`], written under a temporary name and
    /// renamed into place when complete), with a renderer of its own made from `settings`
    /// (an attached one is kept and not used). The frames are [`Head::frame_count`]'s: over
    /// `duration`, else to the later of [`Head::end`] and the WAV's end; `audio` is muxed into
    /// a video container.
    pub fn dump(
        &mut self,
        settings: RenderSettings,
        fps: f64,
        duration: Option<f64>,
        out: &Path,
        audio: Option<&Path>,
    ) -> Result<DumpStats> {
        pipeline::check_fps(fps)?;
        let audio_end = audio
            .map(|wav| Audio::read(wav).map(|a| a.duration()))
            .transpose()?;
        let frames = self.frame_count(fps, duration, audio_end)?;
        settings.validate()?;
        let gpu = Gpu::new()?;
        let format = VideoFormat {
            width: settings.width,
            height: settings.height,
            fps,
        };
        let mut sink =
            crate::render::sink::open_sink_with_alpha(out, format, audio, settings.transparent)?;
        let kept = self.renderer.take();
        let kept_flight = std::mem::take(&mut self.in_flight);
        let result = self
            .attach_renderer_on(&gpu, settings)
            .and_then(|()| self.dump_to(frames, fps, sink.as_mut(), &mut |_| {}));
        self.renderer = kept;
        self.in_flight = kept_flight;
        result
    }
}
