//! One spoken utterance: eSpeak NG's audio and events, fed into a streaming timeline as they
//! arrive.

use std::time::Instant;

use super::{Espeak, EventTiming, Feeder, Markup, PhonemeEvent, WordEvent};
use crate::audio::Audio;
use crate::coart::{Mapping, Stream};
use crate::error::Result;
use crate::model::Model;
use crate::phoneme::inventory::is_pause;
use crate::phoneme::textgrid::Interval;
use crate::phoneme::{Segment, Timeline};

/// A synthesised utterance with its finished articulation stream.
#[derive(Debug, Clone)]
pub struct Utterance {
    /// Mono audio at the engine's rate; `t = 0` is its first sample.
    pub audio: Audio,
    /// The engine's phoneme events, in order.
    pub events: Vec<PhonemeEvent>,
    /// The onset each event's segment got after the timing correction, seconds (NaN for an
    /// event the stream rejected).
    pub onsets: Vec<f64>,
    /// The engine's word events, in order.
    pub words: Vec<WordEvent>,
    /// The stream, finished at the audio's end: `eval(t)` gives the parameter frame.
    pub stream: Stream,
    /// Wall-clock seconds from the start of synthesis to each event's arrival.
    pub arrivals_s: Vec<f64>,
    /// Wall-clock seconds the synthesis took.
    pub synthesis_s: f64,
}

/// Synthesises `text` with `engine`'s current voice, pushing every phoneme event into a
/// [`Stream`] for `model` under `mapping` (through a [`Feeder`] with `timing`) as soon as its
/// buffer arrives. Events the stream rejects are reported on standard error and skipped.
/// Text with a `<speak` root is SSML ([`Markup::Auto`]).
pub fn speak(
    engine: &mut Espeak,
    text: &str,
    mapping: &Mapping,
    model: &Model,
    timing: EventTiming,
) -> Result<Utterance> {
    speak_markup(engine, text, Markup::Auto, mapping, model, timing)
}

/// [`speak`] with the markup stated ([`Espeak::synthesize_markup`]: SSML is checked, then
/// eSpeak NG acts on it).
pub fn speak_markup(
    engine: &mut Espeak,
    text: &str,
    markup: Markup,
    mapping: &Mapping,
    model: &Model,
    timing: EventTiming,
) -> Result<Utterance> {
    let mut stream = Stream::new(mapping, model)?;
    let mut feeder = Feeder::new(timing);
    let mut pcm: Vec<i16> = Vec::new();
    let mut events = Vec::new();
    let mut onsets = Vec::new();
    let mut arrivals = Vec::new();
    let start = Instant::now();
    let rate = engine.sample_rate();
    let words = engine.synthesize_markup(text, markup, &mut |samples, evs| {
        pcm.extend_from_slice(samples);
        // The audio first: stops are placed over the closures it holds.
        feeder.push_audio_i16(samples, rate);
        for e in evs {
            arrivals.push(start.elapsed().as_secs_f64());
            match feeder.push(&mut stream, &e.ipa, e.time) {
                Ok(onset) => onsets.push(onset),
                Err(r) => {
                    eprintln!(
                        "talkinghead: note: phoneme `{}` at {:.3} s skipped: {r}",
                        e.ipa, e.time
                    );
                    onsets.push(f64::NAN);
                }
            }
            events.push(e.clone());
        }
        true
    })?;
    let synthesis_s = start.elapsed().as_secs_f64();
    let audio = Audio::from_i16_mono(engine.sample_rate(), &pcm);
    feeder.finish(&mut stream, audio.duration());
    Ok(Utterance {
        audio,
        events,
        onsets,
        words,
        stream,
        arrivals_s: arrivals,
        synthesis_s,
    })
}

impl Utterance {
    /// The phones as spoken, with the corrected onsets: each event's segment lasts to the
    /// next accepted event's onset (the last to the audio's end), by the timeline rule.
    pub fn timeline(&self) -> Timeline {
        let mut t = Timeline::new();
        let end = self.audio.duration();
        let accepted: Vec<(usize, f64)> = self
            .onsets
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, o)| o.is_finite())
            .collect();
        for (k, &(i, onset)) in accepted.iter().enumerate() {
            let next = accepted.get(k + 1).map_or(end, |&(_, o)| o);
            // A rejected or zero-length segment leaves the timeline as it was.
            let _ = t.push(Segment::new(&self.events[i].ipa, onset, next.max(onset)));
        }
        t
    }

    /// The words as spoken: a word starts at the (corrected) onset of its first phone and
    /// ends where the next pause or the next word begins (the last at the audio's end).
    pub fn word_intervals(&self) -> Vec<Interval> {
        let end = self.audio.duration();
        // The first phone event at or after each word event.
        let first_phone = |t: f64| {
            (0..self.events.len()).find(|&i| {
                self.events[i].time >= t - 1e-4
                    && !is_pause(&self.events[i].ipa)
                    && self.onsets[i].is_finite()
            })
        };
        let starts: Vec<Option<usize>> = self.words.iter().map(|w| first_phone(w.time)).collect();
        let mut out: Vec<Interval> = Vec::new();
        for (w, word) in self.words.iter().enumerate() {
            let Some(i) = starts[w] else { continue };
            let next_word = starts[w + 1..].iter().flatten().next().copied();
            let stop = next_word.unwrap_or(self.events.len());
            let pause = (i + 1..stop).find(|&k| is_pause(&self.events[k].ipa));
            let start = self.onsets[i].max(out.last().map_or(0.0, |l| l.end));
            let finish = match pause.or(next_word) {
                Some(k) if self.onsets[k].is_finite() => self.onsets[k],
                _ => end,
            };
            if finish > start {
                out.push(Interval {
                    start,
                    end: finish,
                    text: word.text.trim().to_string(),
                });
            }
        }
        out
    }
}
