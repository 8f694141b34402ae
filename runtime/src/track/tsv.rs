//! The track TSV format:
//!
//! ```text
//! # talkinghead-track 1
//! # rate_hz 60
//! time<TAB>jaw_open<TAB>lip_rounding<TAB>…
//! 0.000000<TAB>0.12<TAB>0
//! 0.016667<TAB>0.13<TAB>0
//! ```
//!
//! (`<TAB>` stands for a tab character.) Lines starting with `#` are comments; `# rate_hz R` gives the rate (when absent it comes from
//! the first two times). The header row names the columns; the first must be `time` (seconds).
//! Each time must equal `start + i / rate` within a tenth of a frame. Values are numbers; `nan`
//! marks an absent value.

use super::Track;
use crate::error::{Error, Result};

/// First line of files this runtime writes.
pub const FORMAT_LINE: &str = "# talkinghead-track 1";

pub(crate) fn write(t: &Track) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "{FORMAT_LINE}");
    let _ = writeln!(s, "# rate_hz {}", t.rate());
    let _ = writeln!(s, "time\t{}", t.names().join("\t"));
    for i in 0..t.len() {
        let _ = write!(s, "{:.6}", t.time(i));
        for v in t.frame(i) {
            let _ = write!(s, "\t{v}");
        }
        s.push('\n');
    }
    s
}

/// Parses track TSV text; `name` names the input in errors (which give the line).
pub fn read_tsv(name: &str, text: &str) -> Result<Track> {
    let err = |line: usize, m: String| Error::parse(name, format!("line {line}: {m}"));
    let mut rate: Option<f64> = None;
    let mut header: Option<Vec<String>> = None;
    let mut rows: Vec<(usize, f64, Vec<f32>)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            let mut f = c.split_whitespace();
            if f.next() == Some("rate_hz") {
                let v = f.next().unwrap_or("");
                match v.parse::<f64>() {
                    Ok(r) if r.is_finite() && r > 0.0 && r <= 1e6 => rate = Some(r),
                    _ => return Err(err(n, format!("rate `{v}` is not a positive number"))),
                }
            }
            continue;
        }
        let fields: Vec<&str> = line.split('\t').collect();
        let Some(h) = &header else {
            if fields[0].trim() != "time" {
                return Err(err(n, "the header's first column must be `time`".into()));
            }
            header = Some(fields[1..].iter().map(|s| s.trim().to_string()).collect());
            continue;
        };
        if fields.len() != h.len() + 1 {
            return Err(err(
                n,
                format!("{} fields, the header has {}", fields.len(), h.len() + 1),
            ));
        }
        let t: f64 = match fields[0].trim().parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => return Err(err(n, format!("time `{}` is not a number", fields[0]))),
        };
        crate::limits::check_time(t.abs(), "time").map_err(|m| err(n, m))?;
        let mut vals = Vec::with_capacity(h.len());
        for (k, f) in fields[1..].iter().enumerate() {
            match f.trim().parse::<f32>() {
                Ok(v) if !v.is_infinite() => vals.push(v),
                _ => {
                    return Err(err(
                        n,
                        format!("value `{f}` of column `{}` is not a number", h[k]),
                    ))
                }
            }
        }
        rows.push((n, t, vals));
    }
    let names = header.ok_or_else(|| Error::parse(name, "no header line (`time\t…`)"))?;
    let rate = match rate {
        Some(r) => r,
        None => match rows.as_slice() {
            [a, b, ..] if b.1 > a.1 => 1.0 / (b.1 - a.1),
            [] | [_] => 1.0,
            [_, b, ..] => return Err(err(b.0, "times must increase".into())),
        },
    };
    let start = rows.first().map_or(0.0, |r| r.1);
    let last = start + rows.len() as f64 / rate;
    crate::limits::check_time(last, "the track's end")
        .map_err(|m| err(rows.last().map_or(0, |r| r.0), m))?;
    let mut track =
        Track::new(names, rate, start).map_err(|e| Error::parse(name, e.to_string()))?;
    for (i, (n, t, vals)) in rows.iter().enumerate() {
        let expect = start + i as f64 / rate;
        if (t - expect).abs() > 0.1 / rate + 1e-6 {
            return Err(err(
                *n,
                format!("time {t} is not {expect:.6} (frame {i} at {rate} Hz)"),
            ));
        }
        track
            .push_frame(vals)
            .map_err(|e| Error::parse(name, format!("line {n}: {e}")))?;
    }
    Ok(track)
}
