//! 3D sensor formats (Carstens `.pos`, NDI Wave) before the coil map, and the sensor-to-coil
//! map (`COIL=SENSOR`) with the head correction from the nose bridge and both mastoids, or the
//! device axes.

use glam::DVec3;

use super::channels::channel_items;
use super::whole_err;
use crate::error::{Error, Result};
use crate::fit::recording::EmaRecording;

/// A file's 3D sensors before the coil map: `pos[s][i]`.
#[derive(Debug, Clone, Default)]
pub(super) struct Sensors {
    pub(super) names: Vec<String>,
    pub(super) times: Vec<f64>,
    pub(super) pos: Vec<Vec<Option<DVec3>>>,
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

/// Maps 3D sensors to coils (`COIL=SENSOR,…`), then head-corrects (nose bridge and both
/// mastoids) or applies the axes.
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
        }
        if names.is_empty() {
            return Err(whole_err(name, "the channel map names no coil"));
        }
        let idx = |n: &str| names.iter().position(|m| m == n);
        let refs = (
            idx("nose_bridge"),
            idx("mastoid_left"),
            idx("mastoid_right"),
        );
        let n = s.times.len();
        let mut out = vec![vec![None; n]; names.len()];
        if let (true, (Some(b), Some(l), Some(r))) = (head_correction, refs) {
            for i in 0..n {
                let (Some(pb), Some(pl), Some(pr)) = (coils[b][i], coils[l][i], coils[r][i]) else {
                    continue;
                };
                let left = (pl - pr).normalize_or_zero();
                let f = pb - (pl + pr) / 2.0;
                let fwd = (f - left * f.dot(left)).normalize_or_zero();
                let up = fwd.cross(left);
                if left == DVec3::ZERO || fwd == DVec3::ZERO {
                    continue;
                }
                for (c, series) in coils.iter().enumerate() {
                    out[c][i] = series[i].map(|p| {
                        let d = p - pb;
                        DVec3::new(d.dot(fwd), d.dot(up), d.dot(left))
                    });
                }
            }
        } else {
            let ax = parse_axes(axes)?;
            for (c, series) in coils.iter().enumerate() {
                for (i, p) in series.iter().enumerate() {
                    out[c][i] = p.map(|p| {
                        DVec3::new(
                            p[ax[0].0] * ax[0].1,
                            p[ax[1].0] * ax[1].1,
                            p[ax[2].0] * ax[2].1,
                        )
                    });
                }
            }
        }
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
