//! Recording formats: Qualisys QTM marker TSV exports and EMA coil TSV files (see
//! `docs/recordings.md`).
//!
//! Markers are 3D positions in millimetres in the motion-capture system's frame; a missing marker
//! (a gap) is `None`. EMA coils are midsagittal positions in millimetres, `x` towards the lips,
//! `y` up (an optional `z` is kept), sampled at any rate given by a `time` column in seconds.

use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;

use crate::error::{Error, Result};

/// A Qualisys QTM marker recording: `frames[i][m]` is marker `m` at time `i / rate`, in
/// millimetres, `None` where the marker was not seen.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerRecording {
    /// Marker names (`MARKER_NAMES`), unique.
    pub names: Vec<String>,
    /// Frame rate, frames per second (`FREQUENCY`), positive.
    pub rate: f64,
    /// One row per frame, one entry per marker.
    pub frames: Vec<Vec<Option<DVec3>>>,
}

/// The coil names the pipeline knows (others are kept and reported).
pub const COIL_NAMES: [&str; 9] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "tongue_back",
    "lower_incisor",
    "jaw_molar",
    "upper_incisor",
    "upper_lip",
    "lower_lip",
];

/// An EMA recording: `coils[c][i]` is coil `c` at `times[i]` seconds, `(x, y, z)` in
/// millimetres (`z` is 0 when the file has no `_z` column); `None` where a value is missing.
#[derive(Debug, Clone, PartialEq)]
pub struct EmaRecording {
    /// Coil names, unique.
    pub names: Vec<String>,
    /// Sample times, seconds, strictly increasing.
    pub times: Vec<f64>,
    /// Per coil, per sample.
    pub coils: Vec<Vec<Option<DVec3>>>,
    /// Whether the file had `_z` columns.
    pub has_z: bool,
}

fn parse_err(name: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Parse {
        path: name.into(),
        message: format!("line {line}: {}", message.into()),
    }
}

fn read_text(path: &Path) -> Result<String> {
    let bytes = crate::limits::read_file(path, crate::limits::MAX_RECORDING_FILE_BYTES)?;
    crate::phoneme::read::decode_text(&path.display().to_string(), &bytes)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn parse_num(name: &str, line: usize, field: &str) -> Result<f64> {
    let v: f64 = field
        .trim()
        .parse()
        .map_err(|_| parse_err(name, line, format!("`{field}` is not a number")))?;
    if !v.is_finite() {
        return Err(parse_err(name, line, format!("`{field}` is not finite")));
    }
    Ok(v)
}

impl MarkerRecording {
    /// Index of marker `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Time of frame `i`, seconds.
    pub fn time(&self, i: usize) -> f64 {
        i as f64 / self.rate
    }

    /// Parses a QTM TSV export. Header lines are `KEY<TAB>values…` (`NO_OF_FRAMES`,
    /// `NO_OF_MARKERS`, `FREQUENCY`, `MARKER_NAMES`, others ignored); then one line per frame
    /// with X Y Z per marker (optionally preceded by `Frame` and `Time` columns when the header
    /// has a `Frame Time` line). A gap is an empty field, `NaN`, or `0 0 0` for all three.
    pub fn parse(name: &str, text: &str) -> Result<MarkerRecording> {
        let mut frames_declared: Option<usize> = None;
        let mut markers_declared: Option<usize> = None;
        let mut rate: Option<f64> = None;
        let mut names: Option<Vec<String>> = None;
        let mut leading = 0usize;
        let mut frames = Vec::new();
        for (li, raw) in text.lines().enumerate() {
            let line = li + 1;
            let l = raw.trim_end_matches('\r');
            if l.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = l.split('\t').collect();
            let key = fields[0].trim();
            let first_is_num = key.parse::<f64>().is_ok() || key.is_empty();
            if !first_is_num {
                match key {
                    "NO_OF_FRAMES" | "NO_OF_MARKERS" => {
                        let v = fields
                            .get(1)
                            .and_then(|f| f.trim().parse::<usize>().ok())
                            .ok_or_else(|| parse_err(name, line, format!("{key} needs a count")))?;
                        if key == "NO_OF_FRAMES" {
                            frames_declared = Some(v);
                        } else {
                            markers_declared = Some(v);
                        }
                    }
                    "FREQUENCY" => {
                        let v = parse_num(name, line, fields.get(1).copied().unwrap_or(""))?;
                        if v <= 0.0 || v > super::formats::MAX_RATE {
                            return Err(parse_err(
                                name,
                                line,
                                format!(
                                    "FREQUENCY {v} is not in (0, {}] Hz",
                                    super::formats::MAX_RATE
                                ),
                            ));
                        }
                        rate = Some(v);
                    }
                    "MARKER_NAMES" => {
                        let n: Vec<String> = fields[1..]
                            .iter()
                            .map(|s| s.trim().to_string())
                            .filter(|s| !s.is_empty())
                            .collect();
                        for (i, a) in n.iter().enumerate() {
                            if n[..i].contains(a) {
                                return Err(parse_err(
                                    name,
                                    line,
                                    format!("marker `{a}` is named twice"),
                                ));
                            }
                        }
                        names = Some(n);
                    }
                    "Frame" => leading = 2,
                    _ => {}
                }
                continue;
            }
            let names = names
                .as_ref()
                .ok_or_else(|| parse_err(name, line, "data before MARKER_NAMES"))?;
            let nm = names.len();
            let values = &fields[leading.min(fields.len())..];
            if values.len() < 3 * nm {
                return Err(parse_err(
                    name,
                    line,
                    format!(
                        "{} values for {nm} markers (3 per marker expected)",
                        values.len()
                    ),
                ));
            }
            let mut row = Vec::with_capacity(nm);
            for m in 0..nm {
                let mut xyz = [0.0; 3];
                let mut missing = false;
                for k in 0..3 {
                    let f = values[3 * m + k].trim();
                    if f.is_empty() || f.eq_ignore_ascii_case("nan") || f == "-" {
                        missing = true;
                    } else {
                        xyz[k] = parse_num(name, line, f)?;
                    }
                }
                let p = DVec3::from_array(xyz);
                row.push(if missing || p == DVec3::ZERO {
                    None
                } else {
                    Some(p)
                });
            }
            frames.push(row);
        }
        let names = names.ok_or_else(|| Error::Parse {
            path: name.into(),
            message: "no MARKER_NAMES line".into(),
        })?;
        let rate = rate.ok_or_else(|| Error::Parse {
            path: name.into(),
            message: "no FREQUENCY line".into(),
        })?;
        if let Some(n) = markers_declared {
            if n != names.len() {
                return Err(Error::Parse {
                    path: name.into(),
                    message: format!("NO_OF_MARKERS is {n} but {} names are given", names.len()),
                });
            }
        }
        if let Some(n) = frames_declared {
            if n != frames.len() {
                return Err(Error::Parse {
                    path: name.into(),
                    message: format!("NO_OF_FRAMES is {n} but {} frames follow", frames.len()),
                });
            }
        }
        Ok(MarkerRecording {
            names,
            rate,
            frames,
        })
    }

    /// Reads a QTM TSV file.
    pub fn read(path: &Path) -> Result<MarkerRecording> {
        MarkerRecording::parse(&path.display().to_string(), &read_text(path)?)
    }

    /// The QTM TSV text (gaps written as `0.000 0.000 0.000`, as QTM does).
    pub fn to_tsv(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "NO_OF_FRAMES\t{}", self.frames.len());
        let _ = writeln!(s, "NO_OF_CAMERAS\t4");
        let _ = writeln!(s, "NO_OF_MARKERS\t{}", self.names.len());
        let _ = writeln!(s, "FREQUENCY\t{}", self.rate);
        let _ = writeln!(s, "NO_OF_ANALOG\t0");
        let _ = writeln!(s, "ANALOG_FREQUENCY\t0");
        let _ = writeln!(s, "DESCRIPTION\t--");
        let _ = writeln!(s, "TIME_STAMP\t--");
        let _ = writeln!(s, "DATA_INCLUDED\t3D");
        let _ = writeln!(s, "MARKER_NAMES\t{}", self.names.join("\t"));
        for row in &self.frames {
            let mut first = true;
            for p in row {
                let p = p.unwrap_or(DVec3::ZERO);
                for v in [p.x, p.y, p.z] {
                    if !first {
                        s.push('\t');
                    }
                    first = false;
                    let _ = write!(s, "{v:.3}");
                }
            }
            s.push('\n');
        }
        s
    }

    /// Writes a QTM TSV file.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_text(path, &self.to_tsv())
    }
}

impl EmaRecording {
    /// Index of coil `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Coil names not in [`COIL_NAMES`] (kept, but the pipeline does not use them).
    pub fn unknown_coils(&self) -> Vec<&str> {
        self.names
            .iter()
            .map(String::as_str)
            .filter(|n| !COIL_NAMES.contains(n))
            .collect()
    }

    /// Parses an EMA TSV: a header line with `time` and `<coil>_x`, `<coil>_y` (optionally
    /// `<coil>_z`) columns, then one line of numbers per sample; `NaN` or an empty field is a
    /// missing value. Lines starting with `#` are comments.
    pub fn parse(name: &str, text: &str) -> Result<EmaRecording> {
        let mut header: Option<(usize, bool)> = None; // time column, has z
        let mut names: Vec<String> = Vec::new();
        let mut times = Vec::new();
        let mut coils: Vec<Vec<Option<DVec3>>> = Vec::new();
        let mut ncols = 0;
        let mut col_map: Vec<Option<(usize, usize)>> = Vec::new();
        for (li, raw) in text.lines().enumerate() {
            let line = li + 1;
            let l = raw.trim_end_matches('\r');
            if l.trim().is_empty() || l.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = l.split('\t').collect();
            if header.is_none() {
                let mut time_col = None;
                let mut has_z = false;
                for (c, f) in fields.iter().enumerate() {
                    let f = f.trim();
                    if f.eq_ignore_ascii_case("time") {
                        time_col = Some(c);
                        col_map.push(None);
                        continue;
                    }
                    let (coil, axis) = match f.rsplit_once('_') {
                        Some((coil, "x")) => (coil, 0),
                        Some((coil, "y")) => (coil, 1),
                        Some((coil, "z")) => {
                            has_z = true;
                            (coil, 2)
                        }
                        _ => {
                            return Err(parse_err(
                                name,
                                line,
                                format!("column `{f}` is neither `time` nor `<coil>_x|y|z`"),
                            ))
                        }
                    };
                    let ci = match names.iter().position(|n| n == coil) {
                        Some(i) => i,
                        None => {
                            names.push(coil.to_string());
                            names.len() - 1
                        }
                    };
                    if col_map.contains(&Some((ci, axis))) {
                        return Err(parse_err(name, line, format!("column `{f}` appears twice")));
                    }
                    col_map.push(Some((ci, axis)));
                }
                let time_col = time_col.ok_or_else(|| parse_err(name, line, "no `time` column"))?;
                for (ci, n) in names.iter().enumerate() {
                    for axis in 0..2 {
                        if !col_map.contains(&Some((ci, axis))) {
                            return Err(parse_err(
                                name,
                                line,
                                format!("coil `{n}` lacks its `_{}` column", ["x", "y"][axis]),
                            ));
                        }
                    }
                }
                ncols = fields.len();
                coils = vec![Vec::new(); names.len()];
                header = Some((time_col, has_z));
                continue;
            }
            let Some((time_col, _)) = header.as_ref() else {
                continue;
            };
            if fields.len() != ncols {
                return Err(parse_err(
                    name,
                    line,
                    format!("{} fields, the header has {ncols}", fields.len()),
                ));
            }
            let t = parse_num(name, line, fields[*time_col])?;
            if let Some(&last) = times.last() {
                if t <= last {
                    return Err(parse_err(
                        name,
                        line,
                        format!("time {t} is not after the previous sample's {last}"),
                    ));
                }
            }
            times.push(t);
            let mut row = vec![Some(DVec3::ZERO); names.len()];
            for (c, f) in fields.iter().enumerate() {
                let Some((ci, axis)) = col_map[c] else {
                    continue;
                };
                let f = f.trim();
                if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                    row[ci] = None;
                } else if let Some(p) = row[ci].as_mut() {
                    p[axis] = parse_num(name, line, f)?;
                }
            }
            for (ci, p) in row.into_iter().enumerate() {
                coils[ci].push(p);
            }
        }
        let (_, has_z) = header.ok_or_else(|| Error::Parse {
            path: name.into(),
            message: "no header line".into(),
        })?;
        if times.len() < 2 {
            return Err(Error::Parse {
                path: name.into(),
                message: "fewer than two samples".into(),
            });
        }
        let span = times[times.len() - 1] - times[0];
        if !(span.is_finite() && span <= 1e5) {
            return Err(Error::Parse {
                path: name.into(),
                message: format!("the samples span {span} s (at most 100000 s)"),
            });
        }
        Ok(EmaRecording {
            names,
            times,
            coils,
            has_z,
        })
    }

    /// Reads an EMA TSV file.
    pub fn read(path: &Path) -> Result<EmaRecording> {
        EmaRecording::parse(&path.display().to_string(), &read_text(path)?)
    }

    /// The TSV text (missing values written as `NaN`).
    pub fn to_tsv(&self) -> String {
        let mut s = String::from("time");
        for n in &self.names {
            let _ = write!(s, "\t{n}_x\t{n}_y");
            if self.has_z {
                let _ = write!(s, "\t{n}_z");
            }
        }
        s.push('\n');
        for (i, t) in self.times.iter().enumerate() {
            let _ = write!(s, "{t:.5}");
            for c in &self.coils {
                let k = if self.has_z { 3 } else { 2 };
                match c[i] {
                    Some(p) => {
                        for v in &p.to_array()[..k] {
                            let _ = write!(s, "\t{v:.3}");
                        }
                    }
                    None => {
                        for _ in 0..k {
                            s.push_str("\tNaN");
                        }
                    }
                }
            }
            s.push('\n');
        }
        s
    }

    /// Writes an EMA TSV file.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_text(path, &self.to_tsv())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qtm_round_trip_with_gaps() {
        let rec = MarkerRecording {
            names: vec!["a".into(), "b".into()],
            rate: 60.0,
            frames: vec![
                vec![Some(DVec3::new(1.0, 2.0, 3.0)), None],
                vec![
                    Some(DVec3::new(1.5, 2.0, 3.0)),
                    Some(DVec3::new(-4.0, 5.0, 6.25)),
                ],
            ],
        };
        let back = MarkerRecording::parse("t.tsv", &rec.to_tsv()).unwrap();
        assert_eq!(back, rec);
    }

    #[test]
    fn qtm_errors_name_the_line() {
        let text = "FREQUENCY\t60\nMARKER_NAMES\ta\n1\t2\n";
        let e = MarkerRecording::parse("m.tsv", text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.tsv") && e.contains("line 3"), "{e}");
        let text = "FREQUENCY\t60\nMARKER_NAMES\ta\n1\tx\t3\n";
        assert!(MarkerRecording::parse("m.tsv", text).is_err());
        assert!(MarkerRecording::parse("m.tsv", "1\t2\t3\n").is_err());
    }

    #[test]
    fn ema_round_trip_and_errors() {
        let text = "time\ttongue_tip_x\ttongue_tip_y\tfoo_x\tfoo_y\n0.0\t1\t2\t3\t4\n0.005\tNaN\tNaN\t3\t4\n";
        let e = EmaRecording::parse("e.tsv", text).unwrap();
        assert_eq!(e.names, ["tongue_tip", "foo"]);
        assert_eq!(e.coils[0][1], None);
        assert_eq!(e.unknown_coils(), ["foo"]);
        let back = EmaRecording::parse("e.tsv", &e.to_tsv()).unwrap();
        assert_eq!(back, e);
        let bad = "time\ta_x\ta_y\n0.1\t1\t2\n0.1\t1\t2\n";
        let err = EmaRecording::parse("e.tsv", bad).unwrap_err().to_string();
        assert!(err.contains("line 3"), "{err}");
        assert!(EmaRecording::parse("e.tsv", "time\ta_x\n0\t1\n1\t2\n").is_err());
    }
}
