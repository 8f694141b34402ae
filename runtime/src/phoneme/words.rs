//! Word timestamps with their text, as speech services return them beside their audio:
//!
//! - a list of words, ElevenLabs / OpenAI style: `[{"word": "Hello", "start": 0.0, "end":
//!   0.42}, …]`, or that list under `words` (OpenAI's `verbose_json` transcription); `text`
//!   is accepted for `word`;
//! - ElevenLabs' character alignment: `{"characters": ["H", "e", …],
//!   "character_start_times_seconds": [0.0, 0.05, …], "character_end_times_seconds": […]}`,
//!   alone or under `alignment` / `normalized_alignment` (the text-to-speech-with-timestamps
//!   response): words are the runs of non-space characters, from the first one's start to
//!   the last one's end.
//!
//! Times are seconds. The words are phonemised with eSpeak NG by [`crate::tts::words`].

use serde_json::Value;

use super::textgrid::Interval;

/// The most characters a word may have.
pub const MAX_WORD_CHARS: usize = 256;
/// The most words a file may have (each is phonemised by its own eSpeak NG call, about a
/// millisecond): 200,000, some 20 hours of speech.
pub const MAX_WORDS: usize = 200_000;

/// Whether parsed JSON looks like word timestamps.
pub(crate) fn looks_like(v: &Value) -> bool {
    let list = match v {
        Value::Array(a) => Some(a),
        Value::Object(o) => o.get("words").and_then(Value::as_array),
        _ => None,
    };
    let words = list
        .and_then(|l| l.first())
        .and_then(Value::as_object)
        .is_some_and(|o| {
            (o.contains_key("word") || o.contains_key("text")) && o.contains_key("start")
        });
    words || alignment(v).is_some()
}

fn alignment(v: &Value) -> Option<&serde_json::Map<String, Value>> {
    let o = v.as_object()?;
    if o.contains_key("characters") {
        return Some(o);
    }
    ["alignment", "normalized_alignment"]
        .iter()
        .find_map(|k| o.get(*k).and_then(Value::as_object))
        .filter(|a| a.contains_key("characters"))
}

fn time(v: Option<&Value>, what: &str, place: &str) -> Result<f64, String> {
    let t = v
        .ok_or_else(|| format!("{place}: no `{what}`"))?
        .as_f64()
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| format!("{place}: `{what}` is not a number of seconds ≥ 0"))?;
    crate::limits::check_time(t, what).map_err(|e| format!("{place}: {e}"))?;
    Ok(t)
}

/// Parses word timestamps; errors name the entry (or character) and the problem.
pub fn parse(text: &str) -> Result<Vec<Interval>, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("line {}: {e}", e.line()))?;
    parse_value(&v)
}

pub(crate) fn parse_value(v: &Value) -> Result<Vec<Interval>, String> {
    let mut words: Vec<Interval> = Vec::new();
    if let Some(a) = alignment(v) {
        let list = |k: &str| {
            a.get(k)
                .and_then(Value::as_array)
                .ok_or_else(|| format!("`{k}` is not a list"))
        };
        let chars = list("characters")?;
        let starts = list("character_start_times_seconds")?;
        let ends = list("character_end_times_seconds")?;
        if starts.len() != chars.len() || ends.len() != chars.len() {
            return Err(format!(
                "{} characters but {} start and {} end times",
                chars.len(),
                starts.len(),
                ends.len()
            ));
        }
        let mut current: Option<Interval> = None;
        for (k, c) in chars.iter().enumerate() {
            let place = format!("character {}", k + 1);
            let c = c.as_str().ok_or_else(|| format!("{place}: not a string"))?;
            let (s, e) = (
                time(starts.get(k), "start", &place)?,
                time(ends.get(k), "end", &place)?,
            );
            if c.trim().is_empty() {
                words.extend(current.take());
                continue;
            }
            match &mut current {
                Some(w) => {
                    if w.text.chars().count() >= MAX_WORD_CHARS {
                        return Err(format!(
                            "{place}: a word longer than {MAX_WORD_CHARS} characters"
                        ));
                    }
                    w.text.push_str(c);
                    w.end = w.end.max(e);
                }
                None => {
                    current = Some(Interval {
                        start: s,
                        end: e,
                        text: c.to_string(),
                    })
                }
            }
        }
        words.extend(current);
    } else {
        let list = match v {
            Value::Array(a) => a,
            Value::Object(o) => o
                .get("words")
                .and_then(Value::as_array)
                .ok_or("expected a list of words, {\"words\": [...]} or a character alignment")?,
            _ => return Err("expected a list of words".into()),
        };
        for (k, e) in list.iter().enumerate() {
            let place = format!("entry {}", k + 1);
            let o = e
                .as_object()
                .ok_or_else(|| format!("{place}: not an object"))?;
            let text = o
                .get("word")
                .or_else(|| o.get("text"))
                .and_then(Value::as_str)
                .ok_or_else(|| format!("{place}: no `word` (a string)"))?;
            if text.chars().count() > MAX_WORD_CHARS {
                return Err(format!(
                    "{place}: a word longer than {MAX_WORD_CHARS} characters"
                ));
            }
            let start = time(o.get("start"), "start", &place)?;
            let end = time(o.get("end"), "end", &place)?;
            words.push(Interval {
                start,
                end,
                text: text.to_string(),
            });
        }
    }
    if words.len() > MAX_WORDS {
        return Err(format!(
            "{} words; the most a file may have is {MAX_WORDS}",
            words.len()
        ));
    }
    for (k, w) in words.iter().enumerate() {
        if w.end < w.start {
            return Err(format!(
                "word {} (`{}`): end {} s is before start {} s",
                k + 1,
                w.text,
                w.end,
                w.start
            ));
        }
        if k > 0 && w.start < words[k - 1].start {
            return Err(format!(
                "word {} (`{}`): start {} s is before the previous word's {} s",
                k + 1,
                w.text,
                w.start,
                words[k - 1].start
            ));
        }
    }
    Ok(words)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_lists_and_character_alignments() {
        let w = parse(
            r#"[{"word":"Hello","start":0.1,"end":0.5},{"word":"world","start":0.6,"end":1.0}]"#,
        )
        .unwrap();
        let o = parse(r#"{"text":"Hello world","words":[{"word":"Hello","start":0.1,"end":0.5},{"text":"world","start":0.6,"end":1.0}]}"#).unwrap();
        assert_eq!(w, o);
        let chars = serde_json::json!({"alignment": {
            "characters": ["H","i"," ","y","o","u"],
            "character_start_times_seconds": [0.1,0.2,0.3,0.4,0.5,0.6],
            "character_end_times_seconds": [0.2,0.3,0.4,0.5,0.6,0.7]}});
        let c = parse(&chars.to_string()).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].text.as_str(), c[0].start, c[0].end), ("Hi", 0.1, 0.3));
        assert_eq!(
            (c[1].text.as_str(), c[1].start, c[1].end),
            ("you", 0.4, 0.7)
        );
        assert!(looks_like(&chars));
        for (bad, want) in [
            (
                r#"[{"word":"a","start":0.5,"end":0.4}]"#,
                "word 1 (`a`): end",
            ),
            (
                r#"[{"word":"a","start":0.5,"end":0.6},{"word":"b","start":0.1,"end":0.2}]"#,
                "word 2",
            ),
            (r#"[{"word":"a","end":0.6}]"#, "entry 1: no `start`"),
            (r#"[{"word":3,"start":0,"end":1}]"#, "entry 1: no `word`"),
            (r#"[{"word":"a","start":"x","end":1}]"#, "entry 1: `start`"),
            (r#"[{"word":"a","start":0,"end":1e12}]"#, "24 h"),
            (
                r#"{"characters":["a"],"character_start_times_seconds":[],"character_end_times_seconds":[1]}"#,
                "1 characters but 0",
            ),
            (
                r#"{"characters":[1],"character_start_times_seconds":[0],"character_end_times_seconds":[1]}"#,
                "character 1: not a string",
            ),
        ] {
            let e = parse(bad).unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
        }
        let long = format!(r#"[{{"word":"{}","start":0,"end":1}}]"#, "a".repeat(300));
        assert!(parse(&long).unwrap_err().contains("longer"));
    }
}
