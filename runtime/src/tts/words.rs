//! Word timestamps (from a speech service, beside its audio) to a phone timeline: each word is
//! phonemised by eSpeak NG (synthesised alone; the audio is discarded) and its phones are
//! spread over the word's interval in proportion to the durations eSpeak NG gave them. The
//! time between words is silence.

use super::{Espeak, Markup};
use crate::error::{Error, Result};
use crate::phoneme::inventory::is_pause;
use crate::phoneme::textgrid::Interval;
use crate::phoneme::{Segment, Timeline};

/// The phones of `word` as eSpeak NG says it alone in its current voice, each with the
/// duration (seconds) eSpeak NG gives it; empty for a word with no phones (punctuation).
pub fn phonemise(engine: &mut Espeak, word: &str) -> Result<Vec<(String, f64)>> {
    let mut events = Vec::new();
    let mut samples = 0u64;
    engine.synthesize_markup(word, Markup::Text, &mut |s, e| {
        samples += s.len() as u64;
        events.extend_from_slice(e);
        true
    })?;
    let end = samples as f64 / f64::from(engine.sample_rate().max(1));
    let mut out = Vec::new();
    for (k, e) in events.iter().enumerate() {
        if is_pause(&e.ipa) {
            continue;
        }
        let next = events.get(k + 1).map_or(end, |n| n.time);
        out.push((e.ipa.clone(), (next - e.time).max(0.0)));
    }
    Ok(out)
}

/// Phonemises timed `words` with `engine`'s current voice and spreads each word's phones over
/// its interval (a word without phones, or of zero length, leaves silence). The timeline
/// rule (phoneme::timeline) fills the gaps with pauses and cuts a word that overlaps the next.
pub fn timeline(engine: &mut Espeak, words: &[Interval]) -> Result<Timeline> {
    let mut t = Timeline::new();
    for (k, w) in words.iter().enumerate() {
        // A word overlapping the one before starts after that one's last phone's onset.
        let start = match t.segments().last() {
            Some(s) => w.start.max(s.start + 0.001),
            None => w.start,
        };
        let span = w.end - start;
        if span <= 0.0 {
            continue;
        }
        let phones = phonemise(engine, w.text.trim())
            .map_err(|e| Error::Tts(format!("word {} (`{}`): {e}", k + 1, w.text)))?;
        let total: f64 = phones.iter().map(|p| p.1).sum();
        let n = phones.len() as f64;
        let mut at = start;
        for (i, (ipa, d)) in phones.iter().enumerate() {
            let share = if total > 0.0 { d / total } else { 1.0 / n };
            let end = if i + 1 == phones.len() {
                w.end
            } else {
                at + span * share
            };
            if end > at {
                t.push(Segment::new(ipa, at, end))
                    .map_err(|e| Error::Invalid(format!("word {} (`{}`): {e}", k + 1, w.text)))?;
                at = end;
            }
        }
    }
    Ok(t)
}

/// Reads word timestamps (`crate::phoneme::words`' formats) and phonemises them with eSpeak
/// NG in `voice` (default `en`): the timeline and the words. `name` names the input in errors.
pub fn read_words(
    name: &str,
    text: &str,
    voice: Option<&str>,
) -> Result<(Timeline, Vec<Interval>)> {
    let words = crate::phoneme::words::parse(text).map_err(|m| Error::parse(name, m))?;
    let mut engine = Espeak::lock(None)?;
    engine.set_voice(voice.unwrap_or("en"))?;
    let t = timeline(&mut engine, &words).map_err(|e| Error::parse(name, e.to_string()))?;
    Ok((t, words))
}
