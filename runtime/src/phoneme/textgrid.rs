//! Praat TextGrid files in both text formats ("long" with `xmin = …` lines and "short" with
//! bare values), after decoding (UTF-8 or UTF-16, see [`super::raw::decode_text`]).
//!
//! Both formats carry the same sequence of values; the parser reads only the quoted strings and
//! the bare numbers, in order, and ignores the rest (`xmin =`, `item [1]:`, `<exists>`), which
//! is how Praat itself reads them. Strings double their quotes (`""`). `!` starts a comment
//! outside strings.
//!
//! [`write`] writes the long text format (interval tiers only), which [`parse`] reads back to
//! the same intervals: times are written in Rust's shortest round-trip form.

use super::raw::{RawLabel, RawLabels};
use super::timeline::Timeline;

/// One labelled interval of a tier, seconds (`start < end`).
#[derive(Debug, Clone, PartialEq)]
pub struct Interval {
    /// Onset, seconds.
    pub start: f64,
    /// Offset, seconds.
    pub end: f64,
    /// The label (`""` for silence, as Praat writes it).
    pub text: String,
}

/// A timeline's phones as intervals, pauses as empty labels.
pub fn phone_intervals(timeline: &Timeline) -> Vec<Interval> {
    timeline
        .segments()
        .iter()
        .map(|s| Interval {
            start: s.start,
            end: s.end,
            text: if s.is_pause() {
                String::new()
            } else {
                s.phone.clone()
            },
        })
        .collect()
}

/// Appends an interval; an empty one right after an empty one extends it instead.
fn push_merged(filled: &mut Vec<Interval>, start: f64, end: f64, text: &str) {
    match filled.last_mut() {
        Some(last) if text.is_empty() && last.text.is_empty() => last.end = end,
        _ => filled.push(Interval {
            start,
            end,
            text: text.to_string(),
        }),
    }
}

/// Writes interval tiers `(name, intervals)` as a Praat TextGrid (long text format) spanning
/// `0` to `xmax` seconds (at least the last interval's end). Each tier's intervals must be in
/// order; gaps (before the first, between two, after the last) become empty intervals, as
/// Praat requires a tier to cover its whole span; intervals that are empty or run backwards,
/// or start before the previous one ends, are clipped or skipped.
pub fn write(tiers: &[(&str, &[Interval])], xmax: f64) -> String {
    let xmax = tiers
        .iter()
        .flat_map(|(_, iv)| iv.last().map(|l| l.end))
        .fold(xmax.max(0.0), f64::max);
    let quote = |s: &str| s.replace('"', "\"\"");
    let mut out = String::new();
    out.push_str("File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n");
    out.push_str(&format!("xmin = 0 \nxmax = {xmax} \ntiers? <exists> \n"));
    out.push_str(&format!("size = {} \nitem []: \n", tiers.len()));
    for (k, (name, intervals)) in tiers.iter().enumerate() {
        let mut filled: Vec<Interval> = Vec::new();
        let mut at = 0.0f64;
        for iv in intervals.iter() {
            let (start, end) = (iv.start.max(at), iv.end.min(xmax));
            if !(start.is_finite() && end.is_finite() && end > start) {
                continue;
            }
            if start > at {
                push_merged(&mut filled, at, start, "");
            }
            push_merged(&mut filled, start, end, &iv.text);
            at = end;
        }
        if at < xmax || filled.is_empty() {
            push_merged(&mut filled, at, xmax, "");
        }
        out.push_str(&format!(
            "    item [{}]:\n        class = \"IntervalTier\" \n        name = \"{}\" \n        xmin = 0 \n        xmax = {xmax} \n        intervals: size = {} \n",
            k + 1,
            quote(name),
            filled.len()
        ));
        for (i, iv) in filled.iter().enumerate() {
            out.push_str(&format!(
                "        intervals [{}]:\n            xmin = {} \n            xmax = {} \n            text = \"{}\" \n",
                i + 1,
                iv.start,
                iv.end,
                quote(&iv.text)
            ));
        }
    }
    out
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Str(String),
    Num(f64),
}

fn tokens(text: &str) -> Result<Vec<(Tok, usize)>, String> {
    let mut out = Vec::new();
    let mut line = 1;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\n' => line += 1,
            '"' => {
                let start = line;
                let mut s = String::new();
                loop {
                    match chars.next() {
                        None => return Err(format!("line {start}: unterminated string")),
                        Some('"') => {
                            if chars.peek() == Some(&'"') {
                                chars.next();
                                s.push('"');
                            } else {
                                break;
                            }
                        }
                        Some(ch) => {
                            if ch == '\n' {
                                line += 1;
                            }
                            s.push(ch);
                        }
                    }
                }
                out.push((Tok::Str(s), start));
            }
            '!' => {
                for ch in chars.by_ref() {
                    if ch == '\n' {
                        line += 1;
                        break;
                    }
                }
            }
            c if c.is_whitespace() => {}
            _ => {
                let mut word = String::from(c);
                while let Some(&ch) = chars.peek() {
                    if ch.is_whitespace() || ch == '"' {
                        break;
                    }
                    word.push(ch);
                    chars.next();
                }
                if let Ok(v) = word.parse::<f64>() {
                    out.push((Tok::Num(v), line));
                }
            }
        }
    }
    Ok(out)
}

struct Cursor {
    toks: Vec<(Tok, usize)>,
    pos: usize,
}

impl Cursor {
    fn line(&self) -> usize {
        self.toks
            .get(self.pos)
            .or(self.toks.last())
            .map_or(1, |t| t.1)
    }
    fn num(&mut self, what: &str) -> Result<f64, String> {
        let line = self.line();
        match self.toks.get(self.pos) {
            Some((Tok::Num(v), _)) if v.is_finite() => {
                self.pos += 1;
                Ok(*v)
            }
            Some(_) => Err(format!("line {line}: expected {what} (a number)")),
            None => Err(format!("line {line}: file ends where {what} was expected")),
        }
    }
    fn string(&mut self, what: &str) -> Result<String, String> {
        let line = self.line();
        match self.toks.get(self.pos) {
            Some((Tok::Str(s), _)) => {
                self.pos += 1;
                Ok(s.clone())
            }
            Some(_) => Err(format!("line {line}: expected {what} (a quoted string)")),
            None => Err(format!("line {line}: file ends where {what} was expected")),
        }
    }
    fn count(&mut self, what: &str) -> Result<usize, String> {
        let line = self.line();
        let v = self.num(what)?;
        if v < 0.0 || v.fract() != 0.0 || v > 1e7 {
            return Err(format!("line {line}: {what} {v} is not a valid count"));
        }
        Ok(v as usize)
    }
}

struct Tier {
    name: String,
    intervals: Vec<RawLabel>,
}

pub(crate) fn parse(text: &str, tier_name: Option<&str>) -> Result<RawLabels, String> {
    let mut c = Cursor {
        toks: tokens(text)?,
        pos: 0,
    };
    let file_type = c.string("the file type")?;
    let object = c.string("the object class")?;
    if file_type != "ooTextFile" || object != "TextGrid" {
        return Err(format!(
            "line 1: not a TextGrid text file (File type = \"{file_type}\", Object class = \"{object}\")"
        ));
    }
    c.num("xmin")?;
    c.num("xmax")?;
    let n_tiers = c.count("the number of tiers")?;
    let mut tiers = Vec::new();
    for _ in 0..n_tiers {
        let class = c.string("the tier class")?;
        let name = c.string("the tier name")?;
        c.num("tier xmin")?;
        c.num("tier xmax")?;
        let n = c.count("the number of intervals")?;
        match class.as_str() {
            "IntervalTier" => {
                let mut intervals = Vec::with_capacity(n.min(4096));
                for _ in 0..n {
                    let line = c.line();
                    let start = c.num("interval xmin")?;
                    let end = c.num("interval xmax")?;
                    let label = c.string("interval text")?;
                    if end < start {
                        return Err(format!(
                            "line {line}: interval end {end} is before its start {start}"
                        ));
                    }
                    intervals.push(RawLabel {
                        label,
                        start,
                        end,
                        line,
                    });
                }
                tiers.push(Tier { name, intervals });
            }
            "TextTier" => {
                for _ in 0..n {
                    c.num("point time")?;
                    c.string("point mark")?;
                }
            }
            other => return Err(format!("line {}: unknown tier class \"{other}\"", c.line())),
        }
    }
    let chosen = match tier_name {
        Some(want) => tiers
            .into_iter()
            .find(|t| t.name == want)
            .ok_or_else(|| format!("no interval tier named \"{want}\""))?,
        None => {
            const NAMES: [&str; 6] = ["phones", "phone", "phonemes", "phoneme", "segments", "mau"];
            let pos = tiers
                .iter()
                .position(|t| NAMES.contains(&t.name.to_lowercase().as_str()))
                .unwrap_or(0);
            if tiers.is_empty() {
                return Err("the TextGrid has no interval tier".to_string());
            }
            tiers.swap_remove(pos)
        }
    };
    Ok(RawLabels {
        labels: chosen
            .intervals
            .into_iter()
            .filter(|l| l.end > l.start)
            .collect(),
        symbols: None,
    })
}

/// Writes a TextGrid of what was spoken to `path` (under a temporary name, renamed into
/// place): a `words` tier (when `words` is not empty) and a `phones` tier (the timeline),
/// spanning 0 to `xmax` seconds (at least to the last interval).
pub fn write_file(
    path: &std::path::Path,
    words: &[Interval],
    timeline: &Timeline,
    xmax: f64,
) -> crate::error::Result<()> {
    let phones = phone_intervals(timeline);
    let mut tiers: Vec<(&str, &[Interval])> = Vec::new();
    if !words.is_empty() {
        tiers.push(("words", words));
    }
    tiers.push(("phones", &phones));
    let text = write(&tiers, xmax);
    crate::pipeline::output::write_atomically(path, |tmp| {
        std::fs::write(tmp, text.as_bytes()).map_err(|e| crate::error::Error::io(tmp, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const LONG: &str = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = 0 \nxmax = 0.5 \ntiers? <exists> \nsize = 2 \nitem []: \n    item [1]:\n        class = \"IntervalTier\" \n        name = \"words\" \n        xmin = 0 \n        xmax = 0.5 \n        intervals: size = 1 \n        intervals [1]:\n            xmin = 0 \n            xmax = 0.5 \n            text = \"apa\" \n    item [2]:\n        class = \"IntervalTier\" \n        name = \"phones\" \n        xmin = 0 \n        xmax = 0.5 \n        intervals: size = 3 \n        intervals [1]:\n            xmin = 0 \n            xmax = 0.2 \n            text = \"a\" \n        intervals [2]:\n            xmin = 0.2 \n            xmax = 0.3 \n            text = \"p\" \n        intervals [3]:\n            xmin = 0.3 \n            xmax = 0.5 \n            text = \"\"\"a\"\"\" \n";

    #[test]
    fn long_and_short_formats_agree() {
        let long = parse(LONG, None).unwrap();
        assert_eq!(long.labels.len(), 3);
        assert_eq!(long.labels[2].label, "\"a\"");
        let short = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0\n0.5\n<exists>\n1\n\"IntervalTier\"\n\"phones\"\n0\n0.5\n3\n0\n0.2\n\"a\"\n0.2\n0.3\n\"p\"\n0.3\n0.5\n\"\"\"a\"\"\"\n";
        let short = parse(short, None).unwrap();
        assert_eq!(
            long.labels
                .iter()
                .map(|l| (&l.label, l.start, l.end))
                .collect::<Vec<_>>(),
            short
                .labels
                .iter()
                .map(|l| (&l.label, l.start, l.end))
                .collect::<Vec<_>>()
        );
        assert_eq!(parse(LONG, Some("words")).unwrap().labels[0].label, "apa");
        assert!(parse(LONG, Some("nope")).is_err());
    }

    #[test]
    fn the_writer_round_trips_through_the_reader() {
        let words = [Interval {
            start: 0.1,
            end: 0.45,
            text: "say \"apa\"".into(),
        }];
        let phones: Vec<Interval> = [("a", 0.1, 0.2), ("p", 0.2, 0.3), ("a", 0.3, 1.0 / 3.0)]
            .iter()
            .map(|&(t, a, b)| Interval {
                start: a,
                end: b,
                text: t.into(),
            })
            .collect();
        let text = write(&[("words", &words), ("phones", &phones)], 0.5);
        let back = parse(&text, None).unwrap();
        let got: Vec<_> = back
            .labels
            .iter()
            .map(|l| (l.label.as_str(), l.start, l.end))
            .collect();
        assert_eq!(
            got,
            [
                ("", 0.0, 0.1),
                ("a", 0.1, 0.2),
                ("p", 0.2, 0.3),
                ("a", 0.3, 1.0 / 3.0),
                ("", 1.0 / 3.0, 0.5)
            ]
        );
        let w = parse(&text, Some("words")).unwrap();
        assert_eq!(w.labels[1].label, "say \"apa\"");
        assert_eq!(w.labels.len(), 3);
        // An empty tier still covers its span.
        let e = write(&[("phones", &[])], 0.0);
        assert!(parse(&e, None).unwrap().labels.is_empty());
    }

    #[test]
    fn errors_name_lines() {
        let bad = LONG.replace(
            "xmax = 0.3 \n            text = \"p\"",
            "xmax = x \n            text = \"p\"",
        );
        let e = parse(&bad, None).unwrap_err();
        assert!(e.starts_with("line 3"), "{e}");
        let e = parse(&LONG[..LONG.len() - 20], None).unwrap_err();
        assert!(e.contains("line"), "{e}");
    }
}
