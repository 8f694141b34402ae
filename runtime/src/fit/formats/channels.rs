//! Channel formats (EST, MOCHA ASCII, XRMB) before the coil map, and the 2D channel-to-coil map
//! (`COIL=X:Y[:Z]`) with the coil names and abbreviations it accepts.

use glam::DVec3;

use super::whole_err;
use crate::error::{Error, Result};
use crate::fit::recording::EmaRecording;

/// Coil names and the abbreviations the channel map accepts.
pub const COIL_ALIASES: [(&str, &str); 17] = [
    ("tt", "tongue_tip"),
    ("tb", "tongue_body"),
    ("td", "tongue_dorsum"),
    ("t4", "tongue_back"),
    ("li", "lower_incisor"),
    ("jaw", "lower_incisor"),
    ("mm", "jaw_molar"),
    ("ui", "upper_incisor"),
    ("ul", "upper_lip"),
    ("ll", "lower_lip"),
    ("bn", "nose_bridge"),
    ("ref", "nose_bridge"),
    ("v", "velum"),
    ("ml", "mastoid_left"),
    ("mr", "mastoid_right"),
    ("h6d", "head_6dof"),
    ("6dof", "head_6dof"),
];

/// The coil a name or abbreviation means.
pub fn coil_name(s: &str) -> String {
    let l = s.trim().to_ascii_lowercase();
    COIL_ALIASES
        .iter()
        .find(|(a, _)| *a == l)
        .map(|(_, n)| n.to_string())
        .unwrap_or(l)
}

/// A file's channels before the coil map: `values[c][i]` is channel `c` at `times[i]`.
#[derive(Debug, Clone, Default)]
pub(super) struct Channels {
    pub(super) names: Vec<String>,
    pub(super) times: Vec<f64>,
    pub(super) values: Vec<Vec<Option<f64>>>,
}

impl Channels {
    pub(super) fn with(names: Vec<String>) -> Channels {
        Channels {
            values: vec![Vec::new(); names.len()],
            names,
            times: Vec::new(),
        }
    }

    fn find(&self, name: &str, spec: &str) -> Result<usize> {
        let s = name.trim();
        if let Ok(i) = s.parse::<usize>() {
            if i >= 1 && i <= self.names.len() {
                return Ok(i - 1);
            }
            return Err(Error::Invalid(format!(
                "channel map `{spec}`: channel {i} is not in 1..={}",
                self.names.len()
            )));
        }
        self.names
            .iter()
            .position(|n| n.eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "channel map `{spec}`: no channel `{s}` (the file has {})",
                    self.names.join(", ")
                ))
            })
    }
}

/// Parses a 2D map `COIL=X:Y[:Z],…` against `ch`, scaling by `mm`.
pub(super) fn map_channels(
    name: &str,
    ch: &Channels,
    spec: &str,
    mm: f64,
    default: bool,
) -> Result<EmaRecording> {
    let mut names = Vec::new();
    let mut coils = Vec::new();
    let mut has_z = false;
    for (item, coil, cols) in channel_items(spec, "COIL=X:Y")? {
        let parts: Vec<&str> = cols.split(':').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(Error::Invalid(format!(
                "channel map `{item}`: expected COIL=X:Y or COIL=X:Y:Z"
            )));
        }
        let mut axes = Vec::new();
        let mut absent = false;
        for p in &parts {
            let (sign, p) = match p.trim().strip_prefix('-') {
                Some(r) => (-1.0, r),
                None => (1.0, p.trim()),
            };
            match ch.find(p, item) {
                Ok(c) => axes.push((c, sign)),
                // The format's default map names channels a file may lack.
                Err(_) if default => absent = true,
                Err(e) => return Err(whole_err(name, e.to_string())),
            }
        }
        if absent {
            continue;
        }
        has_z |= axes.len() == 3;
        let series: Vec<Option<DVec3>> = (0..ch.times.len())
            .map(|i| {
                let mut v = DVec3::ZERO;
                for (a, &(c, sign)) in axes.iter().enumerate() {
                    v[a] = ch.values[c][i]? * sign * mm;
                }
                Some(v)
            })
            .collect();
        names.push(coil);
        coils.push(series);
    }
    if names.is_empty() {
        return Err(whole_err(name, "the channel map names no coil"));
    }
    Ok(EmaRecording {
        names,
        times: ch.times.clone(),
        coils,
        has_z,
    })
}

/// The items of a channel map (`COIL=VALUE,…`) as `(item, coil, VALUE)`, the coil's name
/// resolved by [`coil_name`]; an item without `=` (`form` names what was expected) or a coil
/// mapped twice is an error.
pub(super) fn channel_items<'a>(
    spec: &'a str,
    form: &str,
) -> Result<Vec<(&'a str, String, &'a str)>> {
    let mut items: Vec<(&str, String, &str)> = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (coil, value) = item
            .split_once('=')
            .ok_or_else(|| Error::Invalid(format!("channel map `{item}`: expected {form}")))?;
        let coil = coil_name(coil);
        if items.iter().any(|(_, c, _)| *c == coil) {
            return Err(Error::Invalid(format!(
                "channel map: coil `{coil}` is mapped twice"
            )));
        }
        items.push((item, coil, value));
    }
    Ok(items)
}
