//! Oculus/Meta OVRLipSync viseme frames (15 visemes, one weight each per frame at a frame
//! rate) as a timeline of the **dominant** viseme.
//!
//! CSV (comma, semicolon or tab separated; `#` starts a comment line):
//!
//! ```text
//! # frame_rate = 100
//! sil,PP,FF,TH,DD,kk,CH,SS,nn,RR,aa,E,ih,oh,ou
//! 1,0,0,0,0,0,0,0,0,0,0,0,0,0,0
//! …
//! ```
//!
//! The header names the columns (any order, case-insensitive; visemes it lacks weigh 0); a
//! `time` (or `t`, `time_s`) column gives each frame's start in seconds, else the frame rate
//! comes from a `# frame_rate = R` (or `fps`) comment line and frame `i` starts at `i / R`.
//!
//! JSON: `{"frame_rate": 100, "frames": [[15 weights], …]}` in the order above, or with
//! `"visemes": ["sil", "PP", …]` naming the order, and `"start"` seconds (default 0).
//!
//! Each frame's viseme is the one of greatest weight (a frame of all zeros is silence);
//! consecutive frames with the same viseme form one segment, and a run shorter than
//! [`MIN_RUN_S`] joins the run before it (flicker between two close visemes is not a
//! phone). Each viseme stands for one phone of the inventory ([`OCULUS_VISEMES`]), which the
//! coarticulation then blends like any phone; the weights themselves are not blended.

use serde_json::Value;

use super::raw::{RawLabel, RawLabels};
use super::symbols::SymbolSet;

/// The shortest run of one dominant viseme kept as its own segment, seconds.
pub const MIN_RUN_S: f64 = 0.03;

/// The 15 OVRLipSync visemes in their order, with the phone of the inventory standing for
/// each (Meta's table: sil, PP p b m, FF f v, TH θ ð, DD t d, kk k ɡ, CH tʃ dʒ ʃ, SS s z,
/// nn n l, RR ɹ, aa ɑ, E e, ih ɪ, oh o, ou u).
pub const OCULUS_VISEMES: [(&str, &str); 15] = [
    ("sil", "_"),
    ("PP", "p"),
    ("FF", "f"),
    ("TH", "θ"),
    ("DD", "d"),
    ("kk", "k"),
    ("CH", "tʃ"),
    ("SS", "s"),
    ("nn", "n"),
    ("RR", "ɹ"),
    ("aa", "ɑ"),
    ("E", "e"),
    ("ih", "ɪ"),
    ("oh", "o"),
    ("ou", "u"),
];

fn viseme_index(name: &str) -> Option<usize> {
    let n = name.trim();
    let n = match n.get(..7) {
        Some(p) if p.eq_ignore_ascii_case("viseme_") => &n[7..],
        _ => n,
    };
    OCULUS_VISEMES
        .iter()
        .position(|(v, _)| v.eq_ignore_ascii_case(n))
}

/// Whether parsed JSON looks like viseme frames (`frames` with a frame rate).
pub(crate) fn looks_like(v: &Value) -> bool {
    v.get("frames").is_some_and(Value::is_array)
        && (v.get("frame_rate").is_some() || v.get("fps").is_some())
}

fn split(line: &str) -> impl Iterator<Item = &str> {
    line.split([',', ';', '\t']).map(str::trim)
}

fn check_rate(r: f64, place: &str) -> Result<f64, String> {
    if r.is_finite() && (0.1..=10_000.0).contains(&r) {
        Ok(r)
    } else {
        Err(format!("{place}: frame rate {r} is not in [0.1, 10000]"))
    }
}

/// One frame: its start (seconds), dominant viseme, and the place it came from.
struct Frame {
    start: f64,
    viseme: usize,
    place: usize,
}

fn dominant(weights: &[f64]) -> usize {
    let mut best = 0;
    for (i, &w) in weights.iter().enumerate() {
        if w > weights[best] {
            best = i;
        }
    }
    if weights.iter().all(|&w| w <= 0.0) {
        0
    } else {
        best
    }
}

pub(crate) fn parse_csv(text: &str) -> Result<RawLabels, String> {
    let mut rate = None;
    let mut header: Option<(Vec<Option<usize>>, Option<usize>)> = None;
    let mut frames = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let n = k + 1;
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if let Some(c) = t.strip_prefix('#') {
            let c = c.trim().to_ascii_lowercase();
            for key in ["frame_rate", "fps"] {
                if let Some(v) = c.strip_prefix(key) {
                    let v = v.trim_start_matches([' ', '=', ':']).trim();
                    let r = super::raw::number(v, "frame rate", n)?;
                    rate = Some(check_rate(r, &format!("line {n}"))?);
                }
            }
            continue;
        }
        let Some((cols, time_col)) = &header else {
            let mut cols = Vec::new();
            let mut time_col = None;
            for (i, c) in split(t).enumerate() {
                if ["time", "t", "time_s"].contains(&c.to_ascii_lowercase().as_str()) {
                    time_col = Some(i);
                    cols.push(None);
                } else {
                    cols.push(Some(viseme_index(c).ok_or_else(|| {
                        format!("line {n}: column `{c}` is not an Oculus viseme (sil PP FF TH DD kk CH SS nn RR aa E ih oh ou) or `time`")
                    })?));
                }
            }
            if cols.len() > 64 {
                return Err(format!("line {n}: more than 64 columns"));
            }
            header = Some((cols, time_col));
            continue;
        };
        let cells: Vec<&str> = split(t).collect();
        if cells.len() != cols.len() {
            return Err(format!(
                "line {n}: {} values for {} columns",
                cells.len(),
                cols.len()
            ));
        }
        let mut w = [0.0f64; 15];
        let mut start = None;
        for (i, cell) in cells.iter().enumerate() {
            let v = super::raw::number(cell, &format!("column {}", i + 1), n)?;
            match cols[i] {
                Some(j) => w[j] = v,
                None => start = Some(v),
            }
        }
        let start = match (start, rate, time_col) {
            (Some(s), _, _) => s,
            (None, Some(r), None) => frames.len() as f64 / r,
            _ => {
                return Err(format!(
                    "line {n}: no `time` column and no `# frame_rate = R` line before the frames"
                ))
            }
        };
        frames.push(Frame {
            start,
            viseme: dominant(&w),
            place: n,
        });
    }
    let step = rate.map(|r| 1.0 / r);
    segments(frames, step, "line")
}

pub(crate) fn parse_json(text: &str) -> Result<RawLabels, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("line {}: {e}", e.line()))?;
    parse_value(&v)
}

pub(crate) fn parse_value(v: &Value) -> Result<RawLabels, String> {
    let rate = v
        .get("frame_rate")
        .or_else(|| v.get("fps"))
        .and_then(Value::as_f64)
        .ok_or("no `frame_rate` (frames a second)")?;
    let rate = check_rate(rate, "`frame_rate`")?;
    let start = match v.get("start") {
        None => 0.0,
        Some(s) => s
            .as_f64()
            .filter(|s| s.is_finite() && *s >= 0.0)
            .ok_or("`start` is not a number ≥ 0")?,
    };
    let order: Vec<usize> = match v.get("visemes") {
        None => (0..15).collect(),
        Some(names) => names
            .as_array()
            .ok_or("`visemes` is not a list of names")?
            .iter()
            .enumerate()
            .map(|(i, n)| {
                n.as_str()
                    .and_then(viseme_index)
                    .ok_or_else(|| format!("`visemes` entry {}: not an Oculus viseme", i + 1))
            })
            .collect::<Result<_, _>>()?,
    };
    let list = v
        .get("frames")
        .and_then(Value::as_array)
        .ok_or("`frames` is not a list")?;
    let mut frames = Vec::with_capacity(list.len());
    for (k, f) in list.iter().enumerate() {
        let n = k + 1;
        let ws = f
            .as_array()
            .filter(|a| a.len() == order.len())
            .ok_or_else(|| format!("frame {n}: not a list of {} weights", order.len()))?;
        let mut w = [0.0f64; 15];
        for (j, x) in ws.iter().enumerate() {
            w[order[j]] = x
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("frame {n}: weight {} is not a number", j + 1))?;
        }
        frames.push(Frame {
            start: start + k as f64 / rate,
            viseme: dominant(&w),
            place: n,
        });
    }
    segments(frames, Some(1.0 / rate), "frame")
}

/// Dominant-viseme runs to labels; `step` is the last frame's length (else the one before).
fn segments(frames: Vec<Frame>, step: Option<f64>, unit: &str) -> Result<RawLabels, String> {
    // (viseme, start, end, place) runs.
    let mut runs: Vec<(usize, f64, f64, usize)> = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        if !f.start.is_finite() || f.start < 0.0 {
            return Err(format!("{unit} {}: time {} is not ≥ 0", f.place, f.start));
        }
        crate::limits::check_time(f.start, "frame time")
            .map_err(|e| format!("{unit} {}: {e}", f.place))?;
        let end = match frames.get(k + 1) {
            Some(n) => n.start,
            None => match (step, k) {
                (Some(s), _) => f.start + s,
                (None, 0) => f.start + 0.01,
                (None, _) => f.start + (f.start - frames[k - 1].start),
            },
        };
        if end <= f.start {
            return Err(format!(
                "{unit} {}: the next frame's time {end} is not after this one's {}",
                f.place, f.start
            ));
        }
        match runs.last_mut() {
            Some(r) if r.0 == f.viseme => r.2 = end,
            _ => runs.push((f.viseme, f.start, end, f.place)),
        }
    }
    // Short runs join the run before them (the first joins the next).
    let mut merged: Vec<(usize, f64, f64, usize)> = Vec::with_capacity(runs.len());
    for r in runs {
        let only_one = merged.len() == 1;
        match merged.last_mut() {
            Some(m) if r.2 - r.1 < MIN_RUN_S || m.0 == r.0 => m.2 = r.2,
            Some(m) if m.2 - m.1 < MIN_RUN_S && only_one => {
                *m = (r.0, m.1, r.2, m.3);
            }
            _ => merged.push(r),
        }
    }
    Ok(RawLabels {
        labels: merged
            .into_iter()
            .map(|(v, start, end, line)| RawLabel {
                label: OCULUS_VISEMES[v].1.to_string(),
                start,
                end,
                line,
            })
            .collect(),
        symbols: Some(SymbolSet::Ipa),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: usize, w: f64) -> Vec<f64> {
        let mut f = vec![0.0; 15];
        f[0] = 1.0 - w;
        f[v] = w;
        f
    }

    #[test]
    fn every_viseme_phone_is_in_the_inventory() {
        for (v, p) in OCULUS_VISEMES {
            assert!(super::super::lookup(p).is_some(), "{v}: {p}");
        }
    }

    #[test]
    fn dominant_runs_from_csv_and_json_agree() {
        // 100 fps: 10 frames silence, 8 PP, 1 frame of aa flicker, 15 aa, 6 silence.
        let mut rows: Vec<Vec<f64>> = Vec::new();
        rows.extend((0..10).map(|_| frame(0, 0.0)));
        rows.extend((0..8).map(|_| frame(1, 0.8)));
        rows.push(frame(10, 0.7));
        rows.extend((0..2).map(|_| frame(1, 0.8)));
        rows.extend((0..15).map(|_| frame(10, 0.9)));
        rows.extend((0..6).map(|_| frame(0, 0.1)));
        let names: Vec<&str> = OCULUS_VISEMES.iter().map(|v| v.0).collect();
        let mut csv = format!("# frame_rate = 100\n{}\n", names.join(","));
        for r in &rows {
            let cells: Vec<String> = r.iter().map(|x| x.to_string()).collect();
            csv.push_str(&cells.join(","));
            csv.push('\n');
        }
        let a = parse_csv(&csv).unwrap();
        let json = serde_json::json!({"frame_rate": 100, "frames": rows}).to_string();
        let b = parse_json(&json).unwrap();
        let l: Vec<_> = a
            .labels
            .iter()
            .map(|l| (l.label.as_str(), l.start, l.end))
            .collect();
        let m: Vec<_> = b
            .labels
            .iter()
            .map(|l| (l.label.as_str(), l.start, l.end))
            .collect();
        assert_eq!(l.len(), 4, "{l:?}");
        for (x, y) in l.iter().zip(&m) {
            assert_eq!(x.0, y.0);
            assert!(
                (x.1 - y.1).abs() < 1e-9 && (x.2 - y.2).abs() < 1e-9,
                "{x:?} {y:?}"
            );
        }
        assert_eq!(l[1].0, "p");
        assert!(
            (l[1].1 - 0.10).abs() < 1e-9 && (l[1].2 - 0.21).abs() < 1e-9,
            "{l:?}"
        );
        assert_eq!(l[2].0, "ɑ");
        assert!((l[3].2 - 0.42).abs() < 1e-9);
        // A time column instead of the rate, columns in another order.
        let t = "time;aa;sil;PP\n0;0;1;0\n0.05;0;0;1\n0.1;1;0;0\n0.2;0;1;0\n";
        let c = parse_csv(t).unwrap();
        let l: Vec<_> = c
            .labels
            .iter()
            .map(|l| (l.label.as_str(), l.start, l.end))
            .collect();
        assert_eq!(l[1], ("p", 0.05, 0.1));
        assert_eq!(l[3], ("_", 0.2, 0.30000000000000004));
    }

    #[test]
    fn bad_frames_name_the_place() {
        for (bad, want) in [
            ("sil,PP\n1,0\n", "line 2: no `time` column"),
            ("# fps: 100\nsil,PP,xx\n", "line 2: column `xx`"),
            (
                "# fps: 100\nsil,PP\n1,0\n1\n",
                "line 4: 1 values for 2 columns",
            ),
            ("# fps: 100\nsil,PP\n1,nan\n", "line 3"),
            ("# fps: 0\nsil,PP\n", "line 1: frame rate 0"),
            ("time,sil\n0.2,1\n0.1,1\n", "line 2: the next frame"),
            ("time,sil\n1e9,1\n", "24 h"),
        ] {
            let e = parse_csv(bad).unwrap_err();
            assert!(e.contains(want), "{bad:?}: {e}");
        }
        for (bad, want) in [
            (
                r#"{"frame_rate":100,"frames":[[1,0]]}"#,
                "frame 1: not a list of 15",
            ),
            (r#"{"frame_rate":1e9,"frames":[]}"#, "frame rate"),
            (r#"{"frames":[]}"#, "no `frame_rate`"),
            (
                r#"{"fps":10,"visemes":["sil","zz"],"frames":[]}"#,
                "`visemes` entry 2",
            ),
            (
                r#"{"fps":10,"visemes":["sil","PP"],"frames":[[1,"x"]]}"#,
                "frame 1: weight 2",
            ),
        ] {
            let e = parse_json(bad).unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }
}
