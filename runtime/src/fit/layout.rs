//! A check of an EMA recording's layout against anatomy, before anything is fitted: are its
//! units millimetres, does its `x` point forward and its `y` up? A file read with the wrong
//! unit, or a corpus whose axes differ from its format's default, otherwise runs through the
//! whole fit and ends in residuals of several millimetres with no word of why.
//!
//! - **Units**: the distances between the coils' median positions, against the distances
//!   between their conventional sites on the model ([`point_landmark`]), pairs at least
//!   [`MIN_SITE_DISTANCE`] apart. A median ratio outside [`UNIT_RATIO_RANGE`] that a power of
//!   ten brings inside it is read as a wrong unit (centimetres, metres, 1/10 or 1/100 mm, µm).
//! - **Axes**: anatomy orders the coils along the midsagittal axes whatever the speaker
//!   ([`FORWARD_PAIRS`]: the lips ahead of the incisors, the incisors ahead of the tongue body,
//!   the tip ahead of the body ahead of the dorsum…; [`UP_PAIRS`]: the upper incisor above the
//!   lower, the upper lip above the lower, the nose bridge above the incisor). Each pair votes
//!   by its separation (±1 from [`VOTE_MM`] on), for the recording as read and for its seven
//!   other signed orders of `x` and `y` (each negated, the two swapped). Another order wins when
//!   it beats the file's by at least [`MIN_VOTE_MARGIN`].
//!
//! What the user set (`--ema-units`, `--channels`, `--axes`) is never changed, only warned
//! about.

use glam::DVec3;

use super::attach::point_landmark;
use super::formats::median_point;
use super::recording::EmaRecording;
use crate::model::Model;

/// Coils in front–back order (the first ahead of the second) in every speaker at every moment
/// of speech, far enough apart that head rotation of up to about 30° keeps the order.
pub const FORWARD_PAIRS: [(&str, &str); 16] = [
    ("upper_lip", "upper_incisor"),
    ("lower_lip", "lower_incisor"),
    ("upper_lip", "tongue_body"),
    ("lower_lip", "tongue_body"),
    ("upper_incisor", "tongue_body"),
    ("upper_incisor", "tongue_dorsum"),
    ("upper_incisor", "tongue_back"),
    ("upper_incisor", "velum"),
    ("lower_incisor", "tongue_body"),
    ("lower_incisor", "tongue_dorsum"),
    ("lower_incisor", "jaw_molar"),
    ("tongue_tip", "tongue_body"),
    ("tongue_tip", "tongue_dorsum"),
    ("tongue_tip", "tongue_back"),
    ("tongue_body", "tongue_dorsum"),
    ("tongue_dorsum", "tongue_back"),
];

/// Coils in vertical order (the first above the second), on average over a recording.
pub const UP_PAIRS: [(&str, &str); 6] = [
    ("upper_incisor", "lower_incisor"),
    ("upper_lip", "lower_lip"),
    ("nose_bridge", "upper_incisor"),
    ("nose_bridge", "upper_lip"),
    ("nose_bridge", "tongue_dorsum"),
    ("upper_lip", "lower_incisor"),
];

/// Separation (mm) from which a pair's vote counts in full; less counts in proportion.
pub const VOTE_MM: f64 = 3.0;

/// How much another order of the axes must out-vote the file's to be taken: more than one
/// pair can give (a single pair reversed is more likely a coil mislabelled than an axis).
pub const MIN_VOTE_MARGIN: f64 = 3.0;

/// Pairs of conventional sites closer than this (mm) on the model take no part in the unit
/// check (the incisors, a few mm apart at rest, are apart by the jaw's opening in speech).
pub const MIN_SITE_DISTANCE: f64 = 8.0;

/// The coils' spacing over the model's that passes as millimetres: real coils sit off their
/// conventional sites and speakers differ, but not by a factor of 2.5.
pub const UNIT_RATIO_RANGE: (f64, f64) = (0.4, 2.5);

/// What [`check_layout`] may change (what the user did not set).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayoutFixes {
    /// Rescale by a power of ten (no `--ema-units`).
    pub units: bool,
    /// Negate or swap `x` and `y` (no `--channels`, no `--axes`).
    pub axes: bool,
}

/// One of the eight signed orders of the midsagittal axes: forward is `fx` times the file's
/// `x` (its `y` when `swap`), up is `fy` times the file's `y` (its `x` when `swap`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Order {
    swap: bool,
    fx: f64,
    fy: f64,
}

impl Order {
    fn apply(&self, p: DVec3) -> DVec3 {
        let (a, b) = if self.swap { (p.y, p.x) } else { (p.x, p.y) };
        DVec3::new(self.fx * a, self.fy * b, p.z)
    }

    fn describe(&self) -> String {
        let f = if self.swap { "y" } else { "x" };
        let u = if self.swap { "x" } else { "y" };
        let sign = |s: f64| if s < 0.0 { "−" } else { "" };
        format!("forward = {}{f}, up = {}{u}", sign(self.fx), sign(self.fy))
    }
}

const ORDERS: [Order; 8] = [
    Order {
        swap: false,
        fx: 1.0,
        fy: 1.0,
    },
    Order {
        swap: false,
        fx: -1.0,
        fy: 1.0,
    },
    Order {
        swap: false,
        fx: 1.0,
        fy: -1.0,
    },
    Order {
        swap: false,
        fx: -1.0,
        fy: -1.0,
    },
    Order {
        swap: true,
        fx: 1.0,
        fy: 1.0,
    },
    Order {
        swap: true,
        fx: -1.0,
        fy: 1.0,
    },
    Order {
        swap: true,
        fx: 1.0,
        fy: -1.0,
    },
    Order {
        swap: true,
        fx: -1.0,
        fy: -1.0,
    },
];

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Per coil, its median position (component-wise) over the samples that have it.
fn medians(rec: &EmaRecording) -> Vec<(String, DVec3)> {
    rec.names
        .iter()
        .zip(&rec.coils)
        .filter_map(|(n, c)| {
            let p = median_point(c.iter().flatten().filter(|p| p.is_finite()).copied())?;
            Some((n.clone(), p))
        })
        .collect()
}

/// Every sample of every coil of `rec` mapped by `f`.
fn map_points(rec: &mut EmaRecording, f: impl Fn(DVec3) -> DVec3) {
    for c in &mut rec.coils {
        for p in c.iter_mut().flatten() {
            *p = f(*p);
        }
    }
}

/// The model's site of a coil at rest (midsagittal `(forward, up)` as `(x, y)`), where it has one.
fn site(model: &Model, pose: &crate::model::Pose, coil: &str) -> Option<DVec3> {
    let landmark = match coil {
        "nose_bridge" => "nasion",
        c => point_landmark(c),
    };
    let at = model.landmark(landmark)?;
    let p = model.position(pose, at).as_dvec3();
    Some(DVec3::new(p.z, p.y, 0.0))
}

/// The coils' spacing in the file against their sites' on the model: the median ratio over the
/// pairs of coils whose sites are at least [`MIN_SITE_DISTANCE`] apart, with the number of pairs.
fn spacing_ratio(model: &Model, at: &[(String, DVec3)]) -> Option<(f64, usize)> {
    let pose = model.rest_pose();
    let sites: Vec<(DVec3, DVec3)> = at
        .iter()
        .filter_map(|(n, p)| Some((DVec3::new(p.x, p.y, 0.0), site(model, &pose, n)?)))
        .collect();
    let mut ratios = Vec::new();
    for i in 0..sites.len() {
        for j in i + 1..sites.len() {
            let dm = sites[i].1.distance(sites[j].1);
            let de = sites[i].0.distance(sites[j].0);
            if dm >= MIN_SITE_DISTANCE && de.is_finite() {
                ratios.push(de / dm);
            }
        }
    }
    let n = ratios.len();
    median(ratios).map(|r| (r, n))
}

/// Each pair's separation (mm, along its axis) in `order`, for the pairs both of whose coils
/// are there: (first, second, separation).
fn separations<'a>(at: &[(String, DVec3)], order: Order) -> Vec<(&'a str, &'a str, f64)> {
    let get = |n: &str| {
        at.iter()
            .find(|(m, _)| m == n)
            .map(|(_, p)| order.apply(*p))
    };
    let mut out = Vec::new();
    for (pairs, up) in [(&FORWARD_PAIRS[..], false), (&UP_PAIRS[..], true)] {
        for &(a, b) in pairs {
            if let (Some(pa), Some(pb)) = (get(a), get(b)) {
                let d = if up { pa.y - pb.y } else { pa.x - pb.x };
                out.push((a, b, d));
            }
        }
    }
    out
}

fn votes(at: &[(String, DVec3)], order: Order) -> f64 {
    separations(at, order)
        .iter()
        .map(|&(_, _, d)| (d / VOTE_MM).clamp(-1.0, 1.0))
        .sum()
}

/// `v` with three significant digits.
fn sig3(v: f64) -> String {
    if v.abs() >= 0.01 {
        format!("{v:.3}")
    } else {
        format!("{v:.2e}")
    }
}

/// Checks the layout of `rec` (the file `name`, read as millimetres with `x` forward and `y` up)
/// against anatomy (see the module docs) and corrects what `fixes` allows; returns what it
/// found and did, one sentence each (empty when the layout looks right or cannot be judged).
pub fn check_layout(
    name: &str,
    rec: &mut EmaRecording,
    model: &Model,
    fixes: LayoutFixes,
) -> Vec<String> {
    let mut notes = Vec::new();
    let mut at = medians(rec);
    if let Some((r, pairs)) = spacing_ratio(model, &at) {
        let (lo, hi) = UNIT_RATIO_RANGE;
        if !(lo..=hi).contains(&r) && r > 0.0 && r.is_finite() {
            // The power of ten that brings the spacing nearest the model's.
            let p = -r.log10().round();
            let k = 10f64.powf(p);
            // A unit off by more than a factor of 1000 (µm for m) is no unit mistake.
            let fits = (lo..=hi).contains(&(r * k)) && p.abs() <= 3.0;
            let what = format!(
                "{name}: the coils are {} times as far apart as on the model (median over {pairs} \
                 pairs of coils)",
                sig3(r)
            );
            if fits && fixes.units {
                map_points(rec, |p| p * k);
                // The medians are selected samples: scaled with them.
                for (_, p) in &mut at {
                    *p *= k;
                }
                notes.push(format!(
                    "{what}: the file's unit looks {k} times the one it was read in; every \
                     coordinate multiplied by {k}, which makes them {:.2} (give --ema-units to set \
                     the unit)",
                    r * k
                ));
            } else if fits {
                notes.push(format!(
                    "{what}: the unit given looks wrong; {k} times as many mm per unit would make \
                     them {:.2}",
                    r * k
                ));
            } else {
                notes.push(format!(
                    "{what}: check the unit (--ema-units) and the channel map (--channels)"
                ));
            }
        }
    }
    let scored: Vec<(Order, f64)> = ORDERS.iter().map(|&o| (o, votes(&at, o))).collect();
    let as_read = scored[0].1;
    let (best, score) = scored
        .iter()
        .copied()
        .fold(scored[0], |b, c| if c.1 > b.1 { c } else { b });
    if best != ORDERS[0] && score - as_read >= MIN_VOTE_MARGIN {
        // The pairs the file's order contradicts most, as evidence.
        let mut wrong = separations(&at, ORDERS[0]);
        wrong.retain(|&(_, _, d)| d < 0.0);
        wrong.sort_by(|a, b| a.2.total_cmp(&b.2));
        let up_pair = |a: &str, b: &str| UP_PAIRS.contains(&(a, b));
        let evidence: Vec<String> = wrong
            .iter()
            .take(3)
            .map(|&(a, b, d)| {
                let behind = if up_pair(a, b) { "below" } else { "behind" };
                format!(
                    "the {} {:.0} mm {behind} the {}",
                    a.replace('_', " "),
                    -d,
                    b.replace('_', " ")
                )
            })
            .collect();
        let what = format!(
            "{name}: the coils' order contradicts x forward and y up ({}); anatomy fits {}",
            evidence.join(", "),
            best.describe()
        );
        if fixes.axes {
            map_points(rec, |p| best.apply(p));
            notes.push(format!(
                "{what}: the axes were put so (give --channels or --axes to set them yourself)"
            ));
        } else {
            notes.push(format!("{what}: check --channels and --axes"));
        }
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default head's coils at their sites, held still, `x` forward and `y` up, mm.
    fn at_sites(model: &Model, coils: &[&str]) -> EmaRecording {
        let pose = model.rest_pose();
        let mut r = EmaRecording {
            names: Vec::new(),
            times: vec![0.0, 0.01, 0.02],
            coils: Vec::new(),
            has_z: false,
        };
        for c in coils {
            let p = site(model, &pose, c).unwrap();
            r.names.push(c.to_string());
            r.coils.push(vec![Some(p); 3]);
        }
        r
    }

    const ALL: [&str; 7] = [
        "upper_incisor",
        "lower_incisor",
        "upper_lip",
        "lower_lip",
        "tongue_tip",
        "tongue_body",
        "tongue_dorsum",
    ];

    const BOTH: LayoutFixes = LayoutFixes {
        units: true,
        axes: true,
    };

    #[test]
    fn a_right_layout_is_left_alone() {
        let model = Model::default_head();
        let mut r = at_sites(&model, &ALL);
        let before = r.clone();
        assert!(check_layout("f", &mut r, &model, BOTH).is_empty());
        assert_eq!(r, before);
    }

    #[test]
    fn every_other_order_of_the_axes_is_found_and_undone() {
        let model = Model::default_head();
        let right = at_sites(&model, &ALL);
        for o in &ORDERS[1..] {
            let mut r = right.clone();
            // The file's axes: the inverse of `o` (each order is its own inverse but the
            // swapped ones with one sign).
            let inv = ORDERS
                .iter()
                .find(|i| {
                    let p = DVec3::new(3.0, 7.0, 0.0);
                    i.apply(o.apply(p)).distance(p) < 1e-12
                })
                .unwrap();
            for c in &mut r.coils {
                for p in c.iter_mut().flatten() {
                    *p = inv.apply(*p);
                }
            }
            let notes = check_layout("f.ema", &mut r, &model, BOTH);
            assert_eq!(notes.len(), 1, "{o:?}: {notes:?}");
            assert!(
                notes[0].starts_with("f.ema: the coils' order"),
                "{}",
                notes[0]
            );
            for (a, b) in r.coils.iter().zip(&right.coils) {
                assert!(a[0].unwrap().distance(b[0].unwrap()) < 1e-9, "{o:?}");
            }
        }
    }

    #[test]
    fn a_wrong_unit_is_found_and_undone() {
        let model = Model::default_head();
        let right = at_sites(&model, &ALL);
        for (k, word) in [
            (0.1, "looks 10 times"),
            (0.001, "looks 1000 times"),
            (100.0, "looks 0.01 times"),
        ] {
            let mut r = right.clone();
            for c in &mut r.coils {
                for p in c.iter_mut().flatten() {
                    *p *= k;
                }
            }
            let notes = check_layout("f", &mut r, &model, BOTH);
            assert_eq!(notes.len(), 1, "{notes:?}");
            assert!(notes[0].contains(word), "{}", notes[0]);
            for (a, b) in r.coils.iter().zip(&right.coils) {
                assert!(a[0].unwrap().distance(b[0].unwrap()) < 1e-6);
            }
        }
    }

    #[test]
    fn what_the_user_set_is_only_warned_about() {
        let model = Model::default_head();
        let mut r = at_sites(&model, &ALL);
        for c in &mut r.coils {
            for p in c.iter_mut().flatten() {
                *p = DVec3::new(-p.x * 10.0, p.y * 10.0, 0.0);
            }
        }
        let before = r.clone();
        let none = LayoutFixes {
            units: false,
            axes: false,
        };
        let notes = check_layout("f", &mut r, &model, none);
        assert_eq!(notes.len(), 2, "{notes:?}");
        assert!(
            notes[0].contains("0.1 times as many mm per unit"),
            "{}",
            notes[0]
        );
        assert!(notes[1].contains("check --channels"), "{}", notes[1]);
        assert_eq!(r, before);
    }

    #[test]
    fn too_little_to_judge_changes_nothing() {
        let model = Model::default_head();
        // One pair only (one vote): not enough to overturn the file's axes.
        let mut r = at_sites(&model, &["upper_lip", "upper_incisor"]);
        for c in &mut r.coils {
            for p in c.iter_mut().flatten() {
                p.x = -p.x;
            }
        }
        let before = r.clone();
        assert!(check_layout("f", &mut r, &model, BOTH).is_empty());
        assert_eq!(r, before);
        // No coil at all, or gaps only.
        let mut empty = EmaRecording {
            names: vec!["tongue_tip".into()],
            times: vec![0.0, 0.01],
            coils: vec![vec![None, None]],
            has_z: false,
        };
        assert!(check_layout("f", &mut empty, &model, BOTH).is_empty());
    }
}
