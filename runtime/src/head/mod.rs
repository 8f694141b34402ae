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

use crate::behaviour::{Behaviour, Cues};
use crate::coart::{Mapping, Stream};
use crate::error::{Error, Result};
use crate::measures::{MeasureSet, Measures};
use crate::model::{Model, Pose};
use crate::pipeline::{Layer, ParamSource, Stack};
use crate::render::Renderer;
use crate::track::{Player, Track};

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
}

mod frames;
#[cfg(test)]
pub(crate) mod tests;
mod timeline;
