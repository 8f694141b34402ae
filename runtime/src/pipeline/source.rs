//! What gives a head's parameters at time `t`: the [`ParamSource`] trait and its
//! implementations for the streaming phoneme timeline ([`Stream`]), the batch evaluator
//! ([`Evaluator`]), a fitted track ([`Player`]) and a closure ([`FnSource`]; the C ABI's
//! callback source is one).
//!
//! A source works in two steps so that layers can go between them: [`ParamSource::eval`]
//! writes the unconstrained values, [`ParamSource::constrain`] applies what must win over any
//! layer (the mapping's post-blend constraints: closures for /p b m/, contact). See
//! [`super::Stack::params`] for the order.

use crate::coart::{Evaluator, Stream};
use crate::track::Player;

/// A source of parameter vectors over time (model order; one value per model parameter).
pub trait ParamSource: Send {
    /// Writes the values at `t` seconds into `out`, before constraints. `out` holds the
    /// model's neutral values on entry; a source leaves the parameters it does not drive.
    fn eval(&self, t: f64, out: &mut [f32]);
    /// Applies the source's constraints at `t` to `out` (after every layer). None by default.
    fn constrain(&self, _t: f64, _out: &mut [f32]) {}
    /// The end of what the source holds, seconds: a source lasts until its last sample ends
    /// (see [`super::frame_count`] for the frames this gives).
    fn end(&self) -> f64;
    /// The latest time no later input can change (`+∞` for a source that is complete).
    fn horizon(&self) -> f64 {
        f64::INFINITY
    }
}

impl ParamSource for Stream {
    fn eval(&self, t: f64, out: &mut [f32]) {
        self.eval_blend(t, out);
    }
    fn constrain(&self, t: f64, out: &mut [f32]) {
        Stream::constrain(self, t, out);
    }
    /// The stream does not know its pushed end; a head tracks it (see [`crate::Head::end`]).
    fn end(&self) -> f64 {
        0.0
    }
    fn horizon(&self) -> f64 {
        Stream::horizon(self)
    }
}

impl ParamSource for Evaluator {
    fn eval(&self, t: f64, out: &mut [f32]) {
        self.eval_blend(t, out);
    }
    fn constrain(&self, t: f64, out: &mut [f32]) {
        Evaluator::constrain(self, t, out);
    }
    fn end(&self) -> f64 {
        Evaluator::end(self)
    }
}

impl ParamSource for Player {
    fn eval(&self, t: f64, out: &mut [f32]) {
        self.sample(t, out);
    }
    /// A track of `n` frames at rate `r` from `start` lasts to `start + n / r`: its last
    /// frame is shown for one period, so that the track rendered at its own rate gives `n`
    /// frames.
    fn end(&self) -> f64 {
        self.track().span_end()
    }
}

/// A source made of a closure `f(t, out)` and its end.
pub struct FnSource<F> {
    f: F,
    end: f64,
}

impl<F: Fn(f64, &mut [f32]) + Send> FnSource<F> {
    /// A source calling `f(t, out)` (`out` holds the neutral values), lasting to `end` seconds.
    pub fn new(f: F, end: f64) -> FnSource<F> {
        FnSource { f, end }
    }
}

impl<F> std::fmt::Debug for FnSource<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnSource").field("end", &self.end).finish()
    }
}

impl<F: Fn(f64, &mut [f32]) + Send> ParamSource for FnSource<F> {
    fn eval(&self, t: f64, out: &mut [f32]) {
        (self.f)(t, out);
    }
    fn end(&self) -> f64 {
        self.end
    }
}
