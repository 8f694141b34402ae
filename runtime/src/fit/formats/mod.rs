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
//! ([`EmaOptions::channels`]) overrides each format's default. Head correction (3D formats):
//! where the map has a 6-DOF reference sensor, or three or more reference coils (nose bridge,
//! upper incisor, mastoids), the head's motion is removed from every sample, and with the nose
//! bridge and both mastoids the samples are put in the head frame they define. Every size read from a file is bounded before anything is
//! allocated. Conventions per format: `docs/recordings.md`.

mod channels;
mod est;
mod pos;
mod sensors;
mod wave;
mod xrmb;

use std::path::Path;

use glam::DVec3;

use super::recording::{EmaRecording, MarkerRecording};
use crate::error::{Error, Result};
use channels::map_channels;
pub use channels::{coil_name, COIL_ALIASES};
use est::{est_default, parse_est, parse_mocha_ascii};
pub use est::{MNGU0_MAP, MOCHA_CHANNELS, MOCHA_MAP};
use pos::parse_pos;
pub use pos::{AG500_RATE, AG500_SENSORS};
pub(crate) use sensors::median_point;
use sensors::{map_sensors, Sensors};
use wave::parse_wave;
use xrmb::parse_txy;
pub use xrmb::{XRMB_MAP, XRMB_MISSING, XRMB_PELLETS};

/// The most samples (frames) a file may hold.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The default coil map of the sensor formats (Carstens POS, NDI Wave): sensor 1 the tongue
/// tip, 2 its blade, and so on.
const SENSOR_MAP: &str = "TT=1,TB=2,TD=3,LI=4,UL=5,LL=6,UI=7,BN=8,ML=9,MR=10";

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
    /// sensor number or name); coil names or abbreviations (`TT TB TD LI UI UL LL BN V ML MR
    /// H6D`).
    /// Empty: the format's default.
    pub channels: String,
    /// Millimetres per file unit (overrides the format's default).
    pub mm_per_unit: Option<f64>,
    /// Axes of a 3D sensor format as `FORWARD,UP,LEFT` of the device's `x y z`, each optionally
    /// negated (`-y,z,x`); default per format. Ignored where the nose bridge and both mastoids
    /// define the head frame.
    pub axes: String,
    /// Skip the head correction from the reference coils.
    pub no_head_correction: bool,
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
    // Sensor formats: `spec` on `s`, with the user's axes or the format's `axes`.
    let sensors = |s: &Sensors, spec: &str, axes: &str| {
        let axes = if options.axes.is_empty() {
            axes
        } else {
            &options.axes
        };
        map_sensors(
            name,
            s,
            spec,
            axes,
            options.mm_per_unit.unwrap_or(1.0),
            !options.no_head_correction,
        )
    };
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
            sensors(&s, &map(SENSOR_MAP), "x,z,-y")?
        }
        EmaFormat::NdiWave => {
            let s = parse_wave(name, text()?)?;
            let spec = map(SENSOR_MAP);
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
            sensors(&s, &spec, "-y,z,x")?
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
