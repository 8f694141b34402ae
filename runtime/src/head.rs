//! The engine a dialogue system drives: a model, a source of parameters (a streaming phoneme
//! timeline through the coarticulation evaluator, a fitted track, or any
//! [`ParamSource`]), a stack of layers over it (see [`crate::pipeline`]), an optional
//! renderer, and evaluation at any time `t` into parameters, measures, deformed meshes or
//! pixels. Every front end renders through [`Head::dump_to`] (the one frame driver) or
//! [`Head::render_at`] (live).
//!
//! ```no_run
//! use talkinghead::head::Head;
//! # fn main() -> talkinghead::Result<()> {
//! let mut head = Head::new(talkinghead::Model::default_head())?;
//! head.push_phoneme("a", 0.0, 0.12)?;
//! head.push_phoneme("p", 0.12, 0.08)?;
//! let mut y = vec![0.0; head.parameter_count()];
//! head.params_at(0.1, &mut y)?;
//! let pose = head.pose_at(0.15)?; // deformed meshes, millimetres
//! # let _ = pose; Ok(()) }
//! ```
//!
//! Times are seconds on the caller's clock (audio time in a dialogue system). A `Head` is used
//! by one thread at a time; different heads are independent and may run in parallel.

use std::collections::VecDeque;
use std::path::Path;

use crate::audio::Audio;
use crate::behaviour::{Behaviour, Cues};
use crate::coart::{Fallback, Mapping, Stream, OPEN_SEGMENT_S};
use crate::error::{Error, Result};
use crate::measures::{MeasureSet, Measures};
use crate::model::{Model, Pose};
use crate::phoneme::{read_file, ReadOptions, Timeline};
use crate::pipeline::{self, DumpStats, Layer, ParamSource, Stack};
use crate::render::{FrameSink, Gpu, RenderSettings, Renderer, VideoFormat};
use crate::track::{Player, Track};
use crate::tts::{Espeak, EventTiming, Feeder, Markup};

/// Where a head's parameters come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The phoneme timeline, blended by the mapping (Cohen–Massaro).
    Phonemes,
    /// The loaded trajectory file (a fitted track), columns matched to parameters by name.
    Track,
    /// A source set with [`Head::set_custom_source`] (a batch evaluator, a callback).
    Custom,
}

/// A boxed custom source (printed by its end only).
struct Custom(Box<dyn ParamSource>);

impl std::fmt::Debug for Custom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ParamSource(end {})", self.0.end())
    }
}

/// A talking head: model, parameter source, pose and (optionally) a renderer.
#[derive(Debug)]
pub struct Head {
    model: Model,
    mapping: Mapping,
    stream: Stream,
    /// End of the latest pushed segment (open ones counted at [`OPEN_SEGMENT_S`]), seconds.
    stream_end: f64,
    player: Option<Player>,
    custom: Option<Custom>,
    source: Source,
    /// Layers over the source, between its blend and its constraints.
    layers: Stack,
    /// The behaviour layer (blinks, gaze, head motion, brows, moods), under `layers`; none
    /// unless enabled.
    behaviour: Option<Behaviour>,
    /// The speech cues of the phoneme timeline (turns, accents, a question) for `behaviour`.
    cues: Cues,
    neutral: Vec<f32>,
    measures: MeasureSet,
    values: Vec<f32>,
    pose: Pose,
    /// Time and source the pose was computed for (a cache for repeated queries at one `t`).
    posed: Option<(f64, Source, u64)>,
    /// Bumped by every change of the parameter source, so that the cache is never stale.
    generation: u64,
    renderer: Option<Renderer>,
    /// Times of the frames submitted and not yet received, oldest first.
    in_flight: VecDeque<f64>,
}

fn check_time(t: f64, what: &str) -> Result<()> {
    if t.is_finite() {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "{what} {t} must be a finite number of seconds"
        )))
    }
}

impl Head {
    /// A head for `model` (checked with [`Model::validate`]), driven by phonemes through the
    /// default mapping.
    pub fn new(model: Model) -> Result<Head> {
        Head::with_mapping(model, Mapping::default_mapping())
    }

    /// A head for `model` driven through `mapping`.
    pub fn with_mapping(model: Model, mapping: Mapping) -> Result<Head> {
        model.validate()?;
        let stream = Stream::new(&mapping, &model)?;
        let measures = MeasureSet::new(&model);

        let values = model.neutral_values();
        let pose = model.rest_pose();
        Ok(Head {
            model,
            mapping,
            stream,
            stream_end: 0.0,
            player: None,
            custom: None,
            source: Source::Phonemes,
            layers: Stack::new(),
            behaviour: None,
            cues: Cues::new(),
            neutral: values.clone(),
            measures,
            values,
            pose,
            posed: None,
            generation: 0,
            renderer: None,
            in_flight: VecDeque::new(),
        })
    }

    /// A head for the model file at `path`: a talkinghead `.glb`, or a glTF/VRM avatar
    /// imported through the ARKit mapping ([`crate::model::import::load_model_file`]).
    pub fn from_model_file(path: &Path) -> Result<Head> {
        Head::new(crate::model::import::load_model_file(path)?.0)
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The mapping the phoneme source blends with.
    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Number of parameters (the length of every parameter vector).
    pub fn parameter_count(&self) -> usize {
        self.model.parameters.len()
    }

    /// Parameter names, in the order of parameter vectors.
    pub fn parameter_names(&self) -> Vec<&str> {
        self.model.parameter_names()
    }

    fn touched(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        self.posed = None;
    }

    /// Replaces the mapping; the phoneme timeline is cleared (its segments were blended with
    /// the old mapping).
    pub fn set_mapping(&mut self, mapping: Mapping) -> Result<()> {
        let stream = Stream::new(&mapping, &self.model)?;
        self.mapping = mapping;
        self.stream = stream;
        self.stream_end = 0.0;
        self.touched();
        Ok(())
    }

    /// Reads a mapping file and uses it (see [`Head::set_mapping`]).
    pub fn load_mapping(&mut self, path: &Path) -> Result<()> {
        self.set_mapping(Mapping::read(path)?)
    }

    /// Sets the trajectory the [`Source::Track`] source plays (the source is not changed).
    pub fn set_track(&mut self, track: Track) {
        self.player = Some(Player::new(track, &self.model));
        self.touched();
    }

    /// Reads a trajectory file (TSV track) and sets it (see [`Head::set_track`]).
    pub fn load_track(&mut self, path: &Path) -> Result<()> {
        let track = Track::read(path)?;
        if track.is_empty() {
            return Err(Error::Invalid(format!(
                "{}: the track has no frames",
                path.display()
            )));
        }
        self.set_track(track);
        Ok(())
    }

    /// The track, if one is set.
    pub fn track(&self) -> Option<&Track> {
        self.player.as_ref().map(|p| p.track())
    }

    /// Makes `source` the head's parameter source ([`Source::Custom`]): a batch
    /// [`crate::coart::Evaluator`], a callback ([`crate::pipeline::FnSource`]), anything
    /// implementing [`ParamSource`]. Layers and the renderer stay.
    pub fn set_custom_source(&mut self, source: Box<dyn ParamSource>) {
        self.custom = Some(Custom(source));
        self.source = Source::Custom;
        self.touched();
    }

    /// Puts `layer` on top of the stack (or in the place of the layer with its name).
    pub fn push_layer(&mut self, layer: Box<dyn Layer>) -> Result<()> {
        self.layers.push(layer)?;
        self.touched();
        Ok(())
    }

    /// Removes the layer named `name`; returns whether there was one.
    pub fn remove_layer(&mut self, name: &str) -> bool {
        let removed = self.layers.remove(name);
        self.touched();
        removed
    }

    /// Removes every layer.
    pub fn clear_layers(&mut self) {
        self.layers.clear();
        self.touched();
    }

    /// The layers, bottom first.
    pub fn layers(&self) -> &Stack {
        &self.layers
    }

    /// Chooses the parameter source; [`Source::Track`] needs a track, [`Source::Custom`] a
    /// custom source.
    pub fn set_source(&mut self, source: Source) -> Result<()> {
        if source == Source::Track && self.player.is_none() {
            return Err(Error::Invalid(
                "the track source needs a track: load a trajectory file first".into(),
            ));
        }
        if source == Source::Custom && self.custom.is_none() {
            return Err(Error::Invalid(
                "the custom source needs one: set it with set_custom_source first".into(),
            ));
        }
        self.source = source;
        self.touched();
        Ok(())
    }

    /// The current parameter source.
    pub fn source(&self) -> Source {
        self.source
    }

    /// Pushes a phoneme (IPA) with onset and duration, seconds (rules of [`Stream`]).
    pub fn push_phoneme(&mut self, ipa: &str, onset: f64, duration: f64) -> Result<()> {
        self.stream
            .push(ipa, onset, duration)
            .map_err(|r| Error::Invalid(format!("phoneme `{ipa}` at {onset} s: {r}")))?;
        self.cues.push(ipa, onset);
        self.cues.push(crate::phoneme::PAUSE, onset + duration);
        self.stream_end = self.stream_end.max(onset + duration);
        self.touched();
        Ok(())
    }

    /// Pushes a phoneme event (IPA, onset only, seconds): it lasts until the next onset.
    pub fn push_event(&mut self, ipa: &str, onset: f64) -> Result<()> {
        self.stream
            .push_onset(ipa, onset)
            .map_err(|r| Error::Invalid(format!("phoneme `{ipa}` at {onset} s: {r}")))?;
        self.cues.push(ipa, onset);
        self.stream_end = self.stream_end.max(onset + OPEN_SEGMENT_S);
        self.touched();
        Ok(())
    }

    /// Ends the utterance at `end` seconds (closing an onset-only phoneme there); every time is
    /// then final. Later pushes are rejected until [`Head::clear`]. An `end` before the newest
    /// onset, and a second finish, are errors.
    pub fn finish(&mut self, end: f64) -> Result<()> {
        check_time(end, "end")?;
        if self.stream.is_finished() {
            return Err(Error::Invalid(
                "the utterance is already finished (clear the head to start a new one)".into(),
            ));
        }
        if let Some(onset) = self.stream.last_onset().filter(|&o| end < o) {
            return Err(Error::Invalid(format!(
                "end {end} s is before the newest onset {onset} s"
            )));
        }
        self.stream.finish(Some(end));
        self.cues.finish(end);
        self.stream_end = self.stream_end.max(end);
        self.touched();
        Ok(())
    }

    /// Reads a label file (`.pho`, `.lab`, `.TextGrid`, `.marks`, `.json`, and the TTS vendors'
    /// timing: docs/tts-timing.md) into a cleared timeline and finishes it.
    pub fn load_phonemes(&mut self, path: &Path) -> Result<()> {
        let timeline = read_file(path, None, &ReadOptions::default())?;
        self.set_timeline(&timeline)
    }

    /// Makes `timeline` the (cleared, then finished) phoneme timeline.
    pub fn set_timeline(&mut self, timeline: &Timeline) -> Result<()> {
        self.clear();
        for s in timeline.segments() {
            self.push_phoneme(&s.phone, s.start, s.end - s.start)?;
        }
        self.finish(timeline.end())
    }

    /// Synthesises `text` with `engine` (its current voice) and makes the utterance the
    /// phoneme timeline: the timeline is cleared, every phoneme event is pushed as it arrives
    /// (`t = 0` at the first sample, with eSpeak NG's event timing), and the timeline is
    /// finished at the audio's end. Returns the audio (mono, at the engine's rate) and the
    /// number of events the timeline rejected. Text with a `<speak` root is SSML
    /// ([`Head::speak_markup`]).
    pub fn speak(&mut self, engine: &mut Espeak, text: &str) -> Result<(Audio, usize)> {
        self.speak_markup(engine, text, Markup::Auto)
    }

    /// [`Head::speak`] with the markup stated: with SSML, eSpeak NG acts on the elements
    /// (`<break>`, `<prosody>`, `<say-as>`) and reads none aloud; malformed SSML is an
    /// [`Error::Invalid`] naming the byte ([`crate::tts::check_ssml`]).
    pub fn speak_markup(
        &mut self,
        engine: &mut Espeak,
        text: &str,
        markup: Markup,
    ) -> Result<(Audio, usize)> {
        if markup.is_ssml(text) {
            crate::tts::check_ssml(text)?;
        }
        self.clear();
        let mut feeder = Feeder::new(EventTiming::default());
        let mut pcm: Vec<i16> = Vec::new();
        let mut rejected = 0;
        let stream = &mut self.stream;
        let cues = &mut self.cues;
        cues.set_question(text.trim_end().ends_with('?'));
        let rate = engine.sample_rate();
        engine.synthesize_markup(text, markup, &mut |samples, events| {
            pcm.extend_from_slice(samples);
            // Stops are placed over the acoustic closures in the audio (tts::timing).
            feeder.push_audio_i16(samples, rate);
            for e in events {
                match feeder.push(stream, &e.ipa, e.time) {
                    Ok(onset) => cues.push(&e.ipa, onset),
                    Err(_) => rejected += 1,
                }
            }
            true
        })?;
        let audio = Audio::from_i16_mono(engine.sample_rate(), &pcm);
        feeder.finish(&mut self.stream, audio.duration());
        self.cues.finish(audio.duration());
        self.cues.weigh_by_energy(&audio.mono(), audio.rate);
        self.stream_end = audio.duration();
        self.touched();
        Ok((audio, rejected))
    }

    /// Makes `stream` (built for this head's mapping and model, e.g. an utterance's finished
    /// stream from [`crate::tts::speak`]) the phoneme timeline, lasting to `end` seconds, and
    /// the source.
    pub fn set_stream(&mut self, stream: Stream, end: f64) -> Result<()> {
        check_time(end, "end")?;
        self.stream = stream;
        self.stream_end = end;
        // A stream keeps no phone names: give its cues with `set_cues`.
        self.cues = Cues::new();
        self.source = Source::Phonemes;
        self.touched();
        Ok(())
    }

    /// Pushes a TTS event through `feeder` (its timing correction) into the timeline, as
    /// [`Feeder::push`] does into a stream (live playback).
    pub fn feed(
        &mut self,
        feeder: &mut Feeder,
        ipa: &str,
        time: f64,
    ) -> std::result::Result<f64, crate::phoneme::Rejected> {
        let r = feeder.push(&mut self.stream, ipa, time);
        if let Ok(onset) = r {
            self.cues.push(ipa, onset);
            self.stream_end = self.stream_end.max(time + OPEN_SEGMENT_S);
        }
        self.touched();
        r
    }

    /// Finishes the fed utterance at `end` seconds ([`Feeder::finish`]).
    pub fn feed_finish(&mut self, feeder: &mut Feeder, end: f64) {
        feeder.finish(&mut self.stream, end);
        self.cues.finish(end);
        self.stream_end = end;
        self.touched();
    }

    /// Empties the phoneme timeline (a new utterance; the clock starts over).
    pub fn clear(&mut self) {
        // The mapping was validated when the stream was first made from it.
        if let Ok(s) = Stream::new(&self.mapping, &self.model) {
            self.stream = s;
        }
        self.cues = Cues::new();
        self.stream_end = 0.0;
        self.touched();
    }

    /// Symbols the mapping did not have, each once, with what was used instead.
    pub fn fallbacks(&self) -> &[Fallback] {
        self.stream.fallbacks()
    }

    /// The latest time, seconds, whose parameters no later push can change: with phonemes the
    /// newest onset minus the look-ahead (`+∞` after [`Head::finish`], `−∞` when empty); with
    /// a track `+∞`.
    pub fn horizon(&self) -> f64 {
        self.active().horizon()
    }

    /// How far ahead of a time the blend reads, seconds (the streaming look-ahead).
    pub fn lookahead(&self) -> f64 {
        self.stream.lookahead()
    }

    /// The end of what the source holds, seconds: the latest pushed segment's end, the end
    /// of the track's span (`start + frames / rate`: its last frame lasts one period), or the
    /// custom source's end.
    pub fn end(&self) -> f64 {
        match self.source {
            Source::Phonemes => self.stream_end,
            _ => self.active().end(),
        }
    }

    /// The source in use.
    fn active(&self) -> &dyn ParamSource {
        match (self.source, &self.player, &self.custom) {
            (Source::Track, Some(p), _) => p,
            (Source::Custom, _, Some(c)) => c.0.as_ref(),
            _ => &self.stream,
        }
    }

    /// Moves the clock to `t`: phonemes that cannot influence times at or after `t` are
    /// dropped, so memory stays bounded. Earlier times are no longer exact.
    pub fn advance(&mut self, t: f64) -> Result<()> {
        check_time(t, "time")?;
        self.stream.advance(t);
        self.layers.advance(t);
        // A cue acts for at most a few seconds after it (aversions 4 s, brows 1.5 s after a
        // refractory look-back of 1.5 s, nods and blinks 1 s).
        self.cues.advance(t, 8.0);
        Ok(())
    }

    /// Writes the parameters at `t` seconds into `out` (length [`Head::parameter_count`]).
    pub fn params_at(&self, t: f64, out: &mut [f32]) -> Result<()> {
        check_time(t, "time")?;
        if out.len() != self.parameter_count() {
            return Err(Error::Invalid(format!(
                "parameter buffer of {} values; the model has {} parameters",
                out.len(),
                self.parameter_count()
            )));
        }
        self.eval(t, out);
        Ok(())
    }

    /// One frame's parameters: neutral → source → behaviour → layers → constraints.
    fn eval(&self, t: f64, out: &mut [f32]) {
        let (b, cues) = (&self.behaviour, &self.cues);
        self.layers
            .params_with(self.active(), &self.neutral, t, out, |t, out| {
                if let Some(b) = b {
                    b.apply(t, cues, out);
                }
            });
    }

    /// Turns the behaviour layer on (blinks, gaze, head motion, brows, moods: see
    /// [`crate::behaviour`]), replacing any earlier one; off by default, so that a head gives
    /// exactly its source and layers until asked.
    pub fn enable_behaviour(&mut self, settings: crate::behaviour::Settings) {
        self.behaviour = Some(Behaviour::new(&self.model, settings));
        self.touched();
    }

    /// Turns the behaviour layer off (its moods and gaze changes are dropped).
    pub fn disable_behaviour(&mut self) {
        self.behaviour = None;
        self.touched();
    }

    /// The behaviour layer, if on.
    pub fn behaviour(&self) -> Option<&Behaviour> {
        self.behaviour.as_ref()
    }

    /// The behaviour layer, mutably (set moods, gaze, settings), turning it on with every
    /// generator off ([`crate::behaviour::Settings::NONE`]: moods and gaze targets only) if
    /// it is off.
    pub fn behaviour_mut(&mut self) -> &mut Behaviour {
        self.touched();
        let model = &self.model;
        self.behaviour
            .get_or_insert_with(|| Behaviour::new(model, crate::behaviour::Settings::NONE))
    }

    /// Replaces the speech cues (for a stream set with [`Head::set_stream`], which keeps no
    /// phone names: build them with [`Cues::from_onsets`]).
    pub fn set_cues(&mut self, cues: Cues) {
        self.cues = cues;
        self.touched();
    }

    /// The speech cues of the phoneme timeline.
    pub fn cues(&self) -> &Cues {
        &self.cues
    }

    /// The model deformed at `t` seconds (positions and normals per mesh, millimetres).
    pub fn pose_at(&mut self, t: f64) -> Result<&Pose> {
        check_time(t, "time")?;
        if self.posed != Some((t, self.source, self.generation)) {
            let mut values = std::mem::take(&mut self.values);
            let r = self.params_at(t, &mut values);
            self.values = values;
            r?;
            self.model.deform(&self.values, &mut self.pose);
            self.posed = Some((t, self.source, self.generation));
        }
        Ok(&self.pose)
    }

    /// The articulatory measures at `t` seconds (NaN where the model lacks their parts).
    pub fn measures_at(&mut self, t: f64) -> Result<Measures> {
        self.pose_at(t)?;
        Ok(self.measures.measure(&self.pose))
    }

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
    /// [`crate::render::sink::open_staged_sink`], written under a temporary name and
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

#[cfg(test)]
#[path = "head_tests.rs"]
mod tests;
