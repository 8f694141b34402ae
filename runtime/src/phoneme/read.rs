//! Reading label files into a [`Timeline`]: format detection by extension, text decoding
//! (UTF-8 with or without BOM, UTF-16 LE/BE as Praat writes it) and the conversion of labels
//! to IPA.

use std::path::Path;

pub use super::raw::decode_text;
use super::symbols::SymbolSet;
use super::textgrid::Interval;
use super::timeline::{Segment, Timeline};
use super::{azure, json, lab, oculus, pho, polly, textgrid, words};
use crate::error::{Error, Result};

/// A label-file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// MBROLA `.pho`: `phone duration_ms [position pitch]…` per line, SAMPA phones.
    Pho,
    /// HTK/HTS `.lab`: `start end label` per line (100 ns units or seconds).
    Lab,
    /// Praat TextGrid, long or short text format.
    TextGrid,
    /// Amazon Polly speech marks (JSON lines with `viseme` marks).
    Polly,
    /// The talkinghead JSON timeline; also, told by their contents, the three vendor JSON
    /// formats below.
    Json,
    /// Azure Speech viseme events (`[{"VisemeId": N, "AudioOffset": ticks}, …]`).
    Azure,
    /// Oculus/Meta OVRLipSync viseme frames (CSV or JSON of 15 weights per frame).
    Oculus,
    /// Word timestamps with text (`[{"word", "start", "end"}, …]`, ElevenLabs' character
    /// alignment), phonemised with eSpeak NG.
    Words,
}

impl Format {
    /// The format for a file name's extension (`.pho`, `.lab`, `.TextGrid`, `.marks`/`.jsonl`
    /// for Polly, `.json`, `.csv` for Oculus frames; `.azure.json`, `.oculus.json`,
    /// `.words.json`), case-insensitively.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        let name = path.file_name()?.to_str()?.to_ascii_lowercase();
        for (suffix, f) in [
            (".azure.json", Format::Azure),
            (".oculus.json", Format::Oculus),
            (".words.json", Format::Words),
        ] {
            if name.ends_with(suffix) {
                return Some(f);
            }
        }
        Format::from_name(&ext)
    }

    /// The format called `name` (`pho`, `lab`, `textgrid`, `polly`, `marks`, `jsonl`, `json`,
    /// `azure`, `oculus` or `ovr` or `csv`, `words`).
    pub fn from_name(name: &str) -> Option<Format> {
        Some(match name.to_ascii_lowercase().as_str() {
            "pho" => Format::Pho,
            "lab" | "htk" | "hts" => Format::Lab,
            "textgrid" => Format::TextGrid,
            "polly" | "marks" | "jsonl" => Format::Polly,
            "json" => Format::Json,
            "azure" => Format::Azure,
            "oculus" | "ovr" | "csv" => Format::Oculus,
            "words" => Format::Words,
            _ => return None,
        })
    }
}

/// How to read a label file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadOptions {
    /// The alphabet of the labels; `None` uses the format's own (SAMPA for `.pho`, auto for
    /// `.lab` and TextGrid, IPA for JSON).
    pub symbols: Option<SymbolSet>,
    /// TextGrid tier to read; by default a tier called `phones`, `phone`, `phonemes`,
    /// `phoneme`, `segments` or `MAU` (case-insensitive), else the first interval tier.
    pub tier: Option<String>,
    /// The eSpeak NG voice that phonemises word timestamps ([`Format::Words`]); `en` when
    /// `None`.
    pub voice: Option<String>,
}

/// What a label file holds: the phone timeline, and the words where the file has them
/// (word timestamps).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Labels {
    /// The phones.
    pub timeline: Timeline,
    /// The words with their times; empty when the file has none.
    pub words: Vec<Interval>,
}

/// Reads a label file; the format comes from `format` or else from the extension.
pub fn read_file(path: &Path, format: Option<Format>, options: &ReadOptions) -> Result<Timeline> {
    read_labels(path, format, options).map(|l| l.timeline)
}

/// [`read_file`], with the words where the file has them.
pub fn read_labels(path: &Path, format: Option<Format>, options: &ReadOptions) -> Result<Labels> {
    let format = format.or_else(|| Format::from_path(path)).ok_or_else(|| {
        Error::Invalid(format!(
            "{}: unknown label-file extension (use .pho, .lab, .TextGrid, .marks, .json or .csv, or name the format)",
            path.display()
        ))
    })?;
    let bytes = crate::limits::read_text_file(path)?;
    read_labels_bytes(&path.display().to_string(), &bytes, format, options)
}

/// Reads label-file contents `bytes`; `name` names the input in errors.
pub fn read_bytes(
    name: &str,
    bytes: &[u8],
    format: Format,
    options: &ReadOptions,
) -> Result<Timeline> {
    read_labels_bytes(name, bytes, format, options).map(|l| l.timeline)
}

/// The format of JSON text given as [`Format::Json`]: a talkinghead timeline (it has a
/// `format` field), else Azure visemes, Oculus frames or word timestamps by their fields.
fn sniff_json(text: &str) -> Format {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return Format::Json;
    };
    if v.get("format").is_some() {
        Format::Json
    } else if azure::looks_like(&v) {
        Format::Azure
    } else if oculus::looks_like(&v) {
        Format::Oculus
    } else if words::looks_like(&v) {
        Format::Words
    } else {
        Format::Json
    }
}

/// [`read_bytes`], with the words where the input has them.
pub fn read_labels_bytes(
    name: &str,
    bytes: &[u8],
    format: Format,
    options: &ReadOptions,
) -> Result<Labels> {
    let text = decode_text(name, bytes)?;
    let format = match format {
        Format::Json => sniff_json(&text),
        f => f,
    };
    let raw = match format {
        Format::Pho => pho::parse(&text),
        Format::Lab => lab::parse(&text),
        Format::TextGrid => textgrid::parse(&text, options.tier.as_deref()),
        Format::Polly => polly::parse(&text),
        Format::Json => json::parse(&text),
        Format::Azure => azure::parse(&text),
        Format::Oculus if text.trim_start().starts_with('{') => oculus::parse_json(&text),
        Format::Oculus => oculus::parse_csv(&text),
        Format::Words => {
            let (timeline, words) =
                crate::tts::words::read_words(name, &text, options.voice.as_deref())?;
            return Ok(Labels { timeline, words });
        }
    }
    .map_err(|m| Error::parse(name, m))?;
    let default_set = match format {
        Format::Pho => SymbolSet::XSampa,
        Format::Json | Format::Azure | Format::Oculus => raw.symbols.unwrap_or(SymbolSet::Ipa),
        Format::Polly => SymbolSet::Ipa,
        _ => SymbolSet::Auto,
    };
    let set = options.symbols.unwrap_or(default_set);
    let unit = match format {
        Format::Json => "segment",
        Format::Azure => "entry",
        Format::Oculus if text.trim_start().starts_with('{') => "frame",
        _ => "line",
    };
    let mut timeline = Timeline::new();
    for l in raw.labels {
        crate::limits::check_time(l.end, "end time")
            .map_err(|e| Error::parse(name, format!("{unit} {}: {e}", l.line)))?;
        let phones = set.to_ipa(&l.label);
        let n = phones.len().max(1) as f64;
        let step = (l.end - l.start) / n;
        for (k, p) in phones.iter().enumerate() {
            let start = l.start + step * k as f64;
            let end = if k + 1 == phones.len() {
                l.end
            } else {
                start + step
            };
            timeline
                .push(Segment::new(p, start, end))
                .map_err(|e| Error::parse(name, format!("{unit} {}: {e}", l.line)))?;
        }
    }
    // A TextGrid's words tier (`words` or `word`, as `say --textgrid-out` writes it) comes along.
    let words = if format == Format::TextGrid {
        ["words", "word", "Words", "ORT-MAU"]
            .iter()
            .find_map(|t| textgrid::parse(&text, Some(t)).ok())
            .map(|w| {
                w.labels
                    .into_iter()
                    .filter(|l| !l.label.trim().is_empty())
                    .map(|l| Interval {
                        start: l.start,
                        end: l.end,
                        text: l.label,
                    })
                    .collect()
            })
            .unwrap_or_default()
    } else {
        Vec::new()
    };
    Ok(Labels { timeline, words })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utf16_and_errors_name_the_place() {
        let text = "0 1000000 a\n1000000 2000000 p\n";
        let mut be = vec![0xFE, 0xFF];
        let mut le = vec![0xFF, 0xFE];
        for u in text.encode_utf16() {
            be.extend(u.to_be_bytes());
            le.extend(u.to_le_bytes());
        }
        let o = ReadOptions::default();
        let a = read_bytes("a.lab", &be, Format::Lab, &o).unwrap();
        let b = read_bytes("a.lab", &le, Format::Lab, &o).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.segments().len(), 2);
        let e = read_bytes("a.lab", b"0 1 a\n\xff\xfe", Format::Lab, &o).unwrap_err();
        assert!(e.to_string().contains("a.lab: line 2"), "{e}");
        // Out-of-order segments are reported at their line.
        let e = read_bytes("b.lab", b"0 10 a\n20 30 p\n5 9 m\n", Format::Lab, &o).unwrap_err();
        assert!(e.to_string().contains("b.lab: line 3"), "{e}");
        let j = br#"{"format":"talkinghead-timeline","version":1,"segments":[{"phone":"a","start":1,"end":2},{"phone":"p","start":0.5,"end":3}]}"#;
        let e = read_bytes("t.json", j, Format::Json, &o).unwrap_err();
        assert!(e.to_string().contains("segment 2"), "{e}");
        // Several phones in one label share its duration.
        let x = read_bytes(
            "c.lab",
            b"0.0 0.3 tS{\n",
            Format::Lab,
            &ReadOptions {
                symbols: Some(SymbolSet::XSampa),
                ..Default::default()
            },
        )
        .unwrap();
        let p: Vec<_> = x.segments().iter().map(|s| s.phone.as_str()).collect();
        assert_eq!(p, ["tʃ", "æ"]);
        assert!((x.segments()[1].start - 0.15).abs() < 1e-12);
    }
}
