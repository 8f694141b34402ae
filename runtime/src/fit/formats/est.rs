//! EST Track (Edinburgh Speech Tools; MOCHA-TIMIT, mngu0), ASCII and binary, and MOCHA-TIMIT's
//! headerless ASCII variant.

use super::channels::Channels;
use super::{byte_err, check_times, line_err, whole_err, MAX_CHANNELS, MAX_SAMPLES};
use crate::error::Result;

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
pub(super) fn parse_est(name: &str, bytes: &[u8]) -> Result<Channels> {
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
pub(super) fn parse_mocha_ascii(name: &str, text: &str) -> Result<Channels> {
    let mut ch = Channels::with(MOCHA_CHANNELS.iter().map(|s| s.to_string()).collect());
    parse_ascii_rows(name, text, 1, 20, true, &mut ch)?;
    check_times(name, &ch.times)?;
    Ok(ch)
}

/// The default coil map of an EST file, from its channel names (MOCHA's `ui_x…`, mngu0's
/// `T1_py…`).
pub(super) fn est_default(ch: &Channels) -> (&'static str, f64) {
    let has = |n: &str| ch.names.iter().any(|m| m.eq_ignore_ascii_case(n));
    if has("T1_py") {
        (MNGU0_MAP, 1.0)
    } else {
        (MOCHA_MAP, 0.01)
    }
}
