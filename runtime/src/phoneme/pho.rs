//! MBROLA `.pho` files: one phone a line, `phone duration_ms [position_% pitch_hz]…`;
//! comments start with `;`; the phones are SAMPA; `_` is silence. Segments follow each other
//! from time 0.

use super::raw::{number, RawLabel, RawLabels};

pub(crate) fn parse(text: &str) -> Result<RawLabels, String> {
    let mut out = RawLabels::default();
    let mut t = 0.0f64;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let body = line.split(';').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        if fields.len() < 2 {
            return Err(format!(
                "line {n}: expected `phone duration_ms [position pitch]…`, got `{body}`"
            ));
        }
        let ms = number(fields[1], "duration", n)?;
        if ms < 0.0 {
            return Err(format!("line {n}: negative duration {ms} ms"));
        }
        if fields.len() % 2 != 0 {
            return Err(format!(
                "line {n}: pitch points come in pairs (position pitch), got {} numbers",
                fields.len() - 2
            ));
        }
        for pair in fields[2..].chunks(2) {
            number(pair[0], "pitch position", n)?;
            number(pair[1], "pitch value", n)?;
        }
        if ms == 0.0 {
            continue;
        }
        let start = t;
        t += ms / 1000.0;
        out.labels.push(RawLabel {
            label: fields[0].to_string(),
            start,
            end: t,
            line: n,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_phones_and_rejects_bad_lines() {
        let r = parse("; apa\n_ 100\na 120 50 110\np 80\n\na 120 0 100 100 90\n_ 100\n").unwrap();
        assert_eq!(r.labels.len(), 5);
        assert!((r.labels[2].start - 0.22).abs() < 1e-12);
        assert_eq!(r.labels[2].line, 4);
        let e = parse("a 100\np x\n").unwrap_err();
        assert!(e.contains("line 2"), "{e}");
        assert!(parse("a 100 50\n").unwrap_err().contains("line 1"));
        assert!(parse("a\n").is_err());
        assert!(parse("a -5\n").is_err());
    }
}
