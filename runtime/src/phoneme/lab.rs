//! HTK/HTS label files: `start end label` a line (an optional fourth field, a score, is
//! ignored); lines with only a label are not timed and rejected.
//!
//! Time units are detected once per file: if every time is an integer, the file is in HTK's
//! 100-nanosecond units (HTS and HTK write these); if any time has a decimal point or an
//! exponent, all are seconds (as wavesurfer and many aligners write). HTS full-context labels
//! (`x^y-a+z=…`) are reduced to their centre phone `a`.

use super::raw::{number, RawLabel, RawLabels};

pub(crate) fn parse(text: &str) -> Result<RawLabels, String> {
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
}
