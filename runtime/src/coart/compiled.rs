//! A mapping compiled for evaluation: per phone arrays with precomputed truncation reaches,
//! symbol resolution with fallback by features, and segment compilation (diphthongs become two
//! halves). Shared by the batch [`super::Evaluator`] and the [`super::Stream`].

use std::collections::HashMap;

use super::mapping::{Mapping, MAX_HOLD_S};
use crate::error::{Error, Result};
use crate::phoneme::inventory::{self, feature_distance, Features, PAUSE};
use crate::phoneme::Segment;

/// One phone's compiled entry (mapping parameter order).
#[derive(Debug, Clone)]
pub(crate) struct CPhone {
    pub target: Vec<f32>,
    pub alpha: Vec<f32>,
    pub theta_b: Vec<f32>,
    pub theta_a: Vec<f32>,
    pub expo: Vec<f32>,
    /// Reach before/after the centre where `D ≥ threshold`, seconds (negative: never).
    pub reach_b: Vec<f32>,
    pub reach_a: Vec<f32>,
    /// Indices of the constraints on this phone.
    pub constraints: Vec<usize>,
    /// Whether the mapping's undershoot applies (vowels and diphthong halves).
    pub vowel: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct CConstraint {
    pub hold: f32,
    pub ramp: f32,
    /// (mapping parameter, min, max)
    pub bounds: Vec<(usize, f32, f32)>,
}

/// A compiled segment: times in seconds, a compiled phone index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Seg {
    pub start: f64,
    pub end: f64,
    pub centre: f64,
    pub phone: u32,
}

/// A symbol that was not in the mapping, and what it fell back to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fallback {
    /// The symbol as the timeline had it.
    pub symbol: String,
    /// The mapping entry used instead (`_` for the rest target).
    pub used: String,
}

#[derive(Debug, Clone)]
pub(crate) struct Compiled {
    pub np: usize,
    pub phones: Vec<CPhone>,
    pub names: Vec<String>,
    pub index: HashMap<String, u32>,
    pub rest: u32,
    pub constraints: Vec<CConstraint>,
    /// Largest reach of any dominance or constraint window, seconds.
    pub reach: f64,
    /// How far before a segment's onset it can influence `y`, seconds (the look-ahead).
    pub ahead: f64,
    /// The mapping's `lookahead_s`: influence ends this far before an onset.
    pub cut: Option<f32>,
    /// Per parameter, the lead of the dominance centre, seconds.
    pub lead: Vec<f32>,
    /// Per parameter, undershoot time constant (0: none) and reduced position.
    pub tau: Vec<f32>,
    pub toward: Vec<f32>,
    pub floor: f32,
}

/// The look-ahead taper: 1 up to 60 % of the lead `cut` before an onset, a raised cosine down to
/// 0 at `cut`, 0 beyond. `lead` is seconds before the onset (negative after it).
#[inline]
pub(crate) fn taper(lead: f32, cut: f32) -> f32 {
    let knee = 0.6 * cut;
    if lead <= knee {
        1.0
    } else if lead >= cut {
        0.0
    } else {
        let x = (lead - knee) / (cut - knee);
        0.5 * (1.0 + (std::f32::consts::PI * x).cos())
    }
}

fn reach(alpha: f32, theta: f32, c: f32, thr: f32) -> f32 {
    if alpha < thr {
        -1.0
    } else {
        ((alpha / thr).ln() / theta).powf(1.0 / c)
    }
}

impl Compiled {
    pub fn new(m: &Mapping) -> Compiled {
        let np = m.parameters.len();
        let thr = m.threshold;
        let mut phones = Vec::new();
        let mut names = Vec::new();
        let mut index = HashMap::new();
        let mut reach_max = 0.0f32;
        let entries = std::iter::once((PAUSE.to_string(), &m.rest))
            .chain(m.phones.iter().map(|(k, v)| (k.clone(), v)));
        for (name, e) in entries {
            let expo = e.exponent.clone().unwrap_or_else(|| vec![m.exponent; np]);
            let reach_b: Vec<f32> = (0..np)
                .map(|p| reach(e.alpha[p], e.theta_before[p], expo[p], thr))
                .collect();
            let reach_a: Vec<f32> = (0..np)
                .map(|p| reach(e.alpha[p], e.theta_after[p], expo[p], thr))
                .collect();
            for r in reach_b.iter().chain(&reach_a) {
                reach_max = reach_max.max(*r);
            }
            let constraints = m
                .constraints
                .iter()
                .enumerate()
                .filter(|(_, c)| {
                    c.phones.contains(&name) || super::mapping::class_matches(&name, &c.class)
                })
                .map(|(i, _)| i)
                .collect();
            let vowel = inventory::phone(&name).is_some_and(|p| p.features.is_vowel());
            index.entry(name.clone()).or_insert(phones.len() as u32);
            names.push(name);
            phones.push(CPhone {
                target: e.target.clone(),
                alpha: e.alpha.clone(),
                theta_b: e.theta_before.clone(),
                theta_a: e.theta_after.clone(),
                expo,
                reach_b,
                reach_a,
                constraints,
                vowel,
            });
        }
        let mut creach = 0.0f32;
        let constraints = m
            .constraints
            .iter()
            .map(|c| {
                creach = creach.max(MAX_HOLD_S + c.ramp_s);
                CConstraint {
                    hold: c.hold,
                    ramp: c.ramp_s,
                    bounds: c
                        .params
                        .iter()
                        .filter_map(|(p, b)| {
                            let (lo, hi) = b.range();
                            m.param(p).map(|i| (i, lo, hi))
                        })
                        .collect(),
                }
            })
            .collect();
        let lead = m.lead_s.clone().unwrap_or_else(|| vec![0.0; np]);
        let max_lead = lead.iter().fold(0.0f32, |a, b| a.max(b.abs()));
        let (tau, toward) = match &m.undershoot {
            Some(u) => (u.tau_s.clone(), u.toward.clone()),
            None => (vec![0.0; np], vec![0.0; np]),
        };
        let reach = f64::from(reach_max.max(creach) + max_lead) + 1e-6;
        let ahead = m
            .lookahead_s
            .map_or(reach, |l| reach.min(f64::from(l) + 1e-6));
        Compiled {
            np,
            phones,
            names,
            index,
            rest: 0,
            constraints,
            reach,
            ahead,
            cut: m.lookahead_s,
            lead,
            tau,
            toward,
            floor: thr,
        }
    }

    /// The compiled index for a timeline symbol; unknown symbols fall back (recorded once).
    pub fn resolve(
        &self,
        symbol: &str,
        cache: &mut HashMap<String, u32>,
        fallbacks: &mut Vec<Fallback>,
    ) -> u32 {
        if let Some(&i) = self.index.get(symbol) {
            return i;
        }
        if let Some(&i) = cache.get(symbol) {
            return i;
        }
        let found = inventory::lookup(symbol).and_then(|l| {
            if l.phone.ipa == PAUSE {
                return Some(self.rest);
            }
            if let Some(&i) = self.index.get(l.phone.ipa) {
                return Some(i);
            }
            self.nearest(&l.phone.features)
        });
        let i = found.unwrap_or(self.rest);
        let base_known = inventory::lookup(symbol)
            .is_some_and(|l| self.index.get(l.phone.ipa) == Some(&i) || l.phone.ipa == PAUSE);
        if !base_known {
            fallbacks.push(Fallback {
                symbol: symbol.to_string(),
                used: self.names[i as usize].clone(),
            });
        }
        cache.insert(symbol.to_string(), i);
        i
    }

    fn nearest(&self, f: &Features) -> Option<u32> {
        let mut best: Option<(f32, u32)> = None;
        for (name, &i) in &self.index {
            let Some(p) = inventory::phone(name) else {
                continue;
            };
            let d = feature_distance(f, &p.features);
            if d < 5.0 && best.is_none_or(|(bd, bi)| d < bd || (d == bd && i < bi)) {
                best = Some((d, i));
            }
        }
        best.map(|b| b.1)
    }

    /// Appends the compiled form of `seg`: a diphthong whose two elements are both in the
    /// mapping becomes two halves, anything else one compiled segment.
    pub fn compile_segment(
        &self,
        seg: &Segment,
        cache: &mut HashMap<String, u32>,
        fallbacks: &mut Vec<Fallback>,
        out: &mut Vec<Seg>,
    ) {
        if !self.index.contains_key(&seg.phone) {
            if let Some(l) = inventory::lookup(&seg.phone) {
                if let Features::Diphthong { from, to } = l.phone.features {
                    if let (Some(&a), Some(&b)) = (self.index.get(from), self.index.get(to)) {
                        let mid = 0.5 * (seg.start + seg.end);
                        out.push(Seg {
                            start: seg.start,
                            end: mid,
                            centre: 0.5 * (seg.start + mid),
                            phone: a,
                        });
                        out.push(Seg {
                            start: mid,
                            end: seg.end,
                            centre: 0.5 * (mid + seg.end),
                            phone: b,
                        });
                        return;
                    }
                }
            }
        }
        if !self.index.contains_key(&seg.phone) && inventory::lookup(&seg.phone).is_none() {
            let parts = inventory::phones_of(&seg.phone);
            // A marker (`(en)`) is no phone: its time goes to its neighbours' blend.
            if parts.is_empty() {
                return;
            }
            if parts.len() > 1 || parts[0] != seg.phone {
                let step = (seg.end - seg.start) / parts.len() as f64;
                for (k, p) in parts.iter().enumerate() {
                    let start = seg.start + step * k as f64;
                    let end = if k + 1 == parts.len() {
                        seg.end
                    } else {
                        start + step
                    };
                    self.compile_segment(&Segment::new(p, start, end), cache, fallbacks, out);
                }
                return;
            }
        }
        let phone = self.resolve(&seg.phone, cache, fallbacks);
        out.push(Seg {
            start: seg.start,
            end: seg.end,
            centre: seg.centre(),
            phone,
        });
    }

    /// The target phone `ph` aims at for parameter `p` in a segment lasting `dur` seconds
    /// (after the undershoot of vowels).
    #[inline]
    pub fn target(&self, ph: &CPhone, p: usize, dur: f32) -> f32 {
        let tau = self.tau[p];
        if ph.vowel && tau > 0.0 {
            let k = 1.0 - (-dur / tau).exp();
            self.toward[p] + k * (ph.target[p] - self.toward[p])
        } else {
            ph.target[p]
        }
    }

    /// The look-ahead taper of segment `s` at time `t` (1 without a `lookahead_s`).
    #[inline]
    pub fn gate(&self, s: &Seg, t: f64) -> f32 {
        match self.cut {
            Some(cut) => taper((s.start - t) as f32, cut),
            None => 1.0,
        }
    }

    /// Evaluates the blend and the constraints at `t` over `segs` (ordered) into `out`
    /// (mapping order, at least `np` long).
    pub fn eval(&self, segs: &[Seg], t: f64, out: &mut [f32]) {
        self.eval_offset(segs, t, None, out);
    }

    /// [`Compiled::eval`] with `offset` (mapping order) added to the blend before the
    /// constraints.
    pub fn eval_offset(&self, segs: &[Seg], t: f64, offset: Option<&[f32]>, out: &mut [f32]) {
        self.blend(segs, t, offset, out);
        self.constrain(segs, t, out);
    }

    /// The segments whose dominance can reach `t`.
    fn window<'s>(&self, segs: &'s [Seg], t: f64) -> &'s [Seg] {
        let lo = segs.partition_point(|s| s.centre < t - self.reach);
        let hi = lo + segs[lo..].partition_point(|s| s.centre <= t + self.reach);
        &segs[lo..hi]
    }

    /// The blend of [`Compiled::eval_offset`] without the constraints (mapping order).
    pub fn blend(&self, segs: &[Seg], t: f64, offset: Option<&[f32]>, out: &mut [f32]) {
        let np = self.np;
        let mut num = [0.0f32; super::mapping::MAX_PARAMETERS];
        let mut den = [0.0f32; super::mapping::MAX_PARAMETERS];
        let rest = &self.phones[self.rest as usize];
        for p in 0..np {
            num[p] = self.floor * rest.target[p];
            den[p] = self.floor;
        }
        for s in self.window(segs, t) {
            let ph = &self.phones[s.phone as usize];
            let gate = self.gate(s, t);
            if gate <= 0.0 {
                continue;
            }
            let dur = (s.end - s.start) as f32;
            for p in 0..np {
                let dt = (t - s.centre) as f32 + self.lead[p];
                let a = dt.abs();
                let (theta, reach) = if dt < 0.0 {
                    (&ph.theta_b, &ph.reach_b)
                } else {
                    (&ph.theta_a, &ph.reach_a)
                };
                if a > reach[p] {
                    continue;
                }
                let c = ph.expo[p];
                let x = if c == 1.0 {
                    a
                } else if c == 2.0 {
                    a * a
                } else {
                    a.powf(c)
                };
                let d = gate * ph.alpha[p] * (-theta[p] * x).exp();
                num[p] += d * self.target(ph, p, dur);
                den[p] += d;
            }
        }
        for p in 0..np {
            out[p] = num[p] / den[p] + offset.and_then(|o| o.get(p)).copied().unwrap_or(0.0);
        }
    }

    /// Applies the post-blend constraints of the segments around `t` to `out` (mapping order):
    /// whatever was added to the blend, a closure still closes.
    pub fn constrain(&self, segs: &[Seg], t: f64, out: &mut [f32]) {
        for s in self.window(segs, t) {
            let ph = &self.phones[s.phone as usize];
            if ph.constraints.is_empty() {
                continue;
            }
            let gate = self.gate(s, t);
            let a = (t - s.centre).abs() as f32;
            for &ci in &ph.constraints {
                let c = &self.constraints[ci];
                let hold = (c.hold * 0.5 * (s.end - s.start) as f32).min(MAX_HOLD_S);
                let w = gate
                    * if a <= hold {
                        1.0
                    } else if c.ramp > 0.0 && a < hold + c.ramp {
                        1.0 - (a - hold) / c.ramp
                    } else {
                        0.0
                    };
                if w <= 0.0 {
                    continue;
                }
                for &(p, lo, hi) in &c.bounds {
                    let y = out[p];
                    out[p] = y + w * (y.clamp(lo, hi) - y);
                }
            }
        }
    }
}

/// Maps a compiled (mapping-order) frame onto a model's parameters by name.
#[derive(Debug, Clone)]
pub(crate) struct ParamMap {
    /// For each mapping parameter, its index among the output parameters.
    pub to_out: Vec<Option<usize>>,
    /// Neutral values of the output parameters.
    pub neutral: Vec<f32>,
}

impl ParamMap {
    /// The map from `mapping`'s parameters to the output `names` (with `neutral` values for
    /// the ones the mapping lacks), after checking the mapping and that there is one neutral
    /// value per name.
    pub fn new(mapping: &Mapping, names: &[&str], neutral: Vec<f32>) -> Result<ParamMap> {
        mapping.validate().map_err(Error::Invalid)?;
        if names.len() != neutral.len() {
            return Err(Error::Invalid(
                "one neutral value per parameter is needed".into(),
            ));
        }
        let to_out = mapping
            .parameters
            .iter()
            .map(|p| names.iter().position(|n| n == p))
            .collect();
        Ok(ParamMap { to_out, neutral })
    }

    /// The mapping-order values of `out` (model order) into `frame`, for the parameters the
    /// model has (the others keep what `frame` holds).
    pub fn gather(&self, out: &[f32], frame: &mut [f32]) {
        for (i, o) in self.to_out.iter().enumerate() {
            if let (Some(v), Some(f)) = (o.and_then(|o| out.get(o)), frame.get_mut(i)) {
                *f = *v;
            }
        }
    }

    /// `constrain(frame)` on the model-order `out`: gathered, constrained, written back.
    pub fn constrain_model_order(&self, out: &mut [f32], constrain: impl FnOnce(&mut [f32])) {
        let mut frame = [0.0f32; super::mapping::MAX_PARAMETERS];
        self.gather(out, &mut frame);
        constrain(&mut frame);
        for (i, o) in self.to_out.iter().enumerate() {
            if let Some(o) = *o {
                if o < out.len() {
                    out[o] = frame[i];
                }
            }
        }
    }

    pub fn scatter(&self, frame: &[f32], out: &mut [f32]) {
        let n = out.len().min(self.neutral.len());
        out[..n].copy_from_slice(&self.neutral[..n]);
        for (i, o) in self.to_out.iter().enumerate() {
            if let Some(o) = *o {
                if o < out.len() {
                    out[o] = frame[i];
                }
            }
        }
    }
}
