//! The error function of eq. 8–12:
//! `e(y) = Σ_i |q_i(y) − p_i| + w_vol · |V(y) − V_ref| + w_range · Σ_{i∈T} [(a_i − min(y_i, a_i))²
//! + (max(y_i, b_i) − b_i)²]`, with squared distances as an option.

use glam::DVec3;

use super::sparse::{SparseModel, SparseState};
use crate::model::{Model, ParamGroup};

/// Which distance eq. 8 sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distance {
    /// `Σ |q − p|` (the paper's eq. 8), millimetres.
    Euclidean,
    /// `Σ |q − p|²`, square millimetres.
    Squared,
}

/// Weights and options of eq. 12.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// `w_vol` (the paper: 0.001), per cubic millimetre.
    pub volume: f64,
    /// `w_range` (the paper: 1.0).
    pub range: f64,
    /// The distance of eq. 8.
    pub distance: Distance,
    /// `w_smooth`: weight of `Σ_i (y_i − y_i')²`, the squared change of every parameter from
    /// the previous frame's solution `y'` (not in the paper, which fits every frame on its
    /// own: 0 there).
    pub smooth: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            volume: 0.001,
            range: 1.0,
            distance: Distance::Euclidean,
            smooth: 0.0,
        }
    }
}

/// One measured point of a frame: its position (millimetres, model frame) and whether it is
/// midsagittal-only (an EMA coil: only `y` and `z` are compared).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position, or `None` in a gap.
    pub p: Option<DVec3>,
    /// Compare only the midsagittal components.
    pub planar: bool,
}

/// The objective for a model and a marker set; targets change per frame.
#[derive(Debug, Clone)]
pub struct Objective {
    /// The sparse evaluator.
    pub sparse: SparseModel,
    /// Reference tongue volume `V_ref`, mm³.
    pub v_ref: f64,
    /// Weights.
    pub weights: Weights,
    /// Soft interval `[a_i, b_i]` of every parameter in the set `T` (tongue), else `None`.
    pub ranges: Vec<Option<(f64, f64)>>,
    /// Hard limits (the optimiser keeps every value within).
    pub hard: Vec<(f64, f64)>,
    /// Whether fitting may move each parameter: the articulatory ones (and an imported head's
    /// extra shapes), not the expression channels (eyelids, gaze, head rotation, brows, smile),
    /// which the paper's resynthesis does not fit: they stay at their reference values.
    pub fitted: Vec<bool>,
}

impl Objective {
    /// The objective over `sparse`, with `V_ref` from the reference parameters `y_ref`.
    pub fn new(model: &Model, sparse: SparseModel, y_ref: &[f64], weights: Weights) -> Self {
        let mut st = SparseState::default();
        sparse.eval(y_ref, false, &mut st);
        Objective {
            sparse,
            v_ref: st.volume,
            weights,
            ranges: model
                .parameters
                .iter()
                .map(|p| {
                    (p.group == ParamGroup::Tongue).then_some((f64::from(p.min), f64::from(p.max)))
                })
                .collect(),
            hard: model
                .parameters
                .iter()
                .map(|p| (f64::from(p.hard_min), f64::from(p.hard_max)))
                .collect(),
            fitted: model
                .parameters
                .iter()
                .map(|p| p.group != ParamGroup::Expression)
                .collect(),
        }
    }

    /// The residual vector `q_i − p_i` of marker `i` (midsagittal components only when planar).
    pub fn residual(q: DVec3, t: &Target) -> Option<DVec3> {
        let p = t.p?;
        let mut r = q - p;
        if t.planar {
            r.x = 0.0;
        }
        Some(r)
    }

    /// The three terms `(e_fit, e_vol, e_range)` for an evaluated state.
    pub fn terms(&self, y: &[f64], st: &SparseState, targets: &[Target]) -> (f64, f64, f64) {
        let mut fit = 0.0;
        for (q, t) in st.q.iter().zip(targets) {
            if let Some(r) = Objective::residual(*q, t) {
                fit += match self.weights.distance {
                    Distance::Euclidean => r.length(),
                    Distance::Squared => r.length_squared(),
                };
            }
        }
        let vol = (st.volume - self.v_ref).abs();
        let mut range = 0.0;
        for (v, r) in y.iter().zip(&self.ranges) {
            if let Some((a, b)) = r {
                range += (a - v.min(*a)).powi(2) + (v.max(*b) - b).powi(2);
            }
        }
        (fit, vol, range)
    }

    /// `e(y)` of eq. 12 for an evaluated state.
    pub fn value(&self, y: &[f64], st: &SparseState, targets: &[Target]) -> f64 {
        let (f, v, r) = self.terms(y, st, targets);
        f + self.weights.volume * v + self.weights.range * r
    }
}
