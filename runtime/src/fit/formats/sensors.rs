//! 3D sensor formats (Carstens `.pos`, NDI Wave) before the coil map, and the sensor-to-coil
//! map (`COIL=SENSOR`) with the head correction from the reference coils (any three or more of
//! the nose bridge, the upper incisor and the mastoids), or the device axes alone.

use glam::{DMat3, DQuat, DVec3};

use super::channels::channel_items;
use super::whole_err;
use crate::error::{Error, Result};
use crate::fit::preprocess::{kabsch, Similarity};
use crate::fit::recording::EmaRecording;

/// The reference coils of the head correction: on the rigid skull (the upper incisors are
/// fixed to the maxilla).
const HEAD_REFERENCES: [&str; 4] = [
    "nose_bridge",
    "upper_incisor",
    "mastoid_left",
    "mastoid_right",
];

/// The coil name of a 6-DOF reference sensor (NDI Wave's reference: its orientation as well as
/// its position), whose pose alone removes the head's motion.
pub const SIX_DOF: &str = "head_6dof";

/// The smallest area, mm², of a triangle of reference coils that fixes the head's rotation:
/// three coils 10 mm apart in a line do not.
const MIN_REFERENCE_AREA: f64 = 50.0;

/// The device axes as a transform: `(forward, up, left)` from a device point.
fn apply_axes(p: DVec3, ax: [(usize, f64); 3]) -> DVec3 {
    DVec3::new(
        p[ax[0].0] * ax[0].1,
        p[ax[1].0] * ax[1].1,
        p[ax[2].0] * ax[2].1,
    )
}

/// The largest triangle area among the points, mm².
fn spread(points: &[DVec3]) -> f64 {
    let mut best = 0.0f64;
    for a in 0..points.len() {
        for b in a + 1..points.len() {
            for c in b + 1..points.len() {
                let area = 0.5
                    * (points[b] - points[a])
                        .cross(points[c] - points[a])
                        .length();
                best = best.max(area);
            }
        }
    }
    best
}

/// The coordinate-wise median of `points` (of an even count, the upper middle value); `None`
/// when there are none.
pub(crate) fn median_point(points: impl Iterator<Item = DVec3>) -> Option<DVec3> {
    let points: Vec<DVec3> = points.collect();
    if points.is_empty() {
        return None;
    }
    let mut m = DVec3::ZERO;
    for a in 0..3 {
        let mut v: Vec<f64> = points.iter().map(|p| p[a]).collect();
        v.sort_by(f64::total_cmp);
        m[a] = v[v.len() / 2];
    }
    Some(m)
}

/// The references' shape at rest, a rigid configuration: the samples' configurations
/// `configs` (every reference present, the same order in each; at least one) aligned onto the
/// one nearest their coordinate-wise median and averaged, twice (generalised Procrustes). The
/// median sample's pose fixes the frame, so the device axes keep their meaning.
fn mean_shape(configs: &[Vec<DVec3>]) -> Vec<DVec3> {
    let k = configs[0].len();
    let centre: Vec<DVec3> = (0..k)
        .map(|j| median_point(configs.iter().map(|c| c[j])).unwrap_or_default())
        .collect();
    let off = |c: &[DVec3]| -> f64 { c.iter().zip(&centre).map(|(p, q)| p.distance(*q)).sum() };
    let mut shape = configs
        .iter()
        .min_by(|a, b| off(a).total_cmp(&off(b)))
        .unwrap_or(&configs[0])
        .clone();
    for _ in 0..2 {
        let mut sum = vec![DVec3::ZERO; k];
        let mut count = 0.0;
        for c in configs {
            if let Some(t) = kabsch(c, &shape, false) {
                for (s, p) in sum.iter_mut().zip(c) {
                    *s += t.apply(*p);
                }
                count += 1.0;
            }
        }
        if count > 0.0 {
            shape = sum.into_iter().map(|s| s / count).collect();
        }
    }
    shape
}

/// The rigid transform of each sample onto the head at rest from the reference coils
/// ([`HEAD_REFERENCES`]) present in the map, when there are at least three: Kabsch over the
/// references the sample has, onto their shape at rest ([`mean_shape`]). `None` for a sample
/// with fewer than three references (or three in a line); `Ok(None)`: fewer than three
/// references with samples in the map.
fn reference_registration(
    names: &[String],
    coils: &[Vec<Option<DVec3>>],
) -> Result<Option<Vec<Option<Similarity>>>> {
    let mut refs: Vec<(&str, usize)> = HEAD_REFERENCES
        .iter()
        .filter_map(|r| Some((*r, names.iter().position(|m| m == r)?)))
        .collect();
    let n = coils.first().map_or(0, Vec::len);
    // The samples that have every reference; while there is none, the reference with the
    // fewest samples is left out (an unused channel of the format's default map has none).
    let complete = loop {
        if refs.len() < 3 {
            return Ok(None);
        }
        let all: Vec<usize> = (0..n)
            .filter(|&i| refs.iter().all(|&(_, c)| coils[c][i].is_some()))
            .collect();
        if !all.is_empty() {
            break all;
        }
        let fewest = (0..refs.len())
            .min_by_key(|&k| coils[refs[k].1].iter().flatten().count())
            .unwrap_or(0);
        refs.remove(fewest);
    };
    let configs: Vec<Vec<DVec3>> = complete
        .iter()
        .map(|&i| refs.iter().filter_map(|&(_, c)| coils[c][i]).collect())
        .collect();
    let template = mean_shape(&configs);
    let area = spread(&template);
    if area < MIN_REFERENCE_AREA {
        let list: Vec<&str> = refs.iter().map(|r| r.0).collect();
        return Err(Error::Invalid(format!(
            "head correction: the reference coils {} lie nearly in a line (largest triangle {area:.1} mm², at least {MIN_REFERENCE_AREA} needed to fix the head's rotation; pass --no-head-correction)",
            list.join(", ")
        )));
    }
    let out = (0..n)
        .map(|i| {
            let (from, to): (Vec<DVec3>, Vec<DVec3>) = refs
                .iter()
                .zip(&template)
                .filter_map(|(&(_, c), &t)| Some((coils[c][i]?, t)))
                .unzip();
            if from.len() < 3 || spread(&from) < MIN_REFERENCE_AREA {
                None
            } else {
                kabsch(&from, &to, false)
            }
        })
        .collect();
    Ok(Some(out))
}

/// The rigid transform of each sample onto the head at rest from one 6-DOF reference sensor
/// (`pos`, `rot`: its position and orientation, sensor to device): `x ↦ R₀ Rᵢ⁻¹ (x − tᵢ) + t₀`,
/// the rest pose `(R₀, t₀)` the sample whose position is nearest the median's. `None` where
/// the sensor has no pose in any sample.
fn six_dof_registration(
    pos: &[Option<DVec3>],
    rot: &[Option<DQuat>],
) -> Option<Vec<Option<Similarity>>> {
    let pose = |i: usize| Some((pos.get(i).copied()??, rot.get(i).copied()??));
    let poses: Vec<(DVec3, DQuat)> = (0..pos.len()).filter_map(pose).collect();
    let centre = median_point(poses.iter().map(|p| p.0))?;
    let &(t0, r0) = poses
        .iter()
        .min_by(|a, b| a.0.distance(centre).total_cmp(&b.0.distance(centre)))?;
    Some(
        (0..pos.len())
            .map(|i| {
                let (t, r) = pose(i)?;
                let rotation = DMat3::from_quat(r0 * r.inverse());
                Some(Similarity {
                    rotation,
                    scale: 1.0,
                    translation: t0 - rotation * t,
                })
            })
            .collect(),
    )
}

/// Head correction: every sample moved rigidly onto the head at rest, from a 6-DOF reference
/// sensor (`head_6dof` in the map, with orientations) or else from three or more reference
/// coils ([`reference_registration`]); then put in the head frame the nose bridge and both
/// mastoids define (origin the nose bridge, left from the right to the left mastoid, forward
/// from their midpoint to the nose bridge, orthogonalised, up so that the other coils lie below
/// the nose bridge) where all three are there, else in the device's axes. A sample the
/// registration cannot place becomes a gap. `None`: no reference to correct from (the device's
/// axes apply).
fn head_correct(
    names: &[String],
    coils: &[Vec<Option<DVec3>>],
    rots: &[Vec<Option<DQuat>>],
    ax: [(usize, f64); 3],
) -> Result<Option<Vec<Vec<Option<DVec3>>>>> {
    let six = names
        .iter()
        .position(|m| m == SIX_DOF)
        .and_then(|c| six_dof_registration(&coils[c], &rots[c]));
    let Some(reg) = six.map_or_else(|| reference_registration(names, coils), |r| Ok(Some(r)))?
    else {
        return Ok(None);
    };
    let registered: Vec<Vec<Option<DVec3>>> = coils
        .iter()
        .map(|series| {
            series
                .iter()
                .zip(&reg)
                .map(|(p, t)| Some(t.as_ref()?.apply((*p)?)))
                .collect()
        })
        .collect();
    // The anatomical references at rest: the median of their registered samples.
    let at = |r: &str| -> Option<DVec3> {
        let c = names.iter().position(|m| m == r)?;
        median_point(registered[c].iter().flatten().copied())
    };
    let frame: Box<dyn Fn(DVec3) -> DVec3> =
        match (at("nose_bridge"), at("mastoid_left"), at("mastoid_right")) {
            (Some(b), Some(l), Some(r)) => {
                let left = (l - r).normalize_or_zero();
                let f = b - (l + r) / 2.0;
                let fwd = (f - left * f.dot(left)).normalize_or_zero();
                if left == DVec3::ZERO || fwd == DVec3::ZERO {
                    return Err(Error::Invalid(
                    "head correction: the mastoids coincide, or the nose bridge lies on their line"
                        .into(),
                ));
                }
                // Up from forward and left in a right-handed device; the articulators lie below
                // the nose bridge, so where their coils come out above it the device is
                // left-handed or the mastoids' labels are swapped: left and up are flipped, which
                // gives the right frame either way.
                let mut left = left;
                let mut up = fwd.cross(left);
                let below: Vec<DVec3> = names
                    .iter()
                    .filter(|m| !HEAD_REFERENCES.contains(&m.as_str()) && *m != SIX_DOF)
                    .filter_map(|m| at(m))
                    .collect();
                if !below.is_empty() {
                    let mean = below.iter().sum::<DVec3>() / below.len() as f64;
                    if (mean - b).dot(up) > 0.0 {
                        left = -left;
                        up = -up;
                    }
                }
                Box::new(move |p: DVec3| {
                    let d = p - b;
                    DVec3::new(d.dot(fwd), d.dot(up), d.dot(left))
                })
            }
            _ => Box::new(move |p: DVec3| apply_axes(p, ax)),
        };
    Ok(Some(
        registered
            .into_iter()
            .map(|series| series.into_iter().map(|p| p.map(&frame)).collect())
            .collect(),
    ))
}

/// A file's 3D sensors before the coil map: `pos[s][i]`.
#[derive(Debug, Clone, Default)]
pub(super) struct Sensors {
    pub(super) names: Vec<String>,
    pub(super) times: Vec<f64>,
    pub(super) pos: Vec<Vec<Option<DVec3>>>,
    /// Each sensor's orientation (sensor to device) where the format gives one (NDI Wave's
    /// `Q0 Qx Qy Qz`), per sample; empty for a sensor without.
    pub(super) rot: Vec<Vec<Option<DQuat>>>,
}

/// The device axes as (index, sign) for forward, up, left.
fn parse_axes(spec: &str) -> Result<[(usize, f64); 3]> {
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    let bad = || {
        Error::Invalid(format!(
            "axes `{spec}`: expected FORWARD,UP,LEFT as three of x y z, each optionally negated (`-y,z,x`)"
        ))
    };
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [(0usize, 1.0f64); 3];
    for (k, p) in parts.iter().enumerate() {
        let (sign, a) = match p.strip_prefix('-') {
            Some(r) => (-1.0, r),
            None => (1.0, *p),
        };
        let i = match a {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return Err(bad()),
        };
        out[k] = (i, sign);
    }
    if out[0].0 == out[1].0 || out[0].0 == out[2].0 || out[1].0 == out[2].0 {
        return Err(bad());
    }
    Ok(out)
}

/// Maps 3D sensors to coils (`COIL=SENSOR,…`), then head-corrects ([`head_correct`]) or
/// applies the axes.
pub(super) fn map_sensors(
    name: &str,
    s: &Sensors,
    spec: &str,
    axes: &str,
    mm: f64,
    head_correction: bool,
) -> Result<EmaRecording> {
    // Errors of the mapping name the file as a whole.
    let map = || -> Result<EmaRecording> {
        let mut names = Vec::new();
        let mut coils: Vec<Vec<Option<DVec3>>> = Vec::new();
        let mut rots: Vec<Vec<Option<DQuat>>> = Vec::new();
        for (item, coil, sensor) in channel_items(spec, "COIL=SENSOR")? {
            let sensor = sensor.trim();
            let si = match sensor.parse::<usize>() {
                Ok(i) if i >= 1 && i <= s.names.len() => i - 1,
                Ok(i) => {
                    return Err(Error::Invalid(format!(
                        "channel map `{item}`: sensor {i} is not in 1..={}",
                        s.names.len()
                    )))
                }
                Err(_) => s
                    .names
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(sensor))
                    .ok_or_else(|| {
                        Error::Invalid(format!("channel map `{item}`: no sensor `{sensor}`"))
                    })?,
            };
            names.push(coil);
            coils.push(s.pos[si].iter().map(|p| p.map(|v| v * mm)).collect());
            rots.push(s.rot.get(si).cloned().unwrap_or_default());
        }
        if names.is_empty() {
            return Err(whole_err(name, "the channel map names no coil"));
        }
        let n = s.times.len();
        let ax = parse_axes(axes)?;
        let corrected = if head_correction {
            head_correct(&names, &coils, &rots, ax)?
        } else {
            None
        };
        let out = corrected.unwrap_or_else(|| {
            coils
                .iter()
                .map(|series| {
                    series
                        .iter()
                        .map(|p| p.map(|p| apply_axes(p, ax)))
                        .collect()
                })
                .collect()
        });
        debug_assert!(out.iter().all(|c: &Vec<Option<DVec3>>| c.len() == n));
        Ok(EmaRecording {
            names,
            times: s.times.clone(),
            coils: out,
            has_z: true,
        })
    };
    map().map_err(|e| match e {
        Error::Invalid(m) => whole_err(name, m),
        e => e,
    })
}
