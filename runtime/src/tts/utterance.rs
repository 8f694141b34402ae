//! One spoken utterance: eSpeak NG's audio and events, fed into a streaming timeline as they
//! arrive.

use std::time::Instant;

use super::{Espeak, EventTiming, Feeder, PhonemeEvent};
use crate::audio::Audio;
use crate::coart::{Mapping, Stream};
use crate::error::Result;
use crate::model::Model;

/// A synthesised utterance with its finished articulation stream.
#[derive(Debug, Clone)]
pub struct Utterance {
    /// Mono audio at the engine's rate; `t = 0` is its first sample.
    pub audio: Audio,
    /// The engine's phoneme events, in order.
    pub events: Vec<PhonemeEvent>,
    /// The onset each event's segment got after the timing correction, seconds.
    pub onsets: Vec<f64>,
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
pub fn speak(
    engine: &mut Espeak,
    text: &str,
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
    engine.synthesize_with(text, &mut |samples, evs| {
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
        stream,
        arrivals_s: arrivals,
        synthesis_s,
    })
}
