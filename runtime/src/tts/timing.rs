//! Where a TTS's phoneme events sit relative to what the listener hears, and the feeder that
//! turns events into timeline segments with that correction.
//!
//! Stops are placed over their **acoustic closure** where the audio is at hand (the batch
//! [`segments_with_audio`] and a [`Feeder`] given the audio with [`Feeder::push_audio`]): a
//! stop whose event comes right after a closure in the audio (silence, or a voice bar, ending
//! at the event: [`closure_before`]) covers `[closure start, event]`, whatever its voicing;
//! eSpeak NG renders /p t k/ so, and also many voiced stops (a /b/ after a nasal in Swedish
//! and English: "en bil", "ten boys"). A stop with no closure before its event (a voiced stop
//! after a vowel, whose event comes at the start of its voice bar) keeps its event as onset.
//! Without audio, the voicing class decides, as measured:
//!
//! Measured on eSpeak NG 1.51 (voices `sv` and `en`, 22 050 Hz; see `cli/tests/sync/closures.rs`):
//! the event of a voiceless stop (/p t k/) comes at its **release**, after the silent closure
//! (35–45 ms of silence before each /p/ of "Pappa packar mamma", "Peter pratar", "Peter put
//! the paper"); a voiced stop's event (/b d ɡ/, English) comes at the **start** of its voiced
//! closure; a nasal's event at the start of its murmur. So the feeder moves a voiceless stop's
//! segment back to cover the closure, `[event − closure, event]`, and starts the next phone at
//! the release; every other class keeps its event time as its onset.

use super::PhonemeEvent;
use crate::audio::closure::{closure_before, MAX_STOP_CLOSURE_S};
use crate::coart::Stream;
use crate::phoneme::inventory::{is_vowel, lookup, manner_of, Features, Manner};
use crate::phoneme::{Rejected, Segment, PAUSE};

/// Per-class timing offsets of an engine's events (seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventTiming {
    /// Closure length assumed before a voiceless stop's release-aligned event, seconds (the
    /// stop's segment becomes `[event − this, event]`); 0 keeps the event as the onset.
    pub voiceless_stop_closure_s: f64,
    /// Place every stop over the closure found in the audio before its event (where the
    /// audio is given), instead of by voicing class.
    pub acoustic_closures: bool,
}

impl EventTiming {
    /// eSpeak NG 1.51's timing (see the module documentation): 40 ms closures.
    pub const ESPEAK_NG: EventTiming = EventTiming {
        voiceless_stop_closure_s: 0.040,
        acoustic_closures: true,
    };
    /// No correction: every event time is the onset.
    pub const NONE: EventTiming = EventTiming {
        voiceless_stop_closure_s: 0.0,
        acoustic_closures: false,
    };
}

impl Default for EventTiming {
    fn default() -> Self {
        EventTiming::ESPEAK_NG
    }
}

/// Whether `ipa` names a voiceless oral stop.
pub fn is_voiceless_stop(ipa: &str) -> bool {
    matches!(
        lookup(ipa).map(|l| l.phone.features),
        Some(Features::Consonant {
            manner: Manner::Plosive,
            voiced: false,
            ..
        })
    )
}

/// Whether `ipa` names an oral stop (plosive), voiced or not.
pub fn is_stop(ipa: &str) -> bool {
    manner_of(ipa) == Some(Manner::Plosive)
}

/// The shortest a lateral after a vowel is made, seconds. eSpeak NG's English voice renders a
/// coda /l/ (the dark /l/ of "sells", "school", "told") in the tail of the vowel before it and
/// times its event at the end of that tail: measured on eSpeak NG 1.51 `en` (the simulator's
/// English sentences), such an /l/ lasts 12–32 ms before a consonant and nothing before /z/ or
/// at the end of an utterance (so it had no segment at all), where an /l/ before a vowel lasts
/// 67–132 ms. A lateral after a vowel whose segment would be shorter than this starts this
/// long before its end instead, the vowel keeping at least half of what the two had; a
/// properly timed one is left as it is. 50 ms is our choice of a short consonant, near the
/// shortest onset /l/ eSpeak NG itself makes (67 ms); it is not taken from a published
/// measurement of coda laterals.
pub const CODA_LATERAL_S: f64 = 0.05;

/// Whether `ipa` names a lateral approximant.
fn is_lateral(ipa: &str) -> bool {
    manner_of(ipa) == Some(Manner::Lateral)
}

/// The onset of a lateral right after a vowel (whose onset is `vowel`), given its own `onset`
/// and the end of its segment `next`: moved into the vowel's tail when the segment would be
/// shorter than [`CODA_LATERAL_S`], never later than `onset`.
fn coda_lateral_onset(vowel: f64, onset: f64, next: f64) -> f64 {
    if next - onset >= CODA_LATERAL_S {
        return onset;
    }
    (next - CODA_LATERAL_S)
        .max(vowel + 0.5 * (next - vowel))
        .min(onset)
}

/// Audio kept before an event for finding its closure, seconds.
const AUDIO_WINDOW_S: f64 = 0.3;

/// The onset of the segment of `phone` whose event is at `time`, when it covers a closure
/// before the event (`Some`; the next phone then starts at `time`, the release), or `None`
/// when the event is the onset. `audio`: samples from `t0` seconds at `rate`, around the
/// event, when the caller has them.
fn stop_onset(
    timing: EventTiming,
    phone: &str,
    time: f64,
    last_onset: f64,
    after_pause: bool,
    audio: Option<(&[f32], f64, u32)>,
) -> Option<f64> {
    // The previous phone keeps at least 30 ms (or half of what it has).
    let earliest = if last_onset.is_finite() {
        last_onset + (0.5 * (time - last_onset)).clamp(0.0, 0.030).max(0.005)
    } else {
        f64::NEG_INFINITY
    };
    // After a pause (or at the start) the silence before a voiced stop is the pause: its
    // event comes at the start of its voice bar, which is its closure.
    let voiced_after_pause = after_pause && !is_voiceless_stop(phone);
    if timing.acoustic_closures && is_stop(phone) && !voiced_after_pause {
        if let Some((x, t0, rate)) = audio {
            if let Some(c) = closure_before(x, t0, rate, time) {
                let onset = c.start.max(earliest).max(time - MAX_STOP_CLOSURE_S);
                if onset < time {
                    return Some(onset);
                }
            }
        }
    }
    let closure = timing.voiceless_stop_closure_s;
    (closure > 0.0 && is_voiceless_stop(phone))
        .then(|| (time - closure).max(last_onset + 0.005).min(time))
}

/// The samples of `audio` (mono, `rate` Hz, the first at `t0` seconds) from
/// [`AUDIO_WINDOW_S`] before `time` to 20 ms after it, with the time of the first.
fn window(audio: &[f32], t0: f64, rate: u32, time: f64) -> (&[f32], f64) {
    let r = f64::from(rate.max(1));
    let clamp = |t: f64| (((t - t0) * r).max(0.0) as usize).min(audio.len());
    let (a, b) = (clamp(time - AUDIO_WINDOW_S), clamp(time + 0.020));
    (&audio[a..b], t0 + a as f64 / r)
}

/// Feeds phoneme events, in order, into a [`Stream`] with an [`EventTiming`] correction.
#[derive(Debug, Clone)]
pub struct Feeder {
    timing: EventTiming,
    last_onset: f64,
    release: Option<f64>,
    pushed: usize,
    /// The latest audio given (at most [`AUDIO_WINDOW_S`] + 50 ms of it), its first
    /// sample's time, and the rate.
    audio: Vec<f32>,
    audio_t0: f64,
    rate: u32,
    /// Whether the last phone pushed was a pause (or none was).
    last_phone_pause: bool,
    /// The onset of the last phone pushed when it was a vowel.
    last_vowel_onset: Option<f64>,
    /// A lateral after a vowel, held back until the next event says how long its segment is
    /// ([`CODA_LATERAL_S`]): its phone, the vowel's onset and its own.
    held: Option<(String, f64, f64)>,
    /// Held laterals the stream refused when they were pushed (late, on a live clock).
    held_rejected: usize,
}

impl Feeder {
    /// A feeder with `timing`.
    pub fn new(timing: EventTiming) -> Feeder {
        Feeder {
            timing,
            last_onset: f64::NEG_INFINITY,
            release: None,
            pushed: 0,
            audio: Vec::new(),
            audio_t0: 0.0,
            rate: 0,
            last_phone_pause: true,
            last_vowel_onset: None,
            held: None,
            held_rejected: 0,
        }
    }

    /// Gives the feeder the utterance's next `samples` (mono, `rate` Hz, continuing the ones
    /// before; the first call starts at 0 s), so that stops pushed from now on are placed
    /// over the closures in the audio. Push the samples up to an event before the event
    /// (eSpeak NG delivers each buffer with the events in it). Keeps only the last 0.35 s.
    pub fn push_audio(&mut self, samples: &[f32], rate: u32) {
        if rate == 0 {
            return;
        }
        if self.rate != rate {
            self.audio_t0 += self.audio.len() as f64 / f64::from(rate);
            self.audio.clear();
            self.rate = rate;
        }
        self.audio.extend_from_slice(samples);
        let keep = ((AUDIO_WINDOW_S + 0.05) * f64::from(rate)) as usize;
        if self.audio.len() > 2 * keep {
            let drop = self.audio.len() - keep;
            self.audio.drain(..drop);
            self.audio_t0 += drop as f64 / f64::from(rate);
        }
    }

    /// [`Feeder::push_audio`] for 16-bit samples (as eSpeak NG delivers them).
    pub fn push_audio_i16(&mut self, samples: &[i16], rate: u32) {
        let x: Vec<f32> = samples.iter().map(|&s| f32::from(s) / 32768.0).collect();
        self.push_audio(&x, rate);
    }

    /// Pushes the event of `ipa` (empty for a pause) at `time` seconds; returns the onset the
    /// segment got. A lateral right after a vowel reaches the stream with the next event (or
    /// [`Feeder::finish`]), which says whether its onset moves into the vowel
    /// ([`CODA_LATERAL_S`]); the onset returned for it is the one before that move.
    pub fn push(&mut self, stream: &mut Stream, ipa: &str, time: f64) -> Result<f64, Rejected> {
        let phone = if ipa.trim().is_empty() { PAUSE } else { ipa };
        let audio = (!self.audio.is_empty()).then(|| {
            let (w, t0) = window(&self.audio, self.audio_t0, self.rate, time);
            (w, t0, self.rate)
        });
        let after_pause = self.last_phone_pause;
        let stop = stop_onset(
            self.timing,
            phone,
            time,
            self.last_onset,
            after_pause,
            audio,
        );
        let onset = match stop {
            Some(onset) => onset,
            None => self
                .release
                .take()
                .map_or(time, |r| r.min(time))
                .max(self.last_onset),
        };
        self.flush_held(stream, onset);
        if let Some(vowel) = self.last_vowel_onset.filter(|_| is_lateral(phone)) {
            self.held = Some((phone.to_string(), vowel, onset));
        } else if stop.is_some() && time > onset {
            stream.push(phone, onset, time - onset)?;
        } else {
            stream.push_onset(phone, onset)?;
        }
        if stop.is_some() {
            self.release = Some(time);
        }
        self.last_onset = onset;
        self.last_phone_pause = phone == PAUSE;
        self.last_vowel_onset = is_vowel(phone).then_some(onset);
        self.pushed += 1;
        Ok(onset)
    }

    /// Pushes the held lateral, if any, whose segment ends at `next`.
    fn flush_held(&mut self, stream: &mut Stream, next: f64) {
        if let Some((phone, vowel, onset)) = self.held.take() {
            let onset = coda_lateral_onset(vowel, onset, next);
            if stream.push_onset(&phone, onset).is_err() {
                self.held_rejected += 1;
            }
        }
    }

    /// Laterals held back after a vowel that the stream refused when they reached it (late
    /// on a live clock); 0 in a batch.
    pub fn held_rejected(&self) -> usize {
        self.held_rejected
    }

    /// Ends the stream at `end` seconds (the audio's end).
    pub fn finish(&mut self, stream: &mut Stream, end: f64) {
        self.flush_held(stream, end);
        if let Some(r) = self.release.take() {
            if r < end {
                let _ = stream.push_onset(PAUSE, r.max(self.last_onset));
            }
        }
        stream.finish(Some(end));
    }

    /// Events pushed.
    pub fn pushed(&self) -> usize {
        self.pushed
    }
}

/// The segments of a whole utterance's `events`, with the [`Feeder`]'s correction: a voiceless
/// stop covers `[event − closure, event]` and the next phone starts at its release; every
/// phone lasts until the next one's onset, the last until `end` (the audio's end). Runs of
/// pauses merge; segments shorter than a millisecond are dropped.
pub fn segments(events: &[PhonemeEvent], end: f64, timing: EventTiming) -> Vec<Segment> {
    segments_impl(events, end, timing, None)
}

/// [`segments`] with every stop placed over its acoustic closure in `audio` (the utterance's
/// mono samples at `rate` Hz, from 0 s), as a [`Feeder`] given the audio does.
pub fn segments_with_audio(
    events: &[PhonemeEvent],
    end: f64,
    timing: EventTiming,
    audio: &[f32],
    rate: u32,
) -> Vec<Segment> {
    segments_impl(events, end, timing, Some((audio, rate)))
}

fn segments_impl(
    events: &[PhonemeEvent],
    end: f64,
    timing: EventTiming,
    audio: Option<(&[f32], u32)>,
) -> Vec<Segment> {
    let mut onsets: Vec<(String, f64)> = Vec::with_capacity(events.len());
    let mut last = f64::NEG_INFINITY;
    let mut release: Option<f64> = None;
    for e in events {
        let phone = if e.ipa.trim().is_empty() {
            PAUSE
        } else {
            e.ipa.as_str()
        };
        let around = audio.map(|(x, rate)| {
            let (w, t0) = window(x, 0.0, rate, e.time);
            (w, t0, rate)
        });
        let after_pause = onsets.last().is_none_or(|(p, _)| p == PAUSE);
        let onset =
            if let Some(onset) = stop_onset(timing, phone, e.time, last, after_pause, around) {
                release = Some(e.time);
                onset
            } else {
                release.take().map_or(e.time, |r| r.min(e.time)).max(last)
            };
        last = onset;
        onsets.push((phone.to_string(), onset));
    }
    // Laterals after vowels, as the feeder places them when the next event comes.
    for i in 1..onsets.len() {
        if is_lateral(&onsets[i].0) && is_vowel(&onsets[i - 1].0) {
            let next = onsets.get(i + 1).map_or(end, |n| n.1);
            onsets[i].1 = coda_lateral_onset(onsets[i - 1].1, onsets[i].1, next);
        }
    }
    let mut out: Vec<Segment> = Vec::with_capacity(onsets.len());
    for (i, (phone, onset)) in onsets.iter().enumerate() {
        let stop = onsets.get(i + 1).map_or(end, |n| n.1).min(end.max(*onset));
        if stop - onset < 1e-3 {
            continue;
        }
        let seg = Segment::new(phone, *onset, stop);
        match out.last_mut() {
            Some(prev) if prev.phone == PAUSE && seg.phone == PAUSE => prev.end = seg.end,
            Some(prev) if (prev.end - seg.start).abs() > 1e-9 => {
                // A dropped segment left a hole: the previous phone lasts over it.
                prev.end = seg.start;
                out.push(seg);
            }
            _ => out.push(seg),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coart::Mapping;

    /// A phoneme event of `ipa` at `time` seconds (22 050 Hz samples).
    fn ev(ipa: &str, time: f64) -> PhonemeEvent {
        PhonemeEvent {
            ipa: ipa.into(),
            sample: (time * 22050.0) as u64,
            time,
        }
    }

    #[test]
    fn segments_move_voiceless_stops_back_over_their_closure() {
        let events = [
            ev("_", 0.0),
            ev("a", 0.05),
            ev("p", 0.2),
            ev("a", 0.26),
            ev("_", 0.4),
        ];
        let s = segments(&events, 0.5, EventTiming::ESPEAK_NG);
        let got: Vec<(&str, f64, f64)> = s
            .iter()
            .map(|s| (s.phone.as_str(), s.start, s.end))
            .collect();
        let want = [
            ("_", 0.0, 0.05),
            ("a", 0.05, 0.16),
            ("p", 0.16, 0.2),
            ("a", 0.2, 0.4),
            ("_", 0.4, 0.5),
        ];
        assert_eq!(got.len(), want.len(), "{got:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                g.0 == w.0 && (g.1 - w.1).abs() < 1e-9 && (g.2 - w.2).abs() < 1e-9,
                "{got:?}"
            );
        }
        // Without a correction every phone starts at its event.
        let s = segments(&events, 0.5, EventTiming::NONE);
        assert!((s[2].start - 0.2).abs() < 1e-9 && (s[2].end - 0.26).abs() < 1e-9);
    }

    #[test]
    fn a_short_lateral_after_a_vowel_takes_the_vowels_tail_in_batch_and_stream_alike() {
        // "sells" (an empty /l/ before /z/), an /l/ before a vowel, "school" (at the end).
        let events = [
            ev("_", 0.0),
            ev("s", 0.1),
            ev("ɛ", 0.2),
            ev("l", 0.4),
            ev("z", 0.4),
            ev("ɪ", 0.5),
            ev("l", 0.6),
            ev("a", 0.7),
            ev("uː", 0.9),
            ev("l", 1.1),
        ];
        let end = 1.1;
        let segs = segments(&events, end, EventTiming::NONE);
        let l: Vec<(f64, f64)> = segs
            .iter()
            .filter(|s| s.phone == "l")
            .map(|s| (s.start, s.end))
            .collect();
        let near =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9;
        assert_eq!(l.len(), 3, "{segs:?}");
        assert!(near(l[0], (0.35, 0.4)), "{l:?}");
        assert!(
            near(l[1], (0.6, 0.7)),
            "an onset /l/ is left as it is: {l:?}"
        );
        assert!(near(l[2], (1.05, 1.1)), "{l:?}");
        // The vowel keeps at least half of what the two had.
        let short = segments(
            &[ev("ɛ", 0.0), ev("l", 0.06), ev("z", 0.06)],
            0.2,
            EventTiming::NONE,
        );
        assert!((short[1].start - 0.03).abs() < 1e-9, "{short:?}");
        // The feeder gives the same timeline: its stream evaluates as the batch segments do.
        let m = Mapping::default_mapping();
        let names: Vec<&str> = m.parameters.iter().map(String::as_str).collect();
        let mut stream = Stream::for_parameters(&m, &names, vec![0.0; names.len()]).unwrap();
        let mut f = Feeder::new(EventTiming::NONE);
        for e in &events {
            f.push(&mut stream, &e.ipa, e.time).unwrap();
        }
        f.finish(&mut stream, end);
        assert_eq!(f.held_rejected(), 0);
        let timeline = crate::phoneme::Timeline::from_segments(segs).unwrap();
        let batch = crate::coart::Evaluator::for_parameters(&m, &names, vec![0.0; names.len()])
            .unwrap()
            .with_timeline(&timeline);
        let (mut a, mut b) = (vec![0.0; names.len()], vec![0.0; names.len()]);
        for k in 0..=220 {
            let t = k as f64 * 0.005;
            stream.eval(t, &mut a);
            batch.eval(t, &mut b);
            assert_eq!(a, b, "t = {t}");
        }
    }

    #[test]
    fn voiceless_stops_cover_their_closure() {
        assert!(is_voiceless_stop("p") && is_voiceless_stop("kː"));
        assert!(!is_voiceless_stop("b") && !is_voiceless_stop("m") && !is_voiceless_stop("a"));
        let m = Mapping::default_mapping();
        let names: Vec<&str> = m.parameters.iter().map(String::as_str).collect();
        let mut s = Stream::for_parameters(&m, &names, vec![0.0; names.len()]).unwrap();
        let mut f = Feeder::new(EventTiming::ESPEAK_NG);
        assert_eq!(f.push(&mut s, "a", 0.0).unwrap(), 0.0);
        assert!((f.push(&mut s, "p", 0.2).unwrap() - 0.16).abs() < 1e-12);
        // The vowel after the stop starts at the release, not at its own (later) event.
        assert!((f.push(&mut s, "a", 0.233).unwrap() - 0.2).abs() < 1e-12);
        // A stop right after an onset cannot reach back over it.
        assert!((f.push(&mut s, "t", 0.21).unwrap() - 0.205).abs() < 1e-12);
        f.finish(&mut s, 0.4);
        assert_eq!(f.pushed(), 4);
        let ji = m.parameters.iter().position(|p| p == "jaw_open").unwrap();
        let mut y = vec![0.0; names.len()];
        s.eval(0.18, &mut y); // middle of the /p/ closure: jaw closed by the constraint
        assert!(y[ji] <= 1e-6, "{}", y[ji]);
        let none = EventTiming::NONE;
        let mut s2 = Stream::for_parameters(&m, &names, vec![0.0; names.len()]).unwrap();
        let mut f2 = Feeder::new(none);
        f2.push(&mut s2, "a", 0.0).unwrap();
        assert_eq!(f2.push(&mut s2, "p", 0.2).unwrap(), 0.2);
    }

    #[test]
    fn a_voiced_stop_after_a_silent_closure_covers_it_given_the_audio() {
        // A buzz with a 50 ms silence ending 5 ms before a /b/ event at 0.3 s (as eSpeak NG
        // renders "en bil"), and another /b/ event at 0.6 s after a vowel with no gap.
        let rate = 16000u32;
        let buzz = |i: usize| if (i / 40) % 2 == 0 { 0.3f32 } else { -0.3 };
        let x: Vec<f32> = (0..16000)
            .map(|i| {
                let t = i as f64 / f64::from(rate);
                if (0.245..0.295).contains(&t) {
                    0.0
                } else {
                    buzz(i)
                }
            })
            .collect();
        let ev = |ipa: &str, time: f64| PhonemeEvent {
            ipa: ipa.into(),
            sample: (time * f64::from(rate)) as u64,
            time,
        };
        let events = [
            ev("ɛ", 0.0),
            ev("n", 0.15),
            ev("b", 0.3),
            ev("iː", 0.35),
            ev("b", 0.6),
            ev("a", 0.65),
        ];
        let with = segments_with_audio(&events, 1.0, EventTiming::ESPEAK_NG, &x, rate);
        let without = segments(&events, 1.0, EventTiming::ESPEAK_NG);
        let b = |s: &[Segment], k: usize| s.iter().filter(|s| s.phone == "b").nth(k).cloned();
        let (b1, b2) = (b(&with, 0).unwrap(), b(&with, 1).unwrap());
        assert!(
            (b1.start - 0.25).abs() < 0.01 && (b1.end - 0.3).abs() < 1e-9,
            "{b1:?}"
        );
        assert!((b2.start - 0.6).abs() < 1e-9, "no closure before: {b2:?}");
        assert!((b(&without, 0).unwrap().start - 0.3).abs() < 1e-9);
        // The live feeder, given the audio in buffers, places them alike.
        let m = Mapping::default_mapping();
        let names: Vec<&str> = m.parameters.iter().map(String::as_str).collect();
        let mut st = Stream::for_parameters(&m, &names, vec![0.0; names.len()]).unwrap();
        let mut f = Feeder::new(EventTiming::ESPEAK_NG);
        let mut fed = 0usize;
        for e in &events {
            let upto = (((e.time + 0.05) * f64::from(rate)) as usize).min(x.len());
            if upto > fed {
                f.push_audio(&x[fed..upto], rate);
                fed = upto;
            }
            let onset = f.push(&mut st, &e.ipa, e.time).unwrap();
            if e.ipa == "b" && e.time < 0.5 {
                assert!((onset - b1.start).abs() < 1e-6, "{onset} {}", b1.start);
            }
        }
    }
}
