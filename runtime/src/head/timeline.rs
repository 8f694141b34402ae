//! A head's phoneme timeline: phonemes pushed one by one or read from a label file, eSpeak NG
//! speech, live feeding from a streaming TTS, and what the timeline holds.

use std::path::Path;

use super::{check_time, Head, Source};
use crate::audio::Audio;
use crate::behaviour::Cues;
use crate::coart::{Fallback, Stream, OPEN_SEGMENT_S};
use crate::error::{Error, Result};
use crate::phoneme::{read_file, ReadOptions, Timeline};
use crate::tts::{Espeak, EventTiming, Feeder, Markup};

impl Head {
    /// Pushes a phoneme (IPA) with onset and duration, seconds (rules of [`Stream`]).
    pub fn push_phoneme(&mut self, ipa: &str, onset: f64, duration: f64) -> Result<()> {
        self.stream
            .push(ipa, onset, duration)
            .map_err(|r| Error::Invalid(format!("phoneme `{ipa}` at {onset} s: {r}")))?;
        self.cues.push(ipa, onset);
        self.cues.push(crate::phoneme::PAUSE, onset + duration);
        self.stream_end = self.stream_end.max(onset + duration);
        self.touched();
        Ok(())
    }

    /// Pushes a phoneme event (IPA, onset only, seconds): it lasts until the next onset.
    pub fn push_event(&mut self, ipa: &str, onset: f64) -> Result<()> {
        self.stream
            .push_onset(ipa, onset)
            .map_err(|r| Error::Invalid(format!("phoneme `{ipa}` at {onset} s: {r}")))?;
        self.cues.push(ipa, onset);
        self.stream_end = self.stream_end.max(onset + OPEN_SEGMENT_S);
        self.touched();
        Ok(())
    }

    /// Ends the utterance at `end` seconds (closing an onset-only phoneme there); every time is
    /// then final. Later pushes are rejected until [`Head::clear`]. An `end` before the newest
    /// onset, and a second finish, are errors.
    pub fn finish(&mut self, end: f64) -> Result<()> {
        check_time(end, "end")?;
        if self.stream.is_finished() {
            return Err(Error::Invalid(
                "the utterance is already finished (clear the head to start a new one)".into(),
            ));
        }
        if let Some(onset) = self.stream.last_onset().filter(|&o| end < o) {
            return Err(Error::Invalid(format!(
                "end {end} s is before the newest onset {onset} s"
            )));
        }
        self.stream.finish(Some(end));
        self.cues.finish(end);
        self.stream_end = self.stream_end.max(end);
        self.touched();
        Ok(())
    }

    /// Reads a label file (`.pho`, `.lab`, `.TextGrid`, `.marks`, `.json`, and the TTS vendors'
    /// timing: docs/tts-timing.md) into a cleared timeline and finishes it.
    pub fn load_phonemes(&mut self, path: &Path) -> Result<()> {
        let timeline = read_file(path, None, &ReadOptions::default())?;
        self.set_timeline(&timeline)
    }

    /// Makes `timeline` the (cleared, then finished) phoneme timeline.
    pub fn set_timeline(&mut self, timeline: &Timeline) -> Result<()> {
        self.clear();
        for s in timeline.segments() {
            self.push_phoneme(&s.phone, s.start, s.end - s.start)?;
        }
        self.finish(timeline.end())
    }

    /// Synthesises `text` with `engine` (its current voice) and makes the utterance the
    /// phoneme timeline: the timeline is cleared, every phoneme event is pushed as it arrives
    /// (`t = 0` at the first sample, with eSpeak NG's event timing), and the timeline is
    /// finished at the audio's end. Returns the audio (mono, at the engine's rate) and the
    /// number of events the timeline rejected. Text with a `<speak` root is SSML
    /// ([`Head::speak_markup`]).
    pub fn speak(&mut self, engine: &mut Espeak, text: &str) -> Result<(Audio, usize)> {
        self.speak_markup(engine, text, Markup::Auto)
    }

    /// [`Head::speak`] with the markup stated: with SSML, eSpeak NG acts on the elements
    /// (`<break>`, `<prosody>`, `<say-as>`) and reads none aloud; malformed SSML is an
    /// [`Error::Invalid`] naming the byte ([`crate::tts::check_ssml`]).
    pub fn speak_markup(
        &mut self,
        engine: &mut Espeak,
        text: &str,
        markup: Markup,
    ) -> Result<(Audio, usize)> {
        if markup.is_ssml(text) {
            crate::tts::check_ssml(text)?;
        }
        self.clear();
        let mut feeder = Feeder::new(EventTiming::default());
        let mut pcm: Vec<i16> = Vec::new();
        let mut rejected = 0;
        let stream = &mut self.stream;
        let cues = &mut self.cues;
        cues.set_question(text.trim_end().ends_with('?'));
        let rate = engine.sample_rate();
        engine.synthesize_markup(text, markup, &mut |samples, events| {
            pcm.extend_from_slice(samples);
            // Stops are placed over the acoustic closures in the audio (tts::timing).
            feeder.push_audio_i16(samples, rate);
            for e in events {
                match feeder.push(stream, &e.ipa, e.time) {
                    Ok(onset) => cues.push(&e.ipa, onset),
                    Err(_) => rejected += 1,
                }
            }
            true
        })?;
        let audio = Audio::from_i16_mono(engine.sample_rate(), &pcm);
        feeder.finish(&mut self.stream, audio.duration());
        self.cues.finish(audio.duration());
        self.cues.weigh_by_energy(&audio.mono(), audio.rate);
        self.stream_end = audio.duration();
        self.touched();
        Ok((audio, rejected))
    }

    /// Makes `stream` (built for this head's mapping and model, e.g. an utterance's finished
    /// stream from [`crate::tts::speak`]) the phoneme timeline, lasting to `end` seconds, and
    /// the source.
    pub fn set_stream(&mut self, stream: Stream, end: f64) -> Result<()> {
        check_time(end, "end")?;
        self.stream = stream;
        self.stream_end = end;
        // A stream keeps no phone names: give its cues with `set_cues`.
        self.cues = Cues::new();
        self.source = Source::Phonemes;
        self.touched();
        Ok(())
    }

    /// Pushes a TTS event through `feeder` (its timing correction) into the timeline, as
    /// [`Feeder::push`] does into a stream (live playback).
    pub fn feed(
        &mut self,
        feeder: &mut Feeder,
        ipa: &str,
        time: f64,
    ) -> std::result::Result<f64, crate::phoneme::Rejected> {
        let r = feeder.push(&mut self.stream, ipa, time);
        if let Ok(onset) = r {
            self.cues.push(ipa, onset);
            self.stream_end = self.stream_end.max(time + OPEN_SEGMENT_S);
        }
        self.touched();
        r
    }

    /// Finishes the fed utterance at `end` seconds ([`Feeder::finish`]).
    pub fn feed_finish(&mut self, feeder: &mut Feeder, end: f64) {
        feeder.finish(&mut self.stream, end);
        self.cues.finish(end);
        self.stream_end = end;
        self.touched();
    }

    /// Empties the phoneme timeline (a new utterance; the clock starts over).
    pub fn clear(&mut self) {
        // The mapping was validated when the stream was first made from it.
        if let Ok(s) = Stream::new(&self.mapping, &self.model) {
            self.stream = s;
        }
        self.cues = Cues::new();
        self.stream_end = 0.0;
        self.touched();
    }

    /// Symbols the mapping did not have, each once, with what was used instead.
    pub fn fallbacks(&self) -> &[Fallback] {
        self.stream.fallbacks()
    }

    /// The latest time, seconds, whose parameters no later push can change: with phonemes the
    /// newest onset minus the look-ahead (`+∞` after [`Head::finish`], `−∞` when empty); with
    /// a track `+∞`.
    pub fn horizon(&self) -> f64 {
        self.active().horizon()
    }

    /// How far ahead of a time the blend reads, seconds (the streaming look-ahead).
    pub fn lookahead(&self) -> f64 {
        self.stream.lookahead()
    }

    /// The end of what the source holds, seconds: the latest pushed segment's end, the end
    /// of the track's span (`start + frames / rate`: its last frame lasts one period), or the
    /// custom source's end.
    pub fn end(&self) -> f64 {
        match self.source {
            Source::Phonemes => self.stream_end,
            _ => self.active().end(),
        }
    }
}
