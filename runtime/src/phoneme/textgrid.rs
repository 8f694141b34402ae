//! Praat TextGrid files in both text formats ("long" with `xmin = …` lines and "short" with
//! bare values), after decoding (UTF-8 or UTF-16, see [`super::read::decode_text`]).
//!
//! Both formats carry the same sequence of values; the parser reads only the quoted strings and
//! the bare numbers, in order, and ignores the rest (`xmin =`, `item [1]:`, `<exists>`), which
//! is how Praat itself reads them. Strings double their quotes (`""`). `!` starts a comment
//! outside strings.

use super::read::{RawLabel, RawLabels};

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
