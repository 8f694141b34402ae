//! Amazon Polly speech marks: JSON lines such as `{"time":125,"type":"viseme","value":"p"}`
//! (time in milliseconds from the start of the audio). Only `viseme` marks are read (`word`,
//! `sentence` and `ssml` marks are skipped). Each viseme becomes a representative phone
//! ([`viseme_phone`]); it lasts until the next viseme, and the last one 100 ms.

use serde::Deserialize;

use super::inventory::PAUSE;
use super::raw::{RawLabel, RawLabels};

/// Duration given to the last viseme of a file, seconds.
pub const LAST_VISEME_SECONDS: f64 = 0.1;

#[derive(Deserialize)]
struct Mark {
    time: f64,
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    value: String,
}

/// The representative IPA phone of a Polly viseme (`p t S T f k i r s u @ a e E o O sil`).
pub fn viseme_phone(viseme: &str) -> Option<&'static str> {
    Some(match viseme {
        "p" => "p",
        "t" => "t",
        "S" => "ʃ",
        "T" => "θ",
        "f" => "f",
        "k" => "k",
        "i" => "i",
        "r" => "ɹ",
        "s" => "s",
        "u" => "u",
        "@" => "ə",
        "a" => "a",
        "e" => "e",
        "E" => "ɛ",
        "o" => "o",
        "O" => "ɔ",
        "sil" => PAUSE,
        _ => return None,
    })
}

pub(crate) fn parse(text: &str) -> Result<RawLabels, String> {
    let mut marks: Vec<(f64, &'static str, usize)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let body = line.trim();
        if body.is_empty() {
            continue;
        }
        let m: Mark =
            serde_json::from_str(body).map_err(|e| format!("line {n}: not a speech mark ({e})"))?;
        if m.kind != "viseme" {
            continue;
        }
        if !(m.time.is_finite() && m.time >= 0.0) {
            return Err(format!(
                "line {n}: time {} is not a non-negative number",
                m.time
            ));
        }
        let phone = viseme_phone(&m.value)
            .ok_or_else(|| format!("line {n}: unknown viseme \"{}\"", m.value))?;
        if let Some(&(prev, _, _)) = marks.last() {
            if m.time < prev {
                return Err(format!(
                    "line {n}: time {} ms is before the previous mark's {prev} ms",
                    m.time
                ));
            }
        }
        marks.push((m.time / 1000.0, phone, n));
    }
    let mut out = RawLabels::default();
    for (k, &(t, phone, line)) in marks.iter().enumerate() {
        let end = marks.get(k + 1).map_or(t + LAST_VISEME_SECONDS, |m| m.0);
        if end > t {
            out.labels.push(RawLabel {
                label: phone.to_string(),
                start: t,
                end,
                line,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visemes_become_phones() {
        let text = "{\"time\":0,\"type\":\"sentence\",\"start\":0,\"end\":3,\"value\":\"apa\"}\n{\"time\":6,\"type\":\"viseme\",\"value\":\"a\"}\n{\"time\":200,\"type\":\"viseme\",\"value\":\"p\"}\n{\"time\":300,\"type\":\"viseme\",\"value\":\"sil\"}\n";
        let r = parse(text).unwrap();
        assert_eq!(r.labels.len(), 3);
        assert_eq!(r.labels[1].label, "p");
        assert!((r.labels[2].end - 0.4).abs() < 1e-12);
        assert!(parse("{\"time\":1,\"type\":\"viseme\",\"value\":\"Q\"}")
            .unwrap_err()
            .contains("line 1"));
        assert!(parse("\n{oops").unwrap_err().contains("line 2"));
    }
}
