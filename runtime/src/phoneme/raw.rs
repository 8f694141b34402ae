//! What every label reader returns before conversion to IPA ([`RawLabel`], [`RawLabels`]), and
//! the text decoding and number parsing they share. The readers (`pho`, `lab`, `json`, `polly`,
//! `textgrid`, `azure`, `oculus`, `words`) depend on this module only, and `read` (the dispatch by
//! format) on them: no import cycle.

use super::symbols::SymbolSet;
use crate::error::{Error, Result};

/// A label as a reader found it, before conversion to IPA.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RawLabel {
    pub label: String,
    pub start: f64,
    pub end: f64,
    /// 1-based line of the label in the file (for JSON timelines, the segment number).
    pub line: usize,
}

/// What a reader returns: labels and, for formats that say so, their alphabet.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct RawLabels {
    pub labels: Vec<RawLabel>,
    pub symbols: Option<SymbolSet>,
}

/// Decodes text: UTF-16 (by BOM, or by NUL bytes in the first pair), else UTF-8 (BOM skipped).
/// Invalid text is an error naming its line.
pub fn decode_text(name: &str, bytes: &[u8]) -> Result<String> {
    let utf16 = |le: bool, body: &[u8]| -> Result<String> {
        if body.len() % 2 != 0 {
            return Err(Error::parse(
                name,
                "UTF-16 text with an odd number of bytes",
            ));
        }
        let units: Vec<u16> = body
            .chunks_exact(2)
            .map(|c| {
                if le {
                    u16::from_le_bytes([c[0], c[1]])
                } else {
                    u16::from_be_bytes([c[0], c[1]])
                }
            })
            .collect();
        let mut out = String::with_capacity(units.len());
        let mut line = 1;
        for ch in char::decode_utf16(units) {
            match ch {
                Ok(c) => {
                    if c == '\n' {
                        line += 1;
                    }
                    out.push(c);
                }
                Err(_) => {
                    return Err(Error::parse(
                        name,
                        format!("line {line}: invalid UTF-16 (unpaired surrogate)"),
                    ))
                }
            }
        }
        Ok(out)
    };
    match bytes {
        [0xFF, 0xFE, rest @ ..] => utf16(true, rest),
        [0xFE, 0xFF, rest @ ..] => utf16(false, rest),
        [0, b, ..] if *b != 0 => utf16(false, bytes),
        [a, 0, ..] if *a != 0 => utf16(true, bytes),
        _ => {
            let body = bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]).unwrap_or(bytes);
            match std::str::from_utf8(body) {
                Ok(s) => Ok(s.to_string()),
                Err(e) => {
                    let line = 1 + body[..e.valid_up_to()]
                        .iter()
                        .filter(|&&b| b == b'\n')
                        .count();
                    Err(Error::parse(
                        name,
                        format!("line {line}: invalid UTF-8 (not UTF-8 or UTF-16 text)"),
                    ))
                }
            }
        }
    }
}

/// Parses a finite number for a reader's error messages.
pub(crate) fn number(s: &str, what: &str, line: usize) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("line {line}: {what} `{s}` is not a finite number")),
    }
}
