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
    /// says which parameters may change (`None`: all that [`Objective::fitted`] allows).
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
            normal_equations(obj, &self.st, targets, y, &self.y_prev, s, &mut h, &mut g);
            // A parameter at a hard limit that the gradient pushes further out stays there this
            // iteration (the active set of bound-constrained Gauss–Newton); the others move.
            let fixed = |a: usize| {
                let (lo, hi) = obj.hard[a];
                free.is_some_and(|f| !f[a])
                    || !obj.fitted.get(a).copied().unwrap_or(true)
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

/// The normal equations `h Δ = −g` of the reweighted surrogate of eq. 12 at `y` (evaluated into
/// `st`): the distances (reweighted, or squared), the volume error, the soft ranges and the
/// smoothness prior towards `y_prev`; `h` symmetric.
#[allow(clippy::too_many_arguments)]
fn normal_equations(
    obj: &Objective,
    st: &SparseState,
    targets: &[Target],
    y: &[f64],
    y_prev: &[f64],
    s: Settings,
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
) {
    let np = y.len();
    let ws = obj.weights.smooth;
    h.fill(0.0);
    g.fill(0.0);
    for (i, t) in targets.iter().enumerate() {
        let Some(r) = Objective::residual(st.q[i], t) else {
            continue;
        };
        let w = match obj.weights.distance {
            Distance::Euclidean => 1.0 / r.length().max(s.distance_floor),
            Distance::Squared => 2.0,
        };
        let jac = &st.dq[i * np..(i + 1) * np];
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
    if obj.weights.volume > 0.0 && st.dvolume.iter().any(|&d| d != 0.0) {
        let dv = st.volume - obj.v_ref;
        let w = obj.weights.volume / dv.abs().max(s.volume_floor);
        for a in 0..np {
            g[a] += w * st.dvolume[a] * dv;
            for b in a..np {
                h[(a, b)] += w * st.dvolume[a] * st.dvolume[b];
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
            g[a] += 2.0 * ws * (y[a] - y_prev[a]);
            h[(a, a)] += 2.0 * ws;
        }
    }
    for a in 0..np {
        for b in 0..a {
            h[(a, b)] = h[(b, a)];
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use glam::{DVec3, Vec3};

    use super::*;
    use crate::fit::objective::Weights;
    use crate::fit::sparse::SparseModel;
    use crate::model::{
        standard_parameters, DisplacementField, Material, Mesh, Model, VirtualMarker,
    };

    /// How parameters 0 and 1 move triangle A (vertices 0–2) and triangle B (3–5): each a
    /// uniform translation, so every marker moves linearly, `q(y) = q0 + J y`.
    pub(crate) const MOVES: [[Vec3; 2]; 2] = [
        [Vec3::new(2.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 0.0)],
        [Vec3::new(1.0, 3.0, 0.0), Vec3::new(1.0, 0.0, -1.0)],
    ];

    /// A model whose two triangles only translate (no joints, no tongue), with the standard
    /// parameter table, of which only the first two move anything; their limits ±5.
    pub(crate) fn linear_model() -> Model {
        let mesh = Mesh::new(
            "plate",
            Material::Other,
            vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(0.0, 8.0, 0.0),
                Vec3::new(0.0, 0.0, 20.0),
                Vec3::new(0.0, 9.0, 20.0),
                Vec3::new(0.0, 0.0, 30.0),
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let mut parameters = standard_parameters();
        for p in &mut parameters[..2] {
            (p.min, p.max, p.hard_min, p.hard_max, p.neutral) = (-5.0, 5.0, -5.0, 5.0, 0.0);
        }
        let displacements = (0..2)
            .map(|k| DisplacementField {
                name: format!("d{k}"),
                param: k,
                mesh: 0,
                vertices: (0..6).collect(),
                deltas: (0..6).map(|v| MOVES[k][v / 3]).collect(),
            })
            .collect();
        Model {
            name: "linear".into(),
            parameters,
            meshes: vec![mesh],
            displacements,
            joints: Vec::new(),
            landmarks: Vec::new(),
            regions: Vec::new(),
            markers: Vec::new(),
            tongue: None,
        }
    }

    /// A marker on each triangle (above it, off its plane), at the rest pose.
    pub(crate) fn linear_markers(model: &Model) -> Vec<VirtualMarker> {
        let rest = model.rest_pose();
        vec![
            VirtualMarker::fit("a", model, &rest, 0, [0, 1, 2], Vec3::new(2.0, 3.0, 1.5)).unwrap(),
            VirtualMarker::fit("b", model, &rest, 0, [3, 4, 5], Vec3::new(1.0, 2.0, 24.0)).unwrap(),
        ]
    }

    /// Squared distances, no volume or range term: eq. 12 is linear least squares.
    fn least_squares(model: &Model) -> (Objective, Vec<DVec3>) {
        let markers = linear_markers(model);
        let y0 = vec![0.0; model.parameters.len()];
        let weights = Weights {
            volume: 0.0,
            range: 0.0,
            distance: Distance::Squared,
            smooth: 0.0,
        };
        let obj = Objective::new(model, SparseModel::new(model, &markers), &y0, weights);
        let rest = model.rest_pose();
        let q0 = markers
            .iter()
            .map(|m| m.position(&rest).as_dvec3())
            .collect();
        (obj, q0)
    }

    fn tight() -> Optimiser {
        Optimiser::new(Settings {
            max_iterations: 100,
            step_tolerance: 1e-12,
            relative_decrease: 1e-14,
            ..Settings::default()
        })
    }

    /// Targets `q0 + J y + e` for a true `y` and a residual `e` the model cannot reach, and the
    /// right-hand side `b = J y + e` of the normal equations.
    fn targets(q0: &[DVec3], y: [f64; 2]) -> (Vec<Target>, [DVec3; 2]) {
        let e = [DVec3::new(0.1, -0.2, 0.05), DVec3::new(-0.1, 0.3, 0.2)];
        let mut b = [DVec3::ZERO; 2];
        for i in 0..2 {
            b[i] = MOVES[0][i].as_dvec3() * y[0] + MOVES[1][i].as_dvec3() * y[1] + e[i];
        }
        let t = (0..2)
            .map(|i| Target {
                p: Some(q0[i] + b[i]),
                planar: false,
            })
            .collect();
        (t, b)
    }

    /// `(JᵀJ, Jᵀb)` of the two moving parameters.
    fn normal_equations(b: &[DVec3; 2]) -> ([[f64; 2]; 2], [f64; 2]) {
        let col = |k: usize, i: usize| MOVES[k][i].as_dvec3();
        let dot = |r: usize, c: usize| (0..2).map(|i| col(r, i).dot(col(c, i))).sum::<f64>();
        let ata = [[dot(0, 0), dot(0, 1)], [dot(1, 0), dot(1, 1)]];
        let atb = [0, 1].map(|r| (0..2).map(|i| col(r, i).dot(b[i])).sum::<f64>());
        (ata, atb)
    }

    #[test]
    fn linear_least_squares_reaches_the_closed_form_answer() {
        let model = linear_model();
        let (obj, q0) = least_squares(&model);
        let (t, b) = targets(&q0, [0.7, -0.4]);
        let (a, r) = normal_equations(&b);
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let want = [
            (a[1][1] * r[0] - a[0][1] * r[1]) / det,
            (a[0][0] * r[1] - a[1][0] * r[0]) / det,
        ];
        let mut free = vec![false; model.parameters.len()];
        free[..2].fill(true);
        let mut y = vec![0.0; model.parameters.len()];
        y[5] = 0.3; // held: not free
        let fit = tight().fit_frame(&obj, &t, &mut y, Some(&free));
        assert!((y[0] - want[0]).abs() < 1e-5, "{} vs {}", y[0], want[0]);
        assert!((y[1] - want[1]).abs() < 1e-5, "{} vs {}", y[1], want[1]);
        assert_eq!(y[5], 0.3);
        for (k, &v) in y.iter().enumerate().skip(2) {
            assert_eq!(v, if k == 5 { 0.3 } else { 0.0 }, "parameter {k} is held");
        }
        // The error at the optimum: Σ |J y* − b|².
        let e: f64 = (0..2)
            .map(|i| {
                (MOVES[0][i].as_dvec3() * want[0] + MOVES[1][i].as_dvec3() * want[1] - b[i])
                    .length_squared()
            })
            .sum();
        assert!((fit.error - e).abs() < 1e-6, "{} vs {e}", fit.error);
        assert!(fit.error > 0.01, "the residual e is not reachable");
    }

    #[test]
    fn a_bound_holds_and_the_rest_is_optimal_on_it() {
        let mut model = linear_model();
        // The unconstrained optimum has y1 near −0.4: a lower limit of −0.2 is active.
        model.parameters[1].hard_min = -0.2;
        let (obj, q0) = least_squares(&model);
        let (t, b) = targets(&q0, [0.7, -0.4]);
        let (a, r) = normal_equations(&b);
        let y1 = obj.hard[1].0; // −0.2 in f32
        let y0 = (r[0] - a[0][1] * y1) / a[0][0];
        let mut free = vec![false; model.parameters.len()];
        free[..2].fill(true);
        let mut y = vec![0.0; model.parameters.len()];
        tight().fit_frame(&obj, &t, &mut y, Some(&free));
        assert!(y[1] >= y1, "below its hard limit: {}", y[1]);
        assert!((y[1] - y1).abs() < 1e-6, "{} vs {y1}", y[1]);
        assert!((y[0] - y0).abs() < 1e-5, "{} vs {y0}", y[0]);
    }
}
