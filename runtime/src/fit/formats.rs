//! Articulograph and motion-capture file formats, read into [`EmaRecording`] (midsagittal coils,
//! millimetres, `x` forward, `y` up, `z` to the subject's left) and [`MarkerRecording`]:
//!
//! - EST Track (Edinburgh Speech Tools; MOCHA-TIMIT, mngu0), ASCII and binary, and the headerless
//!   MOCHA ASCII variant (`time flag v1 … v20`, values in 1/100 mm);
//! - Carstens AG500 `.pos` (headerless, 12 sensors × 7 float32) and AG501 `.pos` (text header,
//!   then N sensors × 7 float32);
//! - NDI Wave TSV export (a time column, then per sensor a state column and `Q0 Qx Qy Qz Tx Ty
//!   Tz`);
//! - Wisconsin X-ray Microbeam `.txy` (time in ms, then x y per pellet in µm, `1000000` missing);
//! - C3D (optical markers; header, parameter section, 3D point data as int16 or float32, any of
//!   the three processor byte orders);
//! - the project's coil TSV (`recording.rs`).
//!
//! [`read_ema`] picks the reader by extension and content; a channel-to-coil map
//! ([`EmaOptions::channels`]) overrides each format's default. Head correction: where a file's
//! coils include the nose bridge and both mastoids (and 3D positions), every sample is put in a
//! head frame built from them. Every size read from a file is bounded before anything is
//! allocated. Conventions per format: `docs/recordings.md`.

use std::path::Path;

use glam::DVec3;

use super::recording::{EmaRecording, MarkerRecording};
use crate::error::{Error, Result};

/// The most samples (frames) a file may hold.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The most channels (coils, markers) a file may hold.
pub const MAX_CHANNELS: usize = 1024;

/// The highest sampling rate accepted, Hz.
pub const MAX_RATE: f64 = 100_000.0;

/// A recording format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EmaFormat {
    /// The project's coil TSV.
    Tsv,
    /// EST Track, ASCII or binary.
    Est,
    /// MOCHA-TIMIT's headerless ASCII (`time flag v1 … v20`).
    MochaAscii,
    /// Carstens AG500 / AG501 `.pos`.
    CarstensPos,
    /// NDI Wave TSV export.
    NdiWave,
    /// Wisconsin XRMB `.txy`.
    Xrmb,
}

impl EmaFormat {
    /// Parses a format name (`tsv`, `est`, `mocha`, `pos`, `wave`, `txy`).
    pub fn from_name(s: &str) -> Option<EmaFormat> {
        Some(match s.to_ascii_lowercase().as_str() {
            "tsv" => EmaFormat::Tsv,
            "est" => EmaFormat::Est,
            "mocha" | "mocha-ascii" => EmaFormat::MochaAscii,
            "pos" | "carstens" | "ag500" | "ag501" => EmaFormat::CarstensPos,
            "wave" | "ndi" | "ndi-wave" => EmaFormat::NdiWave,
            "txy" | "xrmb" => EmaFormat::Xrmb,
            _ => return None,
        })
    }
}

/// How [`read_ema`] reads a file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EmaOptions {
    /// The format; `None`: from the extension and content.
    pub format: Option<EmaFormat>,
    /// Channel-to-coil map, `COIL=X:Y[:Z]` comma-separated (2D channel formats: channel names
    /// or 1-based indices, `-` before one negates it) or `COIL=SENSOR` (3D sensor formats:
    /// sensor number or name); coil names or abbreviations (`TT TB TD LI UI UL LL BN V ML MR`).
    /// Empty: the format's default.
    pub channels: String,
    /// Millimetres per file unit (overrides the format's default).
    pub mm_per_unit: Option<f64>,
    /// Axes of a 3D sensor format as `FORWARD,UP,LEFT` of the device's `x y z`, each optionally
    /// negated (`-y,z,x`); default per format. Ignored where head correction applies.
    pub axes: String,
    /// Skip the head correction from the reference coils.
    pub no_head_correction: bool,
}

/// Coil names and the abbreviations the channel map accepts.
pub const COIL_ALIASES: [(&str, &str); 13] = [
    ("tt", "tongue_tip"),
    ("tb", "tongue_body"),
    ("td", "tongue_dorsum"),
    ("li", "lower_incisor"),
    ("jaw", "lower_incisor"),
    ("ui", "upper_incisor"),
    ("ul", "upper_lip"),
    ("ll", "lower_lip"),
    ("bn", "nose_bridge"),
    ("ref", "nose_bridge"),
    ("v", "velum"),
    ("ml", "mastoid_left"),
    ("mr", "mastoid_right"),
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

fn perr(name: &str, place: String, message: impl Into<String>) -> Error {
    Error::Parse {
        path: name.into(),
        message: format!("{place}: {}", message.into()),
    }
}

fn line_err(name: &str, line: usize, message: impl Into<String>) -> Error {
    perr(name, format!("line {line}"), message)
}

fn byte_err(name: &str, offset: usize, message: impl Into<String>) -> Error {
    perr(name, format!("byte {offset}"), message)
}

fn whole_err(name: &str, message: impl Into<String>) -> Error {
    Error::Parse {
        path: name.into(),
        message: message.into(),
    }
}

/// A file's channels before the coil map: `values[c][i]` is channel `c` at `times[i]`.
#[derive(Debug, Clone, Default)]
struct Channels {
    names: Vec<String>,
    times: Vec<f64>,
    values: Vec<Vec<Option<f64>>>,
}

impl Channels {
    fn with(names: Vec<String>) -> Channels {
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

/// A file's 3D sensors before the coil map: `pos[s][i]`.
#[derive(Debug, Clone, Default)]
struct Sensors {
    names: Vec<String>,
    times: Vec<f64>,
    pos: Vec<Vec<Option<DVec3>>>,
}

fn check_times(name: &str, times: &[f64]) -> Result<()> {
    for (i, w) in times.windows(2).enumerate() {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
            return Err(whole_err(
                name,
                format!(
                    "sample {}: time {} is not after the previous sample's {}",
                    i + 2,
                    w[1],
                    w[0]
                ),
            ));
        }
    }
    if times.len() < 2 {
        return Err(whole_err(name, "fewer than two samples"));
    }
    let span = times[times.len() - 1] - times[0];
    if !(span.is_finite() && span <= 1e5) {
        return Err(whole_err(
            name,
            format!("the samples span {span} s (at most 100000 s)"),
        ));
    }
    Ok(())
}

fn check_rate(name: &str, place: String, rate: f64) -> Result<f64> {
    if !(rate.is_finite() && rate > 0.0 && rate <= MAX_RATE) {
        return Err(perr(
            name,
            place,
            format!("sampling rate {rate} Hz is not in (0, {MAX_RATE}]"),
        ));
    }
    Ok(rate)
}

/// Parses a 2D map `COIL=X:Y[:Z],…` against `ch`, scaling by `mm`.
fn map_channels(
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
fn channel_items<'a>(spec: &'a str, form: &str) -> Result<Vec<(&'a str, String, &'a str)>> {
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
fn map_sensors(
    name: &str,
    s: &Sensors,
    spec: &str,
    axes: &str,
    mm: f64,
    head_correction: bool,
) -> Result<EmaRecording> {
    map_sensors_inner(name, s, spec, axes, mm, head_correction).map_err(|e| match e {
        Error::Invalid(m) => whole_err(name, m),
        e => e,
    })
}

fn map_sensors_inner(
    name: &str,
    s: &Sensors,
    spec: &str,
    axes: &str,
    mm: f64,
    head_correction: bool,
) -> Result<EmaRecording> {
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
}

// ---------------------------------------------------------------------------------------------
// EST Track.

/// MOCHA-TIMIT's channel order (EST channels 0–19 and the headerless ASCII's values 1–20).
pub const MOCHA_CHANNELS: [&str; 20] = [
    "ui_x", "li_x", "ul_x", "ll_x", "tt_x", "ui_y", "li_y", "ul_y", "ll_y", "tt_y", "tb_x", "td_x",
    "v_x", "unused_x", "bn_x", "tb_y", "td_y", "v_y", "unused_y", "bn_y",
];

/// The default map of MOCHA's channels: its `x` grows backwards, so it is negated.
pub const MOCHA_MAP: &str = "UI=-ui_x:ui_y,LI=-li_x:li_y,UL=-ul_x:ul_y,LL=-ll_x:ll_y,TT=-tt_x:tt_y,TB=-tb_x:tb_y,TD=-td_x:td_y,V=-v_x:v_y,BN=-bn_x:bn_y";

/// The default map of mngu0's EST channels (`T1_py`, `T1_pz`…: `py` forward, `pz` up).
pub const MNGU0_MAP: &str = "TT=T1_py:T1_pz,TB=T2_py:T2_pz,TD=T3_py:T3_pz,LI=jaw_py:jaw_pz,UL=upperlip_py:upperlip_pz,LL=lowerlip_py:lowerlip_pz,UI=ref_py:ref_pz";

/// Parses an EST Track file (ASCII or binary) into channels.
fn parse_est(name: &str, bytes: &[u8]) -> Result<Channels> {
    let end_tag = b"EST_Header_End";
    let hend = bytes
        .windows(end_tag.len())
        .position(|w| w == end_tag)
        .ok_or_else(|| whole_err(name, "no EST_Header_End line"))?;
    let header = std::str::from_utf8(&bytes[..hend])
        .map_err(|e| byte_err(name, e.valid_up_to(), "the header is not UTF-8 text"))?;
    let mut data_start = hend + end_tag.len();
    while data_start < bytes.len() && bytes[data_start] != b'\n' {
        data_start += 1;
    }
    data_start = (data_start + 1).min(bytes.len());
    let mut lines = header.lines().enumerate();
    match lines.next() {
        Some((_, l)) if l.trim_start().starts_with("EST_File") => {
            if !l.contains("Track") {
                return Err(line_err(name, 1, "not an EST Track file"));
            }
        }
        _ => return Err(line_err(name, 1, "expected `EST_File Track`")),
    }
    let (mut binary, mut big, mut frames, mut nch, mut breaks) = (false, false, None, None, false);
    let mut chan_names: Vec<(usize, String)> = Vec::new();
    for (li, l) in lines {
        let line = li + 1;
        let mut it = l.split_whitespace();
        let (Some(k), v) = (it.next(), it.next()) else {
            continue;
        };
        let count = |v: Option<&str>, max: usize| -> Result<usize> {
            let n: usize = v
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| line_err(name, line, format!("{k} needs a count")))?;
            if n > max {
                return Err(line_err(name, line, format!("{k} {n} is more than {max}")));
            }
            Ok(n)
        };
        match k {
            "DataType" => match v {
                Some("ascii") => binary = false,
                Some("binary") => binary = true,
                _ => return Err(line_err(name, line, "DataType must be ascii or binary")),
            },
            "ByteOrder" => match v {
                Some("10") => big = true,
                Some("01") => big = false,
                _ => return Err(line_err(name, line, "ByteOrder must be 10 or 01")),
            },
            "NumFrames" => frames = Some(count(v, MAX_SAMPLES)?),
            "NumChannels" => nch = Some(count(v, MAX_CHANNELS)?),
            "BreaksPresent" => breaks = v == Some("true"),
            _ if k.starts_with("Channel_") => {
                let i: usize = k["Channel_".len()..]
                    .parse()
                    .map_err(|_| line_err(name, line, format!("`{k}` is not Channel_N")))?;
                if i >= MAX_CHANNELS {
                    return Err(line_err(name, line, format!("{k}: too many channels")));
                }
                chan_names.push((i, v.unwrap_or("").to_string()));
            }
            _ => {}
        }
    }
    let frames = frames.ok_or_else(|| whole_err(name, "no NumFrames line"))?;
    let nch = nch.ok_or_else(|| whole_err(name, "no NumChannels line"))?;
    let mut names: Vec<String> = (0..nch).map(|i| format!("channel_{i}")).collect();
    for (i, n) in chan_names {
        if i < nch {
            names[i] = n;
        }
    }
    let mut ch = Channels::with(names);
    let flag_cols = usize::from(breaks);
    if binary {
        let per = 4 * (1 + flag_cols + nch);
        let need = frames
            .checked_mul(per)
            .ok_or_else(|| whole_err(name, "NumFrames × NumChannels overflows"))?;
        let data = &bytes[data_start..];
        if data.len() < need {
            return Err(byte_err(
                name,
                data_start + data.len(),
                format!(
                    "the data end after {} of {frames} frames ({per} bytes each)",
                    data.len() / per
                ),
            ));
        }
        let f = |o: usize| -> f64 {
            let b = [data[o], data[o + 1], data[o + 2], data[o + 3]];
            f64::from(if big {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            })
        };
        ch.times.reserve(frames);
        for i in 0..frames {
            let o = i * per;
            let t = f(o);
            if !t.is_finite() {
                return Err(byte_err(name, data_start + o, "time is not finite"));
            }
            let present = !breaks || f(o + 4) != 0.0;
            ch.times.push(t);
            for c in 0..nch {
                let v = f(o + 4 * (1 + flag_cols + c));
                ch.values[c].push((present && v.is_finite()).then_some(v));
            }
        }
    } else {
        let text = std::str::from_utf8(&bytes[data_start..])
            .map_err(|e| byte_err(name, data_start + e.valid_up_to(), "not UTF-8 text"))?;
        let first_line = header.lines().count() + 2;
        parse_ascii_rows(name, text, first_line, nch, breaks, &mut ch)?;
        if ch.times.len() != frames {
            return Err(whole_err(
                name,
                format!("NumFrames is {frames} but {} frames follow", ch.times.len()),
            ));
        }
    }
    check_times(name, &ch.times)?;
    Ok(ch)
}

/// Rows `time [flag] v1 … vN` (whitespace-separated).
fn parse_ascii_rows(
    name: &str,
    text: &str,
    first_line: usize,
    nch: usize,
    breaks: bool,
    ch: &mut Channels,
) -> Result<()> {
    for (li, l) in text.lines().enumerate() {
        let line = first_line + li;
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        let want = 1 + usize::from(breaks) + nch;
        if f.len() != want {
            return Err(line_err(
                name,
                line,
                format!("{} fields, expected {want}", f.len()),
            ));
        }
        if ch.times.len() >= MAX_SAMPLES {
            return Err(line_err(
                name,
                line,
                format!("more than {MAX_SAMPLES} frames"),
            ));
        }
        let num = |s: &str| -> Result<f64> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| line_err(name, line, format!("`{s}` is not a finite number")))
        };
        ch.times.push(num(f[0])?);
        let present = !breaks || num(f[1])? != 0.0;
        for c in 0..nch {
            let s = f[1 + usize::from(breaks) + c];
            let v = if s.eq_ignore_ascii_case("nan") {
                None
            } else {
                Some(num(s)?)
            };
            ch.values[c].push(v.filter(|_| present));
        }
    }
    Ok(())
}

/// MOCHA-TIMIT's headerless ASCII: `time flag v1 … v20` per line (see [`MOCHA_CHANNELS`]).
fn parse_mocha_ascii(name: &str, text: &str) -> Result<Channels> {
    let mut ch = Channels::with(MOCHA_CHANNELS.iter().map(|s| s.to_string()).collect());
    parse_ascii_rows(name, text, 1, 20, true, &mut ch)?;
    check_times(name, &ch.times)?;
    Ok(ch)
}

// ---------------------------------------------------------------------------------------------
// Carstens.

/// AG500's fixed layout: 12 sensors, 200 Hz.
pub const AG500_SENSORS: usize = 12;
/// AG500's sampling rate, Hz.
pub const AG500_RATE: f64 = 200.0;

/// Parses a Carstens `.pos` file: AG501 (`AG50xDATA_V00n` header, its byte length on the next
/// line, `NumberOfChannels=`, `SamplingFrequencyHz=`) or headerless AG500; then per sample and
/// sensor 7 little-endian float32 (`x y z phi theta rms extra`), mm.
fn parse_pos(name: &str, bytes: &[u8]) -> Result<Sensors> {
    let (mut nsens, mut rate, mut start) = (AG500_SENSORS, AG500_RATE, 0usize);
    if bytes.starts_with(b"AG50") {
        let nl = bytes
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| byte_err(name, 0, "no end to the first header line"))?;
        let rest = &bytes[nl + 1..];
        let nl2 = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| byte_err(name, nl + 1, "no header length line"))?;
        let len: usize = std::str::from_utf8(&rest[..nl2])
            .ok()
            .and_then(|s| s.trim().parse().ok())
            .ok_or_else(|| byte_err(name, nl + 1, "the second line is not the header length"))?;
        if len > bytes.len() || len < nl + 1 + nl2 + 1 {
            return Err(byte_err(
                name,
                nl + 1,
                format!(
                    "header length {len} does not fit the file's {} bytes",
                    bytes.len()
                ),
            ));
        }
        let header = String::from_utf8_lossy(&bytes[..len]);
        let mut got_n = false;
        let mut offset = 0usize;
        for l in header.split_inclusive('\n') {
            let t = l.trim();
            if let Some(v) = t.strip_prefix("NumberOfChannels=") {
                nsens = v
                    .trim()
                    .parse()
                    .ok()
                    .filter(|&n: &usize| (1..=MAX_CHANNELS).contains(&n))
                    .ok_or_else(|| byte_err(name, offset, format!("NumberOfChannels `{v}`")))?;
                got_n = true;
            } else if let Some(v) = t.strip_prefix("SamplingFrequencyHz=") {
                let r: f64 = v
                    .trim()
                    .parse()
                    .map_err(|_| byte_err(name, offset, format!("SamplingFrequencyHz `{v}`")))?;
                rate = check_rate(name, format!("byte {offset}"), r)?;
            }
            offset += l.len();
        }
        if !got_n {
            return Err(whole_err(name, "the AG501 header has no NumberOfChannels"));
        }
        start = len;
    }
    let per = nsens * 7 * 4;
    let data = &bytes[start..];
    if data.len() % per != 0 {
        return Err(byte_err(
            name,
            start + data.len() / per * per,
            format!(
                "{} bytes of data are not whole samples of {nsens} sensors × 7 float32 ({per} bytes)",
                data.len()
            ),
        ));
    }
    let n = data.len() / per;
    if n > MAX_SAMPLES {
        return Err(whole_err(name, format!("more than {MAX_SAMPLES} samples")));
    }
    let mut s = Sensors {
        names: (1..=nsens).map(|i| i.to_string()).collect(),
        times: (0..n).map(|i| i as f64 / rate).collect(),
        pos: vec![Vec::with_capacity(n); nsens],
    };
    let f = |o: usize| {
        f64::from(f32::from_le_bytes([
            data[o],
            data[o + 1],
            data[o + 2],
            data[o + 3],
        ]))
    };
    for i in 0..n {
        for (k, series) in s.pos.iter_mut().enumerate() {
            let o = i * per + k * 28;
            let p = DVec3::new(f(o), f(o + 4), f(o + 8));
            series.push(p.is_finite().then_some(p));
        }
    }
    check_times(name, &s.times)?;
    Ok(s)
}

// ---------------------------------------------------------------------------------------------
// NDI Wave.

/// Parses an NDI Wave TSV export: a header line; the first column is the time (s); each sensor
/// is a group of columns ending `Tx Ty Tz` (its number from `Sensor N` in the name, else its
/// order), with a preceding `State`/`Status` column where a value other than `OK` is a gap.
fn parse_wave(name: &str, text: &str) -> Result<Sensors> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| whole_err(name, "empty file"))?;
    let cols: Vec<String> = header.split('\t').map(|s| s.trim().to_string()).collect();
    if cols.len() > 16 * MAX_CHANNELS {
        return Err(line_err(name, 1, "too many columns"));
    }
    let ends = |c: &str, s: &str| c.to_ascii_lowercase().ends_with(&s.to_ascii_lowercase());
    let mut groups: Vec<(String, [usize; 3], Option<usize>)> = Vec::new();
    for (i, c) in cols.iter().enumerate() {
        if ends(c, "tx")
            && i + 2 < cols.len()
            && ends(&cols[i + 1], "ty")
            && ends(&cols[i + 2], "tz")
        {
            let state = (0..i)
                .rev()
                .take(8)
                .find(|&j| {
                    let l = cols[j].to_ascii_lowercase();
                    l.ends_with("state") || l.ends_with("status")
                })
                .filter(|&j| groups.last().is_none_or(|g| j > g.1[2]));
            let label = c[..c.len() - 2].trim().to_string();
            let num = label
                .split_whitespace()
                .find_map(|w| w.parse::<usize>().ok())
                .map(|n| n.to_string())
                .unwrap_or_else(|| (groups.len() + 1).to_string());
            groups.push((num, [i, i + 1, i + 2], state));
        }
    }
    if groups.is_empty() {
        return Err(line_err(name, 1, "no `Tx Ty Tz` columns in the header"));
    }
    let mut s = Sensors {
        names: groups.iter().map(|g| g.0.clone()).collect(),
        times: Vec::new(),
        pos: vec![Vec::new(); groups.len()],
    };
    for (li, l) in lines {
        let line = li + 1;
        let f: Vec<&str> = l.split('\t').map(str::trim).collect();
        if f.len() < cols.len() {
            return Err(line_err(
                name,
                line,
                format!("{} fields, the header has {}", f.len(), cols.len()),
            ));
        }
        if s.times.len() >= MAX_SAMPLES {
            return Err(line_err(
                name,
                line,
                format!("more than {MAX_SAMPLES} samples"),
            ));
        }
        let t: f64 = f[0]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| line_err(name, line, format!("time `{}` is not a number", f[0])))?;
        s.times.push(t);
        for (g, series) in groups.iter().zip(&mut s.pos) {
            let ok = g.2.is_none_or(|j| f[j].eq_ignore_ascii_case("ok"));
            let mut p = DVec3::ZERO;
            let mut missing = !ok;
            for (a, &c) in g.1.iter().enumerate() {
                let v = f[c];
                if v.is_empty() || v.eq_ignore_ascii_case("nan") {
                    missing = true;
                    continue;
                }
                p[a] = v
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| line_err(name, line, format!("`{v}` is not a number")))?;
            }
            series.push((!missing).then_some(p));
        }
    }
    check_times(name, &s.times)?;
    Ok(s)
}

// ---------------------------------------------------------------------------------------------
// XRMB.

/// The XRMB pellets in file order.
pub const XRMB_PELLETS: [&str; 8] = ["ul", "ll", "t1", "t2", "t3", "t4", "mi", "mm"];

/// XRMB's missing-value code, µm.
pub const XRMB_MISSING: f64 = 1_000_000.0;

/// The default map of XRMB's pellets (origin at the upper incisors, `x` forward along the
/// maxillary occlusal plane, `y` up).
pub const XRMB_MAP: &str = "UL=ul_x:ul_y,LL=ll_x:ll_y,TT=t1_x:t1_y,TB=t2_x:t2_y,TD=t3_x:t3_y,tongue_back=t4_x:t4_y,LI=mi_x:mi_y,jaw_molar=mm_x:mm_y";

/// Parses a `.txy` file: whitespace-separated rows `time_ms x1 y1 … x8 y8` (µm).
fn parse_txy(name: &str, text: &str) -> Result<Channels> {
    let mut names = Vec::new();
    for p in XRMB_PELLETS {
        names.push(format!("{p}_x"));
        names.push(format!("{p}_y"));
    }
    let mut ch = Channels::with(names);
    for (li, l) in text.lines().enumerate() {
        let line = li + 1;
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 17 {
            return Err(line_err(
                name,
                line,
                format!(
                    "{} fields, expected 17 (time and x y of 8 pellets)",
                    f.len()
                ),
            ));
        }
        if ch.times.len() >= MAX_SAMPLES {
            return Err(line_err(
                name,
                line,
                format!("more than {MAX_SAMPLES} samples"),
            ));
        }
        let mut v = [0.0f64; 17];
        for (k, s) in f.iter().enumerate() {
            v[k] = s
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| line_err(name, line, format!("`{s}` is not a number")))?;
        }
        ch.times.push(v[0] / 1000.0);
        for c in 0..16 {
            let x = v[1 + c];
            ch.values[c].push((x != XRMB_MISSING).then_some(x));
        }
    }
    // A pellet is missing as a whole where either coordinate is.
    for p in 0..8 {
        for i in 0..ch.times.len() {
            if ch.values[2 * p][i].is_none() || ch.values[2 * p + 1][i].is_none() {
                ch.values[2 * p][i] = None;
                ch.values[2 * p + 1][i] = None;
            }
        }
    }
    check_times(name, &ch.times)?;
    Ok(ch)
}

// ---------------------------------------------------------------------------------------------
// Dispatch.

/// Guesses a file's format from its extension and first bytes.
pub fn detect(path: &Path, bytes: &[u8]) -> EmaFormat {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if bytes.starts_with(b"EST_File") {
        return EmaFormat::Est;
    }
    match ext.as_str() {
        "pos" => return EmaFormat::CarstensPos,
        "txy" => return EmaFormat::Xrmb,
        "est" => return EmaFormat::Est,
        _ => {}
    }
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
    let first = head.lines().next().unwrap_or("");
    if first
        .split('\t')
        .any(|c| c.trim().eq_ignore_ascii_case("time"))
        && first.contains("_x")
    {
        return EmaFormat::Tsv;
    }
    if first.contains("Tx") && first.contains("Tz") {
        return EmaFormat::NdiWave;
    }
    let nf = first.split_whitespace().count();
    if nf == 22 {
        return EmaFormat::MochaAscii;
    }
    if nf == 17 {
        return EmaFormat::Xrmb;
    }
    EmaFormat::Tsv
}

/// The default coil map of an EST file, from its channel names (MOCHA's `ui_x…`, mngu0's
/// `T1_py…`).
fn est_default(ch: &Channels) -> (&'static str, f64) {
    let has = |n: &str| ch.names.iter().any(|m| m.eq_ignore_ascii_case(n));
    if has("T1_py") {
        (MNGU0_MAP, 1.0)
    } else {
        (MOCHA_MAP, 0.01)
    }
}

/// Reads an EMA recording in any supported format (see the module docs); errors name the file
/// and the line or byte.
pub fn read_ema(path: &Path, options: &EmaOptions) -> Result<EmaRecording> {
    let name = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() > 4 << 30 {
        return Err(whole_err(&name, "larger than 4 GiB"));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_ema(&name, path, &bytes, options)
}

/// [`read_ema`] on bytes already read (`path` for the extension only).
pub fn parse_ema(
    name: &str,
    path: &Path,
    bytes: &[u8],
    options: &EmaOptions,
) -> Result<EmaRecording> {
    let format = options.format.unwrap_or_else(|| detect(path, bytes));
    let text = || {
        std::str::from_utf8(bytes).map_err(|e| byte_err(name, e.valid_up_to(), "not UTF-8 text"))
    };
    let map = |default: &str| -> String {
        if options.channels.trim().is_empty() {
            default.to_string()
        } else {
            options.channels.clone()
        }
    };
    // `default`: the map is the format's own (absent channels skipped), not the user's.
    let default_map = options.channels.trim().is_empty();
    let rec = match format {
        EmaFormat::Tsv => {
            let t = crate::phoneme::read::decode_text(name, bytes)?;
            EmaRecording::parse(name, &t)?
        }
        EmaFormat::Est => {
            let ch = parse_est(name, bytes)?;
            let (m, mm) = est_default(&ch);
            map_channels(
                name,
                &ch,
                &map(m),
                options.mm_per_unit.unwrap_or(mm),
                default_map,
            )?
        }
        EmaFormat::MochaAscii => {
            let ch = parse_mocha_ascii(name, text()?)?;
            map_channels(
                name,
                &ch,
                &map(MOCHA_MAP),
                options.mm_per_unit.unwrap_or(0.01),
                default_map,
            )?
        }
        EmaFormat::Xrmb => {
            let ch = parse_txy(name, text()?)?;
            let mut r = map_channels(
                name,
                &ch,
                &map(XRMB_MAP),
                options.mm_per_unit.unwrap_or(0.001),
                default_map,
            )?;
            // The coordinates' origin is the upper incisors' tip: a head-fixed reference coil.
            if r.index("upper_incisor").is_none() {
                r.names.push("upper_incisor".into());
                r.coils.push(vec![Some(DVec3::ZERO); r.times.len()]);
            }
            r
        }
        EmaFormat::CarstensPos => {
            let s = parse_pos(name, bytes)?;
            let default = "TT=1,TB=2,TD=3,LI=4,UL=5,LL=6,UI=7,BN=8,ML=9,MR=10";
            map_sensors(
                name,
                &s,
                &map(default),
                if options.axes.is_empty() {
                    "x,z,-y"
                } else {
                    &options.axes
                },
                options.mm_per_unit.unwrap_or(1.0),
                !options.no_head_correction,
            )?
        }
        EmaFormat::NdiWave => {
            let s = parse_wave(name, text()?)?;
            let default = "TT=1,TB=2,TD=3,LI=4,UL=5,LL=6,UI=7,BN=8,ML=9,MR=10";
            let spec = map(default);
            // The default map names sensors the file may lack: keep those it has.
            let spec = if options.channels.trim().is_empty() {
                spec.split(',')
                    .filter(|i| {
                        i.split_once('=')
                            .is_some_and(|(_, n)| s.names.iter().any(|m| m == n.trim()))
                    })
                    .collect::<Vec<_>>()
                    .join(",")
            } else {
                spec
            };
            map_sensors(
                name,
                &s,
                &spec,
                if options.axes.is_empty() {
                    "-y,z,x"
                } else {
                    &options.axes
                },
                options.mm_per_unit.unwrap_or(1.0),
                !options.no_head_correction,
            )?
        }
    };
    if rec.times.len() < 2 {
        return Err(whole_err(name, "fewer than two samples"));
    }
    Ok(rec)
}

/// Reads a marker recording: C3D (`.c3d`) or QTM TSV.
pub fn read_markers(path: &Path) -> Result<MarkerRecording> {
    let is_c3d = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d"));
    if is_c3d {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        super::c3d::parse(&path.display().to_string(), &bytes)
    } else {
        MarkerRecording::read(path)
    }
}
