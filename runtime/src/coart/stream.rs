//! The streaming timeline: segments pushed as a TTS produces them, evaluated at any time it has
//! context for, with eviction behind the clock so memory stays bounded.
//!
//! Rules (the same [`push_segment`] rule as for files, so a complete stream equals the batch
//! result exactly):
//!
//! - A segment comes with onset and duration ([`Stream::push`]) or with its onset only
//!   ([`Stream::push_onset`]); an onset-only segment lasts until the next onset (or
//!   [`Stream::finish`]). Until then it is evaluated as lasting [`OPEN_SEGMENT_S`].
//! - Overlap: a segment whose onset lies before the previous segment's end cuts that segment at
//!   its onset (the newer wins). A gap becomes a pause.
//! - Late: a segment whose onset is before the previous segment's onset is rejected
//!   ([`Rejected::OutOfOrder`]) and changes nothing. A segment pushed after frames at its time
//!   were already evaluated is accepted; those frames are not revisited.
//! - Horizon: `y(t)` is final for `t ≤ horizon()` = onset of the newest segment − look-ahead
//!   (everything, after `finish`). Later times evaluate with the context there is.
//! - Eviction: [`Stream::advance`] drops segments whose influence ends before the clock;
//!   `y(t)` stays exact for `t ≥ clock`.

use std::collections::HashMap;

use super::compiled::{Compiled, Fallback, ParamMap, Seg};
use super::mapping::{Mapping, MAX_PARAMETERS};
use crate::error::Result;
use crate::model::Model;
use crate::phoneme::timeline::{push_segment, Rejected};
use crate::phoneme::{Segment, PAUSE};

/// Duration assumed for an onset-only segment until the next onset arrives, seconds.
pub const OPEN_SEGMENT_S: f64 = 0.08;
/// Most segments a stream holds ahead of the clock (final segments not yet evicted by
/// [`Stream::advance`]); a push beyond it is rejected. 65,536 segments are over an hour of
/// speech at ~15 phones a second: a client that advances the clock as it plays never meets it.
pub const MAX_PENDING: usize = 65_536;

/// A streaming coarticulation evaluator (see the module documentation for its rules).
#[derive(Debug, Clone)]
pub struct Stream {
    compiled: Compiled,
    map: ParamMap,
    /// Compiled final segments followed by the compiled provisional tail.
    segs: Vec<Seg>,
    n_final: usize,
    /// The last accepted segment (it may still be cut); at most one.
    tail: Vec<Segment>,
    open: Option<(String, f64)>,
    finished: bool,
    clock: f64,
    cache: HashMap<String, u32>,
    fallbacks: Vec<Fallback>,
}

impl Stream {
    /// A stream for `model`'s parameters.
    pub fn new(mapping: &Mapping, model: &Model) -> Result<Stream> {
        Stream::for_parameters(mapping, &model.parameter_names(), model.neutral_values())
    }

    /// A stream writing frames over `names` (see [`super::Evaluator::for_parameters`]).
    pub fn for_parameters(mapping: &Mapping, names: &[&str], neutral: Vec<f32>) -> Result<Self> {
        let map = ParamMap::new(mapping, names, neutral)?;
        Ok(Stream {
            compiled: Compiled::new(mapping),
            map,
            segs: Vec::new(),
            n_final: 0,
            tail: Vec::new(),
            open: None,
            finished: false,
            clock: f64::NEG_INFINITY,
            cache: HashMap::new(),
            fallbacks: Vec::new(),
        })
    }

    /// Pushes a segment with onset and duration (seconds).
    pub fn push(&mut self, phone: &str, onset: f64, duration: f64) -> Result<(), Rejected> {
        if !(onset.is_finite() && duration.is_finite() && duration > 0.0) {
            return Err(Rejected::Malformed(format!(
                "segment `{phone}`: onset {onset} and duration {duration} must be finite, the duration positive"
            )));
        }
        self.check_open(onset)?;
        if let Some((p, o)) = self.open.take() {
            self.accept(Segment::new(&p, o, onset))?;
        }
        self.accept(Segment::new(phone, onset, onset + duration))
    }

    /// Pushes a segment by its onset only; it lasts until the next onset.
    pub fn push_onset(&mut self, phone: &str, onset: f64) -> Result<(), Rejected> {
        if !onset.is_finite() {
            return Err(Rejected::Malformed("non-finite onset".into()));
        }
        self.check_open(onset)?;
        if let Some((p, o)) = self.open.take() {
            if onset > o {
                self.accept(Segment::new(&p, o, onset))?;
            }
        }
        if let Some(last) = self.tail.last() {
            if onset < last.start {
                return Err(Rejected::OutOfOrder {
                    onset,
                    last_onset: last.start,
                });
            }
        }
        self.open = Some((phone.to_string(), onset));
        self.rebuild_tail();
        Ok(())
    }

    /// Ends the stream at `end` (closing an onset-only segment there; `None` gives it
    /// [`OPEN_SEGMENT_S`]); every time is then final.
    pub fn finish(&mut self, end: Option<f64>) {
        if let Some((p, o)) = self.open.take() {
            let e = end.filter(|e| *e > o).unwrap_or(o + OPEN_SEGMENT_S);
            let _ = self.accept(Segment::new(&p, o, e));
        }
        self.finished = true;
        self.rebuild_tail();
        self.n_final = self.segs.len();
    }

    fn check_open(&self, onset: f64) -> Result<(), Rejected> {
        if self.finished {
            return Err(Rejected::Malformed("the stream is finished".into()));
        }
        if self.n_final >= MAX_PENDING {
            return Err(Rejected::Malformed(format!(
                "more than {MAX_PENDING} segments ahead of the clock: advance the clock as playback moves (th_head_advance) so that past segments are dropped"
            )));
        }
        if let Some((_, o)) = &self.open {
            if onset < *o {
                return Err(Rejected::OutOfOrder {
                    onset,
                    last_onset: *o,
                });
            }
        }
        Ok(())
    }

    fn accept(&mut self, seg: Segment) -> Result<(), Rejected> {
        push_segment(&mut self.tail, seg)?;
        // Everything but the last tail segment is final: compile it.
        self.segs.truncate(self.n_final);
        let keep = self.tail.len().saturating_sub(1);
        for s in self.tail.drain(..keep) {
            self.compiled
                .compile_segment(&s, &mut self.cache, &mut self.fallbacks, &mut self.segs);
        }
        self.n_final = self.segs.len();
        self.rebuild_tail();
        Ok(())
    }

    /// Recompiles the provisional part: the last accepted segment and the open one.
    fn rebuild_tail(&mut self) {
        self.segs.truncate(self.n_final);
        let mut provisional: Vec<Segment> = self.tail.clone();
        if let Some((p, o)) = &self.open {
            let _ = push_segment(&mut provisional, Segment::new(p, *o, o + OPEN_SEGMENT_S));
        }
        if self.finished {
            for s in &provisional {
                self.compiled.compile_segment(
                    s,
                    &mut self.cache,
                    &mut self.fallbacks,
                    &mut self.segs,
                );
            }
            self.tail.clear();
            return;
        }
        for s in &provisional {
            self.compiled
                .compile_segment(s, &mut self.cache, &mut self.fallbacks, &mut self.segs);
        }
    }

    /// The latest time whose `y(t)` no later push can change, seconds (`+∞` after finish,
    /// `−∞` before any segment).
    pub fn horizon(&self) -> f64 {
        if self.finished {
            return f64::INFINITY;
        }
        // The open onset is the newest (the tail segment before it is closed at it).
        let newest = self
            .open
            .as_ref()
            .map(|o| o.1)
            .or(self.tail.first().map(|s| s.start));
        match newest {
            Some(t) => t - self.compiled.ahead,
            None => f64::NEG_INFINITY,
        }
    }

    /// Moves the clock to `t` (seconds) and evicts segments that cannot influence `y` at or
    /// after it.
    pub fn advance(&mut self, t: f64) {
        if t.is_nan() || t <= self.clock {
            return;
        }
        self.clock = t;
        let cut = t - self.compiled.reach;
        let n = self.segs[..self.n_final].partition_point(|s| s.centre < cut && s.end < cut);
        // Drain in batches so eviction costs O(1) a segment on average.
        if n > 0 && (n >= 64 || n * 2 >= self.n_final) {
            self.segs.drain(..n);
            self.n_final -= n;
        }
    }

    /// Writes `y(t)` into `out` (one value per output parameter).
    pub fn eval(&self, t: f64, out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        self.compiled.eval(&self.segs, t, &mut frame);
        self.map.scatter(&frame, out);
    }

    /// Whether [`Stream::finish`] was called (and no push is accepted).
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// The newest onset pushed, seconds (`None` before any, or once every segment is final).
    pub fn last_onset(&self) -> Option<f64> {
        self.open
            .as_ref()
            .map(|o| o.1)
            .or(self.tail.last().map(|s| s.start))
    }

    /// The blend without the post-blend constraints (see [`super::Evaluator::eval_blend`]).
    pub fn eval_blend(&self, t: f64, out: &mut [f32]) {
        let mut frame = [0.0f32; MAX_PARAMETERS];
        self.compiled.blend(&self.segs, t, None, &mut frame);
        self.map.scatter(&frame, out);
    }

    /// The post-blend constraints at `t` on `out` (see [`super::Evaluator::constrain`]).
    pub fn constrain(&self, t: f64, out: &mut [f32]) {
        self.map
            .constrain_model_order(out, |f| self.compiled.constrain(&self.segs, t, f));
    }

    /// The look-ahead, seconds (see [`super::Evaluator::lookahead`]).
    pub fn lookahead(&self) -> f64 {
        self.compiled.ahead
    }

    /// Segments held now (final and provisional, after diphthong splitting).
    pub fn held(&self) -> usize {
        self.segs.len()
    }

    /// The clock, seconds.
    pub fn clock(&self) -> f64 {
        self.clock
    }

    /// Symbols the mapping did not have, each once, with what was used.
    pub fn fallbacks(&self) -> &[Fallback] {
        &self.fallbacks
    }

    /// Whether `phone` denotes a pause.
    pub fn is_pause(phone: &str) -> bool {
        Segment::new(phone, 0.0, 1.0).phone == PAUSE
    }
}
