//! The batch evaluator: a mapping, a model's parameters, and a whole [`Timeline`].

use std::collections::HashMap;

use super::compiled::{Compiled, Fallback, ParamMap, Seg};
use super::mapping::{Mapping, MAX_PARAMETERS};
use crate::error::Result;
use crate::model::Model;
use crate::phoneme::Timeline;

/// Evaluates the parameter frame `y(t)` of a timeline under a mapping (Cohen–Massaro blend,
/// truncated at the mapping's threshold, then its constraints), for a model's parameters.
///
/// Mapping parameters are matched to the model's by name; model parameters the mapping lacks
/// stay neutral, mapping parameters the model lacks are ignored ([`Evaluator::unmapped`]).
/// Times are seconds. `eval` allocates nothing and takes `&self`, so one evaluator serves many
/// threads.
#[derive(Debug, Clone)]
pub struct Evaluator {
    compiled: Compiled,
    map: ParamMap,
    segs: Vec<Seg>,
    end: f64,
    fallbacks: Vec<Fallback>,
    unmapped: Vec<String>,
}

impl Evaluator {
    /// An evaluator for `model`'s parameters with an empty timeline (rest everywhere).
    pub fn new(mapping: &Mapping, model: &Model) -> Result<Evaluator> {
        Evaluator::for_parameters(mapping, &model.parameter_names(), model.neutral_values())
    }

    /// An evaluator writing frames over `names` (with `neutral` values for parameters the
    /// mapping lacks).
    pub fn for_parameters(mapping: &Mapping, names: &[&str], neutral: Vec<f32>) -> Result<Self> {
        let map = ParamMap::new(mapping, names, neutral)?;
        let unmapped = mapping
            .parameters
            .iter()
            .filter(|p| !names.contains(&p.as_str()))
            .cloned()
            .collect();
        Ok(Evaluator {
            compiled: Compiled::new(mapping),
            map,
            segs: Vec::new(),
            end: 0.0,
            fallbacks: Vec::new(),
            unmapped,
        })
    }

    /// An evaluator over the mapping's own parameters (neutral 0).
    pub fn for_mapping(mapping: &Mapping) -> Result<Evaluator> {
        let names: Vec<&str> = mapping.parameters.iter().map(String::as_str).collect();
        let n = names.len();
        Evaluator::for_parameters(mapping, &names, vec![0.0; n])
    }

    /// Replaces the timeline. Symbols the mapping lacks fall back by features (see
    /// [`Evaluator::fallbacks`]).
    pub fn set_timeline(&mut self, timeline: &Timeline) {
        self.segs.clear();
        let mut cache = HashMap::new();
        self.fallbacks.clear();
        for s in timeline.segments() {
            self.compiled
                .compile_segment(s, &mut cache, &mut self.fallbacks, &mut self.segs);
        }
        self.end = timeline.end();
    }

    /// Builder form of [`Evaluator::set_timeline`].
    pub fn with_timeline(mut self, timeline: &Timeline) -> Evaluator {
        self.set_timeline(timeline);
        self
    }

    /// Writes `y(t)` into `out` (one value per output parameter; a shorter `out` gets the first
    /// values, a longer one is left untouched beyond).
    pub fn eval(&self, t: f64, out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        self.compiled.eval(&self.segs, t, &mut frame);
        self.map.scatter(&frame, out);
    }

    /// Like [`Evaluator::eval`], with `offset` (one value per output parameter) added to the
    /// blended targets before the constraints apply: variation that still closes the lips for
    /// /p/ (the simulator's speaker uses it).
    pub fn eval_offset(&self, t: f64, offset: &[f32], out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        let mut off = [0.0f32; MAX_PARAMETERS];
        for (mp, o) in self.map.to_out.iter().enumerate().take(MAX_PARAMETERS) {
            if let Some(v) = o.and_then(|i| offset.get(i)) {
                off[mp] = *v;
            }
        }
        self.compiled
            .eval_offset(&self.segs, t, Some(&off[..self.compiled.np]), &mut frame);
        self.map.scatter(&frame, out);
    }

    /// The blend of [`Evaluator::eval`] without the post-blend constraints (model order), for
    /// layers to change before [`Evaluator::constrain`].
    pub fn eval_blend(&self, t: f64, out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        self.compiled.blend(&self.segs, t, None, &mut frame);
        self.map.scatter(&frame, out);
    }

    /// Applies the post-blend constraints at `t` to `out` (model order): `eval_blend` then
    /// `constrain` equals [`Evaluator::eval`].
    pub fn constrain(&self, t: f64, out: &mut [f32]) {
        self.map
            .constrain_model_order(out, |f| self.compiled.constrain(&self.segs, t, f));
    }

    /// Like [`Evaluator::eval`] but in the mapping's parameter order.
    pub fn eval_mapping_order(&self, t: f64, out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        self.compiled.eval(&self.segs, t, &mut frame);
        let n = out.len().min(self.compiled.np);
        out[..n].copy_from_slice(&frame[..n]);
    }

    /// Number of output parameters.
    pub fn parameter_count(&self) -> usize {
        self.map.neutral.len()
    }

    /// How far a segment's influence reaches from its centre, seconds: the look-ahead of the
    /// streaming mode (dominance truncated at the mapping's threshold, constraint windows).
    pub fn lookahead(&self) -> f64 {
        self.compiled.ahead
    }

    /// End of the timeline, seconds.
    pub fn end(&self) -> f64 {
        self.end
    }

    /// Symbols of the timeline the mapping did not have, each once, with what was used.
    pub fn fallbacks(&self) -> &[Fallback] {
        &self.fallbacks
    }

    /// Mapping parameters the output parameters lack.
    pub fn unmapped(&self) -> &[String] {
        &self.unmapped
    }
}
