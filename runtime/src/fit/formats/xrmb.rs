//! Wisconsin X-ray Microbeam `.txy`.

use super::channels::Channels;
use super::{check_times, line_err, MAX_SAMPLES};
use crate::error::Result;

/// The XRMB pellets in file order.
pub const XRMB_PELLETS: [&str; 8] = ["ul", "ll", "t1", "t2", "t3", "t4", "mi", "mm"];

/// XRMB's missing-value code, µm.
pub const XRMB_MISSING: f64 = 1_000_000.0;

/// The default map of XRMB's pellets (origin at the upper incisors, `x` forward along the
/// maxillary occlusal plane, `y` up).
pub const XRMB_MAP: &str = "UL=ul_x:ul_y,LL=ll_x:ll_y,TT=t1_x:t1_y,TB=t2_x:t2_y,TD=t3_x:t3_y,tongue_back=t4_x:t4_y,LI=mi_x:mi_y,jaw_molar=mm_x:mm_y";

/// Parses a `.txy` file: whitespace-separated rows `time_ms x1 y1 … x8 y8` (µm).
pub(super) fn parse_txy(name: &str, text: &str) -> Result<Channels> {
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
