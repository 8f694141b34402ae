//! The fit of one parameter: its unknowns per phone (`T`, `ln α`, `ln θ−`, `ln θ+`), the
//! cost with its normal equations, Levenberg–Marquardt within bounds, the result written back
//! into the mapping.

use std::collections::HashMap;

use super::{Frame, TrainOptions};
use crate::coart::compiled::{Compiled, Seg};
use crate::coart::mapping::Mapping;

const LN_ALPHA: (f64, f64) = (-6.9, 2.3);
const LN_THETA: (f64, f64) = (-0.7, 6.9);
const TARGET: (f64, f64) = (-3.0, 3.0);

/// One parameter's least-squares problem over the training frames.
struct Problem<'a> {
    compiled: &'a Compiled,
    segs: &'a [Vec<Seg>],
    frames: &'a [Frame],
    /// The parameter.
    p: usize,
    /// The slot of each compiled phone that occurs (and of the rest).
    slot_of: HashMap<u32, usize>,
    /// Unknowns: 4 per slot.
    nx: usize,
    /// The initial unknowns, which the regularisation pulls towards.
    x0: Vec<f64>,
    rest_slot: usize,
    expo: Vec<f64>,
    floor: f64,
    lead: f64,
    reg: f64,
    fit_dominance: bool,
}

/// Slot layout: per compiled phone that occurs, 4 unknowns (T, ln α, ln θ−, ln θ+).
pub(super) fn fit_parameter(
    compiled: &Compiled,
    segs: &[Vec<Seg>],
    frames: &[Frame],
    p: usize,
    opts: &TrainOptions,
    mapping: &mut Mapping,
) {
    let (problem, x) = Problem::new(compiled, segs, frames, p, opts);
    let x = problem.solve(x, opts.iterations);
    problem.store(&x, mapping);
}

/// One segment's dominance term at a frame (see `Problem::eval`).
struct Term {
    slot: usize,
    side: usize,
    theta: f64,
    dist: f64,
    d: f64,
}

impl<'a> Problem<'a> {
    /// The slots and the initial unknowns (the compiled mapping's values).
    fn new(
        compiled: &'a Compiled,
        segs: &'a [Vec<Seg>],
        frames: &'a [Frame],
        p: usize,
        opts: &TrainOptions,
    ) -> (Problem<'a>, Vec<f64>) {
        let mut slot_of: HashMap<u32, usize> = HashMap::new();
        for f in frames {
            for s in &segs[f.utt] {
                let n = slot_of.len();
                slot_of.entry(s.phone).or_insert(n);
            }
        }
        let n = slot_of.len();
        slot_of.entry(compiled.rest).or_insert(n);
        let k = slot_of.len();
        let nx = 4 * k;
        let mut x = vec![0.0f64; nx];
        for (&ph, &sl) in &slot_of {
            let c = &compiled.phones[ph as usize];
            x[4 * sl] = f64::from(c.target[p]);
            x[4 * sl + 1] = f64::from(c.alpha[p]).ln();
            x[4 * sl + 2] = f64::from(c.theta_b[p]).ln();
            x[4 * sl + 3] = f64::from(c.theta_a[p]).ln();
        }
        let x0 = x.clone();
        let rest_slot = slot_of[&compiled.rest];
        let expo: Vec<f64> = {
            let mut e = vec![1.0; k];
            for (&ph, &sl) in &slot_of {
                e[sl] = f64::from(compiled.phones[ph as usize].expo[p]);
            }
            e
        };
        let floor = f64::from(compiled.floor);
        let lead = f64::from(compiled.lead[p]);
        let reg = opts.regularisation.max(0.0);
        (
            Problem {
                compiled,
                segs,
                frames,
                p,
                slot_of,
                nx,
                x0,
                rest_slot,
                expo,
                floor,
                lead,
                reg,
                fit_dominance: opts.fit_dominance,
            },
            x,
        )
    }

    /// Undershoot: a vowel segment aims at `base + k·T` (k = 1, base = 0 otherwise).
    fn under(&self, s: &Seg) -> (f64, f64) {
        let tau = f64::from(self.compiled.tau[self.p]);
        if tau > 0.0 && self.compiled.phones[s.phone as usize].vowel {
            let k = 1.0 - (-(s.end - s.start) / tau).exp();
            (k, (1.0 - k) * f64::from(self.compiled.toward[self.p]))
        } else {
            (1.0, 0.0)
        }
    }

    /// Whether unknown `i` is fitted (the targets always, the dominance with `fit_dominance`).
    fn active(&self, i: usize) -> bool {
        self.fit_dominance || i % 4 == 0
    }

    /// Cost and (optionally) normal equations at x.
    fn eval(&self, x: &[f64], normal: Option<(&mut Vec<f64>, &mut Vec<f64>)>) -> f64 {
        let (compiled, segs, frames) = (self.compiled, self.segs, self.frames);
        let (slot_of, x0, expo) = (&self.slot_of, &self.x0, &self.expo);
        let (nx, rest_slot, floor, lead, reg) =
            (self.nx, self.rest_slot, self.floor, self.lead, self.reg);
        let under = |s: &Seg| self.under(s);
        let active = |i: usize| self.active(i);
        // A segment's dominance at time t (None where its gate is shut): its slot, the side of
        // its θ unknown (2 before the centre, 3 after), θ, |Δt|^c and the dominance itself.
        let term = |s: &Seg, t: f64| -> Option<Term> {
            let gate = f64::from(compiled.gate(s, t));
            if gate <= 0.0 {
                return None;
            }
            let slot = slot_of[&s.phone];
            let dt = t - s.centre + lead;
            let side = if dt < 0.0 { 2 } else { 3 };
            let theta = x[4 * slot + side].exp();
            let dist = dt.abs().powf(expo[slot]);
            let d = gate * (x[4 * slot + 1] - theta * dist).exp();
            Some(Term {
                slot,
                side,
                theta,
                dist,
                d,
            })
        };
        let mut cost = 0.0;
        let mut row = vec![0.0f64; nx];
        let mut touched: Vec<usize> = Vec::new();
        let (mut a, mut g) = match normal {
            Some((a, g)) => {
                a.iter_mut().for_each(|v| *v = 0.0);
                g.iter_mut().for_each(|v| *v = 0.0);
                (Some(a), Some(g))
            }
            None => (None, None),
        };
        for f in frames {
            let ss = &segs[f.utt];
            let lo = ss.partition_point(|s| s.centre < f.t - 1.5);
            let hi = lo + ss[lo..].partition_point(|s| s.centre <= f.t + 1.5);
            let mut num = floor * x[4 * rest_slot];
            let mut den = floor;
            for s in &ss[lo..hi] {
                let Some(tm) = term(s, f.t) else {
                    continue;
                };
                let (k, base) = under(s);
                num += tm.d * (base + k * x[4 * tm.slot]);
                den += tm.d;
            }
            let y = num / den;
            let r = y - f.y;
            cost += r * r;
            let (Some(a), Some(g)) = (a.as_deref_mut(), g.as_deref_mut()) else {
                continue;
            };
            for &i in &touched {
                row[i] = 0.0;
            }
            touched.clear();
            let mut add = |i: usize, v: f64, row: &mut Vec<f64>| {
                if row[i] == 0.0 {
                    touched.push(i);
                }
                row[i] += v;
            };
            add(4 * rest_slot, floor / den, &mut row);
            for s in &ss[lo..hi] {
                let Some(Term {
                    slot: sl,
                    side,
                    theta,
                    dist,
                    d,
                }) = term(s, f.t)
                else {
                    continue;
                };
                let (k, base) = under(s);
                let dy_dd = (base + k * x[4 * sl] - y) / den;
                add(4 * sl, k * d / den, &mut row);
                add(4 * sl + 1, dy_dd * d, &mut row);
                add(4 * sl + side, dy_dd * d * (-theta * dist), &mut row);
            }
            touched.retain(|&i| active(i));
            for &i in &touched {
                g[i] += row[i] * r;
                for &j in &touched {
                    a[i * nx + j] += row[i] * row[j];
                }
            }
        }
        for i in 0..nx {
            let dx = x[i] - x0[i];
            cost += reg * dx * dx;
            if let (Some(a), Some(g)) = (a.as_deref_mut(), g.as_deref_mut()) {
                if active(i) {
                    a[i * nx + i] += reg;
                    g[i] += reg * dx;
                }
            }
        }
        cost
    }

    /// Levenberg–Marquardt from `x` within the bounds, at most `iterations` steps.
    fn solve(&self, mut x: Vec<f64>, iterations: usize) -> Vec<f64> {
        let nx = self.nx;
        let active = |i: usize| self.active(i);
        let eval = |x: &[f64], normal: Option<(&mut Vec<f64>, &mut Vec<f64>)>| self.eval(x, normal);
        let mut a = vec![0.0f64; nx * nx];
        let mut g = vec![0.0f64; nx];
        let mut mu = 1e-3;
        let mut cost = eval(&x, Some((&mut a, &mut g)));
        for _ in 0..iterations {
            let mut m = a.clone();
            for i in 0..nx {
                m[i * nx + i] += mu * a[i * nx + i].max(1e-9) + 1e-12;
            }
            let Some(step) = cholesky_solve(&m, &g, nx) else {
                mu *= 10.0;
                continue;
            };
            let mut trial = x.clone();
            for i in 0..nx {
                if !active(i) {
                    continue;
                }
                let (lo, hi) = match i % 4 {
                    0 => TARGET,
                    1 => LN_ALPHA,
                    _ => LN_THETA,
                };
                trial[i] = (x[i] - step[i]).clamp(lo, hi);
            }
            let c = eval(&trial, None);
            if c < cost {
                x = trial;
                mu = (mu / 3.0).max(1e-9);
                let prev = cost;
                cost = eval(&x, Some((&mut a, &mut g)));
                if prev - cost < 1e-12 * prev.max(1e-30) {
                    break;
                }
            } else {
                mu *= 4.0;
                if mu > 1e8 {
                    break;
                }
            }
        }
        x
    }

    /// Writes the fitted unknowns into `mapping` (phones it lacks skipped).
    fn store(&self, x: &[f64], mapping: &mut Mapping) {
        let (compiled, p) = (self.compiled, self.p);
        for (&ph, &sl) in &self.slot_of {
            let name = &compiled.names[ph as usize];
            let e = if ph == compiled.rest {
                &mut mapping.rest
            } else {
                match mapping.phones.get_mut(name) {
                    Some(e) => e,
                    None => continue,
                }
            };
            e.target[p] = x[4 * sl] as f32;
            e.alpha[p] = x[4 * sl + 1].exp() as f32;
            e.theta_before[p] = x[4 * sl + 2].exp() as f32;
            e.theta_after[p] = x[4 * sl + 3].exp() as f32;
        }
    }
}

/// Solves `m x = b` for symmetric positive definite `m` (n×n, row-major); `None` if it is not.
fn cholesky_solve(m: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0f64; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    Some(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_known_system() {
        let m = [4.0, 2.0, 2.0, 3.0];
        let x = cholesky_solve(&m, &[2.0, 1.0], 2).unwrap();
        assert!((x[0] - 0.5).abs() < 1e-12 && x[1].abs() < 1e-12);
        assert!(cholesky_solve(&[1.0, 2.0, 2.0, 1.0], &[1.0, 1.0], 2).is_none());
    }
}
