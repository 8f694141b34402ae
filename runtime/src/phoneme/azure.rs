//! Azure Speech viseme events (the Speech SDK's `VisemeReceived`: a viseme ID 0–21 and the
//! audio offset where it starts, in 100-ns ticks) as a timeline.
//!
//! ```json
//! [ {"VisemeId": 0, "AudioOffset": 500000}, {"VisemeId": 21, "AudioOffset": 1000000}, … ]
//! ```
//!
//! Accepted: a list, or an object with the list under `visemes`. Field names in the SDK's
//! spelling (`VisemeId`, `AudioOffset`), camel case (`visemeId`, `audioOffset`) or snake case
//! (`viseme_id`, `audio_offset`); the offset in milliseconds instead as `AudioOffsetMs`,
//! `audioOffsetMs`, `audio_offset_ms` or `offset_ms`. Other fields (the SDK's `Animation`
//! blend shapes) are ignored. Each viseme lasts until the next one's offset; the last one
//! lasts [`LAST_VISEME_S`]. Offsets must not decrease.
//!
//! Each ID stands for one phone of the inventory ([`AZURE_VISEMES`], from Microsoft's
//! en-US viseme table: the SAPI/Disney set), so that the visemes drive the coarticulation as
//! phones do.

use serde_json::Value;

use super::raw::{RawLabel, RawLabels};
use super::symbols::SymbolSet;

/// How long the last viseme of a list lasts, seconds (Azure's lists end with silence, 0).
pub const LAST_VISEME_S: f64 = 0.1;

/// Azure's 22 viseme IDs: (the phones the ID covers in Microsoft's en-US table, the phone of
/// the inventory that stands for it).
pub const AZURE_VISEMES: [(&str, &str); 22] = [
    ("silence", "_"),
    ("æ ə ʌ", "ʌ"),
    ("ɑ", "ɑ"),
    ("ɔ", "ɔ"),
    ("ɛ ʊ eɪ", "ɛ"),
    ("ɝ", "ɝ"),
    ("j i ɪ", "i"),
    ("w u", "u"),
    ("o", "o"),
    ("aʊ", "aʊ"),
    ("ɔɪ", "ɔɪ"),
    ("aɪ", "aɪ"),
    ("h", "h"),
    ("ɹ", "ɹ"),
    ("l", "l"),
    ("s z", "s"),
    ("ʃ tʃ dʒ ʒ", "ʃ"),
    ("θ ð", "θ"),
    ("f v", "f"),
    ("d t n", "d"),
    ("k ɡ ŋ", "k"),
    ("p b m", "p"),
];

const ID_KEYS: [&str; 4] = ["VisemeId", "visemeId", "viseme_id", "VisemeID"];
const TICK_KEYS: [&str; 3] = ["AudioOffset", "audioOffset", "audio_offset"];
const MS_KEYS: [&str; 4] = [
    "AudioOffsetMs",
    "audioOffsetMs",
    "audio_offset_ms",
    "offset_ms",
];

/// Whether parsed JSON looks like Azure viseme events (its first entry has a viseme ID).
pub(crate) fn looks_like(v: &Value) -> bool {
    entries(v)
        .and_then(|e| e.first())
        .and_then(Value::as_object)
        .is_some_and(|o| ID_KEYS.iter().any(|k| o.contains_key(*k)))
}

fn entries(v: &Value) -> Option<&Vec<Value>> {
    match v {
        Value::Array(a) => Some(a),
        Value::Object(o) => o
            .get("visemes")
            .or_else(|| o.get("Visemes"))
            .and_then(Value::as_array),
        _ => None,
    }
}

fn field<'a>(o: &'a serde_json::Map<String, Value>, keys: &[&str]) -> Option<&'a Value> {
    keys.iter().find_map(|k| o.get(*k))
}

pub(crate) fn parse(text: &str) -> Result<RawLabels, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("line {}: {e}", e.line()))?;
    parse_value(&v)
}

pub(crate) fn parse_value(v: &Value) -> Result<RawLabels, String> {
    let list = entries(v).ok_or("expected a list of viseme events (or {\"visemes\": [...]})")?;
    let mut starts: Vec<(usize, f64)> = Vec::with_capacity(list.len());
    for (k, e) in list.iter().enumerate() {
        let n = k + 1;
        let o = e
            .as_object()
            .ok_or_else(|| format!("entry {n}: not an object"))?;
        let id = field(o, &ID_KEYS)
            .ok_or_else(|| format!("entry {n}: no `VisemeId`"))?
            .as_u64()
            .filter(|&i| i < AZURE_VISEMES.len() as u64)
            .ok_or_else(|| format!("entry {n}: `VisemeId` is not an integer from 0 to 21"))?;
        let number = |x: &Value, what: &str| {
            x.as_f64()
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| format!("entry {n}: `{what}` is not a number ≥ 0"))
        };
        let t = match (field(o, &TICK_KEYS), field(o, &MS_KEYS)) {
            (Some(x), None) => number(x, "AudioOffset")? / 1e7,
            (None, Some(x)) => number(x, "AudioOffsetMs")? / 1e3,
            (Some(_), Some(_)) => {
                return Err(format!(
                    "entry {n}: both `AudioOffset` (ticks) and `AudioOffsetMs` given"
                ))
            }
            (None, None) => return Err(format!("entry {n}: no `AudioOffset` (100-ns ticks)")),
        };
        if let Some(&(_, prev)) = starts.last() {
            if t < prev {
                return Err(format!(
                    "entry {n}: offset {t:.4} s is before the previous viseme's {prev:.4} s"
                ));
            }
        }
        crate::limits::check_time(t, "offset").map_err(|e| format!("entry {n}: {e}"))?;
        starts.push((id as usize, t));
    }
    let mut labels = Vec::with_capacity(starts.len());
    for (k, &(id, start)) in starts.iter().enumerate() {
        let end = starts.get(k + 1).map_or(start + LAST_VISEME_S, |n| n.1);
        // Two visemes at one offset: the later one wins.
        if end > start {
            labels.push(RawLabel {
                label: AZURE_VISEMES[id].1.to_string(),
                start,
                end,
                line: k + 1,
            });
        }
    }
    Ok(RawLabels {
        labels,
        symbols: Some(SymbolSet::Ipa),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_viseme_phone_is_in_the_inventory() {
        for (id, (_, p)) in AZURE_VISEMES.iter().enumerate() {
            assert!(super::super::lookup(p).is_some(), "viseme {id}: {p}");
        }
    }

    #[test]
    fn spellings_units_and_errors() {
        let a = parse(r#"[{"VisemeId":0,"AudioOffset":0},{"VisemeId":21,"AudioOffset":1000000,"Animation":"{}"},{"VisemeId":2,"AudioOffset":1500000}]"#).unwrap();
        let b = parse(r#"{"visemes":[{"viseme_id":0,"offset_ms":0},{"visemeId":21,"audioOffsetMs":100},{"viseme_id":2,"audio_offset_ms":150}]}"#).unwrap();
        assert_eq!(a, b);
        let l: Vec<_> = a
            .labels
            .iter()
            .map(|l| (l.label.as_str(), l.start, l.end))
            .collect();
        assert_eq!(l[1], ("p", 0.1, 0.15));
        assert!((l[2].2 - 0.25).abs() < 1e-12);
        for (bad, want) in [
            (
                r#"[{"VisemeId":22,"AudioOffset":0}]"#,
                "entry 1: `VisemeId`",
            ),
            (
                r#"[{"VisemeId":1,"AudioOffset":5},{"VisemeId":1,"AudioOffset":4}]"#,
                "entry 2: offset",
            ),
            (r#"[{"VisemeId":1}]"#, "entry 1: no `AudioOffset`"),
            (r#"[{"VisemeId":1,"AudioOffset":-1}]"#, "entry 1"),
            (r#"[{"VisemeId":1,"AudioOffset":1,"offset_ms":1}]"#, "both"),
            (r#"[3]"#, "entry 1: not an object"),
            (r#"[{"VisemeId":1,"AudioOffset":1e30}]"#, "24 h"),
            ("{\n\"visemes\": [", "line 2"),
            (r#"{"x":1}"#, "expected a list"),
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }
}
