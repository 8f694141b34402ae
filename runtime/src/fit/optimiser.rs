//! Per-frame minimisation of eq. 12: Levenberg–Marquardt on analytic Jacobians, with iteratively
//! reweighted least squares for the sums of distances and of `|V − V_ref|`, values kept within
//! the hard limits (a parameter at a limit that the gradient pushes outwards is held there for
//! the iteration: the active set of bound-constrained Gauss–Newton), warm-started from the
//! previous frames.
//!
//! At the current `y0` every absolute value `|r|` is replaced by `|r|² / (2 ρ)` with
//! `ρ = max(|r(y0)|, floor)`: the surrogate has the gradient of `e` at `y0`, and its Gauss–Newton
//! model is solved with Marquardt damping; a step is kept only when it lowers the true `e`.

use nalgebra::{DMatrix, DVector};

use super::objective::{Distance, Objective, Target};
use super::sparse::SparseState;

/// Stopping rules (explicit tolerances).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Most LM iterations per frame.
    pub max_iterations: usize,
    /// Stop when no parameter moves more than this (parameter units).
    pub step_tolerance: f64,
    /// Stop when an iteration lowers `e` by less than this fraction of it.
    pub relative_decrease: f64,
    /// Smallest `ρ` of the reweighting of a distance, millimetres.
    pub distance_floor: f64,
    /// Smallest `ρ` of the reweighting of the volume error, mm³.
    pub volume_floor: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 15,
            step_tolerance: 1e-4,
            relative_decrease: 3e-3,
            distance_floor: 0.05,
            volume_floor: 1.0,
        }
    }
}

/// The result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameFit {
    /// `e(y)` at the solution.
    pub error: f64,
    /// Mean distance `|q_i − p_i|` over the targets present, millimetres.
    pub mean_residual: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Evaluations of the model (with derivatives), trial steps included.
    pub evaluations: usize,
}

/// A reusable optimiser (holds its work buffers).
#[derive(Debug, Clone)]
pub struct Optimiser {
    /// Stopping rules.
    pub settings: Settings,
    st: SparseState,
    trial: SparseState,
    y_trial: Vec<f64>,
    y_prev: Vec<f64>,
    lambda: f64,
}

impl Optimiser {
    /// An optimiser with `settings`.
    pub fn new(settings: Settings) -> Optimiser {
        Optimiser {
            settings,
            st: SparseState::default(),
            trial: SparseState::default(),
            y_trial: Vec::new(),
            y_prev: Vec::new(),
            lambda: 1e-3,
        }
    }

    /// Minimises `obj` for `targets`, starting from (and writing the result into) `y`. `free`
    /// says which parameters may change (`None`: all).
    pub fn fit_frame(
        &mut self,
        obj: &Objective,
        targets: &[Target],
        y: &mut [f64],
        free: Option<&[bool]>,
    ) -> FrameFit {
        let np = y.len();
        for (v, (lo, hi)) in y.iter_mut().zip(&obj.hard) {
            *v = v.clamp(*lo, *hi);
        }
        self.y_prev.clear();
        self.y_prev.extend_from_slice(y);
        let ws = obj.weights.smooth;
        let prior = |y: &[f64], prev: &[f64]| -> f64 {
            ws * y
                .iter()
                .zip(prev)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        };
        obj.sparse.eval(y, true, &mut self.st);
        let mut evaluations = 1;
        let mut e = obj.value(y, &self.st, targets) + prior(y, &self.y_prev);
        let mut h = DMatrix::<f64>::zeros(np, np);
        let mut g = DVector::<f64>::zeros(np);
        let mut iterations = 0;
        self.lambda = 1e-3;
        let s = self.settings;
        while iterations < s.max_iterations {
            iterations += 1;
            // Normal equations of the reweighted surrogate.
            h.fill(0.0);
            g.fill(0.0);
            for (i, t) in targets.iter().enumerate() {
                let Some(r) = Objective::residual(self.st.q[i], t) else {
                    continue;
                };
                let w = match obj.weights.distance {
                    Distance::Euclidean => 1.0 / r.length().max(s.distance_floor),
                    Distance::Squared => 2.0,
                };
                let jac = &self.st.dq[i * np..(i + 1) * np];
                for a in 0..np {
                    let mut ja = jac[a];
                    if t.planar {
                        ja.x = 0.0;
                    }
                    if ja == glam::DVec3::ZERO {
                        continue;
                    }
                    g[a] += w * ja.dot(r);
                    for b in a..np {
                        h[(a, b)] += w * ja.dot(jac[b]);
                    }
                }
            }
            if obj.weights.volume > 0.0 && self.st.dvolume.iter().any(|&d| d != 0.0) {
                let dv = self.st.volume - obj.v_ref;
                let w = obj.weights.volume / dv.abs().max(s.volume_floor);
                for a in 0..np {
                    g[a] += w * self.st.dvolume[a] * dv;
                    for b in a..np {
                        h[(a, b)] += w * self.st.dvolume[a] * self.st.dvolume[b];
                    }
                }
            }
            for (a, r) in obj.ranges.iter().enumerate() {
                if let Some((lo, hi)) = r {
                    let ex = if y[a] < *lo {
                        y[a] - lo
                    } else if y[a] > *hi {
                        y[a] - hi
                    } else {
                        0.0
                    };
                    let w = 2.0 * obj.weights.range;
                    g[a] += w * ex;
                    if ex != 0.0 {
                        h[(a, a)] += w;
                    }
                }
            }
            if ws > 0.0 {
                for a in 0..np {
                    g[a] += 2.0 * ws * (y[a] - self.y_prev[a]);
                    h[(a, a)] += 2.0 * ws;
                }
            }
            for a in 0..np {
                for b in 0..a {
                    h[(a, b)] = h[(b, a)];
                }
            }
            // A parameter at a hard limit that the gradient pushes further out stays there this
            // iteration (the active set of bound-constrained Gauss–Newton); the others move.
            let fixed = |a: usize| {
                let (lo, hi) = obj.hard[a];
                free.is_some_and(|f| !f[a])
                    || (y[a] <= lo && g[a] > 0.0)
                    || (y[a] >= hi && g[a] < 0.0)
            };
            // Damped steps until one lowers e.
            let mut accepted = false;
            let e_before = e;
            let mut max_step = 0.0f64;
            for _ in 0..8 {
                let mut m = h.clone();
                for a in 0..np {
                    if fixed(a) {
                        for b in 0..np {
                            m[(a, b)] = 0.0;
                            m[(b, a)] = 0.0;
                        }
                        m[(a, a)] = 1.0;
                    } else {
                        m[(a, a)] += self.lambda * (h[(a, a)] + 1e-3);
                    }
                }
                let rhs = DVector::from_fn(np, |a, _| if fixed(a) { 0.0 } else { -g[a] });
                let Some(ch) = m.cholesky() else {
                    self.lambda *= 10.0;
                    continue;
                };
                let step = ch.solve(&rhs);
                self.y_trial.clear();
                max_step = 0.0;
                for a in 0..np {
                    let (lo, hi) = obj.hard[a];
                    let v = (y[a] + step[a]).clamp(lo, hi);
                    max_step = max_step.max((v - y[a]).abs());
                    self.y_trial.push(v);
                }
                obj.sparse.eval(&self.y_trial, true, &mut self.trial);
                evaluations += 1;
                let et = obj.value(&self.y_trial, &self.trial, targets)
                    + prior(&self.y_trial, &self.y_prev);
                if et <= e {
                    e = et;
                    y.copy_from_slice(&self.y_trial);
                    std::mem::swap(&mut self.st, &mut self.trial);
                    self.lambda = (self.lambda / 3.0).max(1e-7);
                    accepted = true;
                    break;
                }
                self.lambda *= 4.0;
                if max_step < s.step_tolerance {
                    break;
                }
            }
            if !accepted
                || max_step < s.step_tolerance
                || e_before - e < s.relative_decrease * e_before
            {
                break;
            }
        }
        let (mut sum, mut n) = (0.0, 0usize);
        for (q, t) in self.st.q.iter().zip(targets) {
            if let Some(r) = Objective::residual(*q, t) {
                sum += r.length();
                n += 1;
            }
        }
        FrameFit {
            error: e,
            mean_residual: if n > 0 { sum / n as f64 } else { 0.0 },
            iterations,
            evaluations,
        }
    }

    /// The marker positions at the last solution, millimetres.
    pub fn markers(&self) -> &[glam::DVec3] {
        &self.st.q
    }
}
