//! HTK/HTS label files: `start end label` a line (an optional fourth field, a score, is
//! ignored); lines with only a label are not timed and rejected.
//!
//! Time units are detected once per file: if every time is an integer, the file is in HTK's
//! 100-nanosecond units (HTS and HTK write these); if any time has a decimal point or an
//! exponent, all are seconds (as wavesurfer and many aligners write). HTS full-context labels
//! (`x^y-a+z=…`) are reduced to their centre phone `a`.
//!
//! Also the ESPS/Festival *xlabel* files that the original MOCHA-TIMIT and mngu0 distributions
//! and Festival's tools write ([`xlabel_body`]): header lines (`signal`, `type`, `color`,
//! `separator ;`, `nfields 1`, `font`, `comment`, …), a line `#`, then `END COLOUR LABEL` a
//! line: the time (seconds) where each label *ends*, the previous end its start (0 for the
//! first), an integer display colour, and the label (its first field where `nfields` gives more,
//! split at the header's `separator`, `;` by default).

use super::raw::{number, RawLabel, RawLabels};

/// Header keywords of an xlabel file.
const XLABEL_KEYWORDS: [&str; 8] = [
    "signal",
    "type",
    "color",
    "colour",
    "separator",
    "nfields",
    "font",
    "comment",
];

/// Where `text` is an xlabel file, the index of the line after its `#` (the body's first).
/// The header (the lines before the first line that is `#` alone) must be empty or all lines
/// that do not start with a number, and the body `TIME COLOUR LABEL` lines; without a header
/// keyword the colour must be one integer throughout (in an HTK file with a `#` comment line the
/// second field is the end time, which grows).
pub(crate) fn xlabel_body(text: &str) -> Option<usize> {
    let lines: Vec<&str> = text.lines().collect();
    let sep = lines.iter().position(|l| l.trim() == "#")?;
    let mut keyword = false;
    for l in &lines[..sep] {
        let Some(w) = l.split_whitespace().next() else {
            continue;
        };
        if w.parse::<f64>().is_ok() {
            return None;
        }
        keyword |= XLABEL_KEYWORDS.contains(&w.to_ascii_lowercase().as_str());
    }
    let mut colours = Vec::new();
    for l in &lines[sep + 1..] {
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f[0].parse::<f64>().is_err() {
            return None;
        }
        colours.push(f.get(1).and_then(|c| c.parse::<i64>().ok()));
    }
    let constant =
        colours.len() >= 2 && colours[0].is_some() && colours.iter().all(|c| *c == colours[0]);
    (keyword || constant).then_some(sep + 1)
}

/// Reads the body of an xlabel file from line index `body` (see [`xlabel_body`]).
fn parse_xlabel(text: &str, body: usize) -> Result<RawLabels, String> {
    let separator = text
        .lines()
        .take(body)
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            (f.next()? == "separator").then(|| f.next().unwrap_or(";").to_string())
        })
        .next()
        .unwrap_or_else(|| ";".to_string());
    let mut out = RawLabels::default();
    let mut start = 0.0;
    for (i, line) in text.lines().enumerate().skip(body) {
        let n = i + 1;
        let mut f = line.split_whitespace();
        let Some(t) = f.next() else {
            continue;
        };
        let end = number(t, "end time", n)?;
        let colour = f.next().unwrap_or("");
        if colour.parse::<i64>().is_err() {
            return Err(format!(
                "line {n}: expected `END COLOUR LABEL` (xlabel), got a colour `{colour}`"
            ));
        }
        let rest: Vec<&str> = f.collect();
        let rest = rest.join(" ");
        let label = rest.split(separator.as_str()).next().unwrap_or("").trim();
        if end < start {
            return Err(format!(
                "line {n}: end time {t} is before the previous label's end {start}"
            ));
        }
        if end > start {
            out.labels.push(RawLabel {
                label: context_phone(label).to_string(),
                start,
                end,
                line: n,
            });
        }
        start = end;
    }
    Ok(out)
}

pub(crate) fn parse(text: &str) -> Result<RawLabels, String> {
    if let Some(body) = xlabel_body(text) {
        return parse_xlabel(text, body);
    }
    let mut rows = Vec::new();
    let mut seconds = false;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let body = line.trim();
        if body.is_empty() || body.starts_with('#') || body == "." || body.starts_with("///") {
            continue;
        }
        let f: Vec<&str> = body.split_whitespace().collect();
        if f.len() < 2 {
            return Err(format!(
                "line {n}: expected `start end label`, got `{body}`"
            ));
        }
        let start = number(f[0], "start time", n)?;
        let end = number(f[1], "end time", n)?;
        if f[..2].iter().any(|s| s.contains(['.', 'e', 'E'])) {
            seconds = true;
        }
        if end < start {
            return Err(format!(
                "line {n}: end time {} is before start time {}",
                f[1], f[0]
            ));
        }
        let label = f.get(2).copied().unwrap_or("");
        rows.push((start, end, context_phone(label).to_string(), n));
    }
    let scale = if seconds { 1.0 } else { 1e-7 };
    let mut out = RawLabels::default();
    for (start, end, label, line) in rows {
        if end == start {
            continue;
        }
        out.labels.push(RawLabel {
            label,
            start: start * scale,
            end: end * scale,
            line,
        });
    }
    Ok(out)
}

/// The centre phone of an HTS full-context label (`a^b-c+d=e@…` → `c`), or the label itself.
fn context_phone(label: &str) -> &str {
    match label.find('-') {
        Some(m) => match label[m + 1..].find('+') {
            Some(p) => &label[m + 1..m + 1 + p],
            None => label,
        },
        None => label,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_units_and_context_labels() {
        let htk = parse("0 1000000 sil\n1000000 2200000 a\n").unwrap();
        assert!((htk.labels[1].start - 0.1).abs() < 1e-12);
        assert!((htk.labels[1].end - 0.22).abs() < 1e-12);
        let sec = parse("0.0 0.1 sil\n0.1 0.22 a\n").unwrap();
        assert!((sec.labels[1].end - 0.22).abs() < 1e-12);
        let hts = parse("0 1000000 x^sil-a+p=x@1_2\n").unwrap();
        assert_eq!(hts.labels[0].label, "a");
        let e = parse("0 1 a\n2 1 b\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("before"), "{e}");
        assert!(parse("0 x a\n").unwrap_err().contains("line 1"));
    }

    #[test]
    fn reads_xlabel_files() {
        // As the original MOCHA-TIMIT and Festival write them: a header, `#`, end times.
        let mocha = "signal fsew0_001\ntype 0\ncolor 121\nseparator ;\nnfields 1\n#\n    0.2450  26 h#\n    0.3175  26 dh\n    0.4200  26 i ; stressed\n    0.4200  26 x\n";
        let l = parse(mocha).unwrap();
        let got: Vec<(&str, f64, f64)> = l
            .labels
            .iter()
            .map(|r| (r.label.as_str(), r.start, r.end))
            .collect();
        assert_eq!(
            got,
            [
                ("h#", 0.0, 0.245),
                ("dh", 0.245, 0.3175),
                ("i", 0.3175, 0.42)
            ]
        );
        assert_eq!(l.labels[1].line, 8);
        // mngu0: no header, `#` the pause label too.
        let bare = "#\n0.0300 125 #\n0.1450 125 dh\n0.2000 125 @\n";
        let l = parse(bare).unwrap();
        assert_eq!(l.labels.len(), 3);
        assert_eq!(l.labels[0].label, "#");
        assert!((l.labels[2].start - 0.145).abs() < 1e-12);
        // HTK with a `#` comment line stays HTK (its second field grows).
        let htk = parse("#\n0 1000000 sil\n1000000 2200000 a\n").unwrap();
        assert!((htk.labels[1].end - 0.22).abs() < 1e-12);
        // Errors name the line.
        let e = parse("nfields 1\n#\n0.5 26 a\n0.4 26 b\n").unwrap_err();
        assert!(e.contains("line 4") && e.contains("before"), "{e}");
        let e = parse("nfields 1\n#\n0.5 26 a\n0.6 blue b\n").unwrap_err();
        assert!(e.contains("line 4") && e.contains("colour"), "{e}");
    }
}
