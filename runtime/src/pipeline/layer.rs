//! Layers over a parameter source, applied in order between the source's blend and its
//! constraints: additive [`Offset`]s, [`Override`]s with a weight, both under an [`Envelope`]
//! (start, end, fades), and generators with their own state ([`FnLayer`], or any type
//! implementing [`Layer`]: blinks, gaze, moods).
//!
//! The order of one frame (see [`Stack::params`]):
//!
//! ```text
//! neutral values ─> source.eval(t) ─> layer 1 ─> … ─> layer n ─> source.constrain(t)
//! ```
//!
//! so that a layer moves the face freely, and the speech's closures (lips closed for /p b m/,
//! the tongue's contact) still win where the mapping's constraints hold.

use super::source::ParamSource;
use crate::error::{Error, Result};
use crate::model::Model;

/// One layer of a [`Stack`]: changes a parameter vector (model order) at `t` seconds.
pub trait Layer: Send {
    /// The layer's name (unique in a stack; used to replace or remove it).
    fn name(&self) -> &str;
    /// Changes `out`, the values at `t` so far (the source's blend and the layers below).
    fn apply(&self, t: f64, out: &mut [f32]);
    /// Moves the layer's own state (a generator's schedule) to `t`: times before `t` will not
    /// be asked again. Nothing by default.
    fn advance(&mut self, _t: f64) {}
}

/// When a layer acts and how strongly: 0 before `start`, rising linearly to 1 over `fade_in`,
/// 1 until `end`, falling to 0 over `fade_out` after it. Seconds; `end` may be `+∞`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Onset, seconds (may be `−∞`).
    pub start: f64,
    /// End of the full-strength span, seconds (may be `+∞`).
    pub end: f64,
    /// Rise time after `start`, seconds (≥ 0).
    pub fade_in: f64,
    /// Fall time after `end`, seconds (≥ 0).
    pub fade_out: f64,
}

impl Envelope {
    /// Always at full strength.
    pub const ALWAYS: Envelope = Envelope {
        start: f64::NEG_INFINITY,
        end: f64::INFINITY,
        fade_in: 0.0,
        fade_out: 0.0,
    };

    /// Checks the envelope: no NaN, `start <= end`, fades finite and ≥ 0.
    pub fn validate(&self) -> Result<()> {
        let fades = [self.fade_in, self.fade_out];
        if self.start.is_nan()
            || self.end.is_nan()
            || self.start > self.end
            || self.start == f64::INFINITY
            || fades.iter().any(|f| !(f.is_finite() && *f >= 0.0))
        {
            return Err(Error::Invalid(format!(
                "layer envelope {}..{} s with fades {} and {} s: it needs start <= end and \
                 finite fades >= 0",
                self.start, self.end, self.fade_in, self.fade_out
            )));
        }
        Ok(())
    }

    /// The weight at `t`, in [0, 1].
    pub fn weight(&self, t: f64) -> f32 {
        let rise = if t < self.start {
            0.0
        } else if self.fade_in > 0.0 {
            ((t - self.start) / self.fade_in).min(1.0)
        } else {
            1.0
        };
        let fall = if t <= self.end {
            1.0
        } else if self.fade_out > 0.0 {
            (1.0 - (t - self.end) / self.fade_out).max(0.0)
        } else {
            0.0
        };
        (rise * fall) as f32
    }
}

/// The `(index, value)` pairs of `(parameter name, value)`s of `model` (finite values).
fn resolve(model: &Model, values: &[(&str, f32)]) -> Result<Vec<(usize, f32)>> {
    values
        .iter()
        .map(|&(name, v)| {
            if !v.is_finite() {
                return Err(Error::Invalid(format!(
                    "layer value {v} for `{name}` must be finite"
                )));
            }
            Ok((model.param_index(name)?, v))
        })
        .collect()
}

/// Adds values to parameters: `y += w(t) · v`.
#[derive(Debug, Clone, PartialEq)]
pub struct Offset {
    name: String,
    values: Vec<(usize, f32)>,
    envelope: Envelope,
}

impl Offset {
    /// An offset named `name` adding `value` to each `(parameter, value)` of `model`.
    pub fn new(
        name: &str,
        model: &Model,
        values: &[(&str, f32)],
        envelope: Envelope,
    ) -> Result<Offset> {
        envelope.validate()?;
        let values = resolve(model, values)?;
        Ok(Offset {
            name: name.to_string(),
            values,
            envelope,
        })
    }
}

impl Layer for Offset {
    fn name(&self) -> &str {
        &self.name
    }
    fn apply(&self, t: f64, out: &mut [f32]) {
        let w = self.envelope.weight(t);
        if w == 0.0 {
            return;
        }
        for &(i, v) in &self.values {
            if let Some(y) = out.get_mut(i) {
                *y += w * v;
            }
        }
    }
}

/// Moves parameters towards values: `y += w(t) · weight · (v − y)` (weight 1 at full
/// strength replaces them).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    name: String,
    values: Vec<(usize, f32)>,
    weight: f32,
    envelope: Envelope,
}

impl Override {
    /// An override named `name` pulling each `(parameter, value)` with `weight` in [0, 1].
    pub fn new(
        name: &str,
        model: &Model,
        values: &[(&str, f32)],
        weight: f32,
        envelope: Envelope,
    ) -> Result<Override> {
        envelope.validate()?;
        if !(0.0..=1.0).contains(&weight) {
            return Err(Error::Invalid(format!(
                "override weight {weight} must lie in [0, 1]"
            )));
        }
        let values = resolve(model, values)?;
        Ok(Override {
            name: name.to_string(),
            values,
            weight,
            envelope,
        })
    }
}

impl Layer for Override {
    fn name(&self) -> &str {
        &self.name
    }
    fn apply(&self, t: f64, out: &mut [f32]) {
        let w = self.weight * self.envelope.weight(t);
        if w == 0.0 {
            return;
        }
        for &(i, v) in &self.values {
            if let Some(y) = out.get_mut(i) {
                *y += w * (v - *y);
            }
        }
    }
}

/// A generator layer made of a closure `f(t, out)` (its state lives in the closure).
pub struct FnLayer<F> {
    name: String,
    f: F,
}

impl<F: Fn(f64, &mut [f32]) + Send> FnLayer<F> {
    /// A layer named `name` calling `f`.
    pub fn new(name: &str, f: F) -> FnLayer<F> {
        FnLayer {
            name: name.to_string(),
            f,
        }
    }
}

impl<F: Fn(f64, &mut [f32]) + Send> Layer for FnLayer<F> {
    fn name(&self) -> &str {
        &self.name
    }
    fn apply(&self, t: f64, out: &mut [f32]) {
        (self.f)(t, out);
    }
}

/// Most layers a stack holds.
pub const MAX_LAYERS: usize = 256;

/// An ordered stack of layers (bottom first).
#[derive(Default)]
pub struct Stack {
    layers: Vec<Box<dyn Layer>>,
}

impl std::fmt::Debug for Stack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list()
            .entries(self.layers.iter().map(|l| l.name()))
            .finish()
    }
}

impl Stack {
    /// An empty stack.
    pub fn new() -> Stack {
        Stack::default()
    }

    /// Puts `layer` on top, or in the place of the layer of the same name.
    pub fn push(&mut self, layer: Box<dyn Layer>) -> Result<()> {
        if let Some(l) = self.layers.iter_mut().find(|l| l.name() == layer.name()) {
            *l = layer;
            return Ok(());
        }
        if self.layers.len() >= MAX_LAYERS {
            return Err(Error::Invalid(format!(
                "a head holds at most {MAX_LAYERS} layers"
            )));
        }
        self.layers.push(layer);
        Ok(())
    }

    /// Removes the layer named `name`; returns whether there was one.
    pub fn remove(&mut self, name: &str) -> bool {
        let n = self.layers.len();
        self.layers.retain(|l| l.name() != name);
        self.layers.len() != n
    }

    /// Removes every layer.
    pub fn clear(&mut self) {
        self.layers.clear();
    }

    /// Number of layers.
    pub fn len(&self) -> usize {
        self.layers.len()
    }

    /// Whether the stack is empty.
    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }

    /// Layer names, bottom first.
    pub fn names(&self) -> Vec<&str> {
        self.layers.iter().map(|l| l.name()).collect()
    }

    /// Applies every layer, bottom first.
    pub fn apply(&self, t: f64, out: &mut [f32]) {
        for l in &self.layers {
            l.apply(t, out);
        }
    }

    /// Moves every layer's state to `t`.
    pub fn advance(&mut self, t: f64) {
        for l in &mut self.layers {
            l.advance(t);
        }
    }

    /// One frame's parameters: `out` set to `neutral`, the source's blend, the layers, then
    /// the source's constraints.
    pub fn params(&self, source: &dyn ParamSource, neutral: &[f32], t: f64, out: &mut [f32]) {
        self.params_with(source, neutral, t, out, |_, _| {});
    }

    /// [`Stack::params`] with `under(t, out)` (a head's behaviour layer) applied after the
    /// source's blend and before the stack's layers: neutral → source → `under` → layers →
    /// constraints.
    pub fn params_with(
        &self,
        source: &dyn ParamSource,
        neutral: &[f32],
        t: f64,
        out: &mut [f32],
        under: impl Fn(f64, &mut [f32]),
    ) {
        let n = out.len().min(neutral.len());
        out[..n].copy_from_slice(&neutral[..n]);
        source.eval(t, out);
        under(t, out);
        self.apply(t, out);
        source.constrain(t, out);
    }
}

/// Parses a command-line layer `NAME=VALUE` (a constant offset) or `NAME=VALUE@START:END`
/// (an offset from `START` to `END` seconds with 50 ms fades), returning the parameter, the
/// value and the envelope.
pub fn parse_layer_arg(s: &str) -> Result<(String, f32, Envelope)> {
    let bad = |why: &str| {
        Error::Invalid(format!(
            "--layer `{s}`: {why}; use NAME=VALUE or NAME=VALUE@START:END (seconds)"
        ))
    };
    let (name, rest) = s.split_once('=').ok_or_else(|| bad("no `=`"))?;
    let (value, span) = match rest.split_once('@') {
        Some((v, span)) => (v, Some(span)),
        None => (rest, None),
    };
    let value: f32 = value
        .trim()
        .parse()
        .map_err(|_| bad("the value is not a number"))?;
    if !value.is_finite() {
        return Err(bad("the value must be finite"));
    }
    let envelope = match span {
        None => Envelope::ALWAYS,
        Some(span) => {
            let (a, b) = span
                .split_once(':')
                .ok_or_else(|| bad("no `:` in the span"))?;
            let a: f64 = a.trim().parse().map_err(|_| bad("START is not a number"))?;
            let b: f64 = b.trim().parse().map_err(|_| bad("END is not a number"))?;
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(bad("START and END must be finite with START <= END"));
            }
            Envelope {
                start: a,
                end: b,
                fade_in: 0.05,
                fade_out: 0.05,
            }
        }
    };
    Ok((name.trim().to_string(), value, envelope))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coart::{Evaluator, Mapping};
    use crate::phoneme::{Segment, Timeline};

    #[test]
    fn envelopes_rise_hold_and_fall() {
        let e = Envelope {
            start: 1.0,
            end: 2.0,
            fade_in: 0.5,
            fade_out: 1.0,
        };
        assert_eq!(e.weight(0.9), 0.0);
        assert!((e.weight(1.25) - 0.5).abs() < 1e-6);
        assert_eq!(e.weight(1.8), 1.0);
        assert!((e.weight(2.5) - 0.5).abs() < 1e-6);
        assert_eq!(e.weight(3.5), 0.0);
        assert_eq!(Envelope::ALWAYS.weight(-1e9), 1.0);
        assert!(Envelope {
            start: 2.0,
            end: 1.0,
            ..Envelope::ALWAYS
        }
        .validate()
        .is_err());
    }

    #[test]
    fn an_offset_moves_the_lips_and_the_closure_still_closes() {
        let model = Model::default_head();
        let mut tl = Timeline::new();
        for (p, a, b) in [("a", 0.0, 0.2), ("p", 0.2, 0.3), ("a", 0.3, 0.5)] {
            tl.push(Segment::new(p, a, b)).unwrap();
        }
        let ev = Evaluator::new(&Mapping::default_mapping(), &model)
            .unwrap()
            .with_timeline(&tl);
        let neutral = model.neutral_values();
        let n = neutral.len();
        let mut plain = vec![0.0; n];
        let mut stack = Stack::new();
        // Without layers the stack gives exactly the evaluator's values.
        for t in [0.05, 0.25, 0.4] {
            let mut direct = neutral.clone();
            ev.eval(t, &mut direct);
            stack.params(&ev, &neutral, t, &mut plain);
            assert_eq!(plain, direct, "t = {t}");
        }
        let round = model.param_index("lip_rounding").unwrap();
        let jaw = model.param_index("jaw_open").unwrap();
        let values = [("lip_rounding", 0.3), ("jaw_open", 0.4)];
        let offset = Offset::new("r", &model, &values, Envelope::ALWAYS).unwrap();
        stack.push(Box::new(offset)).unwrap();
        let mut layered = vec![0.0; n];
        stack.params(&ev, &neutral, 0.05, &mut layered);
        let mut direct = neutral.clone();
        ev.eval(0.05, &mut direct);
        assert!((layered[round] - direct[round] - 0.3).abs() < 1e-5);
        assert!((layered[jaw] - direct[jaw] - 0.4).abs() < 1e-5);
        // In the middle of /p/ the closure constraint still closes the lips whatever the
        // offset did; the rounding, which it does not bound, keeps its offset.
        let measure = |v: &[f32]| {
            let mut pose = model.rest_pose();
            model.deform(v, &mut pose);
            crate::measures::MeasureSet::new(&model)
                .measure(&pose)
                .lip_aperture_mm
        };
        stack.params(&ev, &neutral, 0.25, &mut layered);
        ev.eval(0.25, &mut direct);
        assert!(
            measure(&layered) < 1.0,
            "lip aperture {} mm",
            measure(&layered)
        );
        assert!((layered[round] - direct[round] - 0.3).abs() < 1e-5);
        // Without the constraints after the layers the same offset opens the lips.
        let unconstrained =
            super::super::FnSource::new(|t, out: &mut [f32]| ev.eval_blend(t, out), 1.0);
        stack.params(&unconstrained, &neutral, 0.25, &mut layered);
        assert!(
            measure(&layered) > 2.0,
            "lip aperture {} mm",
            measure(&layered)
        );
        assert!(stack.remove("r") && stack.is_empty());
    }

    #[test]
    fn layer_arguments_parse_or_say_why() {
        let (n, v, e) = parse_layer_arg("lip_rounding=0.3").unwrap();
        assert_eq!((n.as_str(), v, e), ("lip_rounding", 0.3, Envelope::ALWAYS));
        let (_, _, e) = parse_layer_arg("jaw_open=-0.1@0.5:1.5").unwrap();
        assert_eq!((e.start, e.end), (0.5, 1.5));
        for bad in ["x", "x=nan", "x=1@2:1", "x=1@a:b", "x=inf"] {
            assert!(parse_layer_arg(bad).is_err(), "{bad}");
        }
    }
}
