//! What the behaviour generators read of the speech: turn starts and ends (the first phone
//! after silence, the start of a pause of at least [`TURN_PAUSE_S`] or the utterance's end),
//! prominent syllables (accents) and a question at the end of the text.
//!
//! eSpeak NG's phoneme events carry no stress marks (its IPA names are bare phones), so a
//! syllable's prominence is read from what the timeline does keep: the duration of its vowel
//! against the speaker's running mean (stressed vowels are lengthened — in English about 1.5
//! times, Fry 1955; in Swedish stressed vowels are the long ones). An accent cue sits at the
//! *end* of its vowel, the time it becomes known to a stream, so that a cue never changes a
//! time a stream has already declared final (see [`crate::Head::horizon`]).

use crate::phoneme::lookup;
use crate::phoneme::Features;

/// A pause at least this long (seconds) ends a turn (a phrase) and starts the next.
pub const TURN_PAUSE_S: f64 = 0.3;
/// A vowel at least this many times the running mean vowel duration is prominent.
pub const ACCENT_RATIO: f64 = 1.25;
/// Most cues kept (older ones are dropped by [`Cues::advance`]; a stream advanced as it plays
/// never meets it).
pub const MAX_CUES: usize = 65_536;

/// One kind of speech cue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CueKind {
    /// Speech starts after silence.
    TurnStart,
    /// Speech stops (a long pause or the end).
    TurnEnd,
    /// A prominent syllable ended; `strength` is its vowel's duration over the running mean.
    Accent {
        /// Duration ratio (≥ [`ACCENT_RATIO`]).
        strength: f32,
        /// The vowel's RMS level over the median accent's, clamped to [0.5, 1.5] (1 until
        /// [`Cues::weigh_by_energy`]); scales the nod.
        energy: f32,
    },
    /// The utterance, a question, ends here.
    QuestionEnd,
}

/// A cue at a time, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cue {
    /// Seconds.
    pub t: f64,
    /// What happens.
    pub kind: CueKind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    Vowel,
    Consonant,
    Pause,
}

fn class(phone: &str) -> Class {
    match lookup(phone).map(|l| l.phone.features) {
        Some(Features::Vowel { .. } | Features::Diphthong { .. }) => Class::Vowel,
        Some(Features::Pause) => Class::Pause,
        Some(Features::Consonant { .. }) => Class::Consonant,
        // Unknown symbols (a language switch, a marker) count as consonants: not silence.
        None if crate::coart::Stream::is_pause(phone) => Class::Pause,
        None => Class::Consonant,
    }
}

/// The speech cues of an utterance, in time order, built from phones as they arrive.
#[derive(Debug, Clone, Default)]
pub struct Cues {
    cues: Vec<Cue>,
    /// The open phone: its class and onset.
    open: Option<(Class, f64)>,
    /// Whether speech is going on (a turn started and not ended).
    speaking: bool,
    /// Running mean vowel duration, seconds, and the count behind it.
    mean_vowel: f64,
    vowels: u32,
    question: bool,
    finished: bool,
    dropped: usize,
}

impl Cues {
    /// No cues (silence).
    pub fn new() -> Cues {
        Cues {
            mean_vowel: 0.08,
            ..Cues::default()
        }
    }

    /// The cues of a whole utterance of `(phone, onset)` events, finished at `end` seconds;
    /// `question` when its text ends with `?`.
    pub fn from_onsets<'a>(
        events: impl IntoIterator<Item = (&'a str, f64)>,
        end: f64,
        question: bool,
    ) -> Cues {
        let mut c = Cues::new();
        c.set_question(question);
        for (p, t) in events {
            c.push(p, t);
        }
        c.finish(end);
        c
    }

    /// The cues of a timeline's `(phone, start, end)` segments (a gap between segments counts
    /// as a pause), finished at `end` seconds.
    pub fn from_segments<'a>(
        segments: impl IntoIterator<Item = (&'a str, f64, f64)>,
        end: f64,
        question: bool,
    ) -> Cues {
        let mut c = Cues::new();
        c.set_question(question);
        for (p, a, b) in segments {
            c.push(p, a);
            c.push(crate::phoneme::PAUSE, b);
        }
        c.finish(end);
        c
    }

    /// Marks the utterance as a question (a `?` at the end of its text).
    pub fn set_question(&mut self, question: bool) {
        self.question = question;
    }

    fn add(&mut self, t: f64, kind: CueKind) {
        if self.cues.len() >= MAX_CUES {
            self.cues.remove(0);
            self.dropped += 1;
        }
        self.cues.push(Cue { t, kind });
    }

    /// A phone starts at `onset` seconds (onsets in time order; an earlier one is ignored).
    pub fn push(&mut self, phone: &str, onset: f64) {
        if !onset.is_finite() || self.finished {
            return;
        }
        if let Some((_, o)) = self.open {
            if onset < o {
                return;
            }
        }
        self.close(onset);
        let c = class(phone);
        if c != Class::Pause && !self.speaking {
            self.speaking = true;
            self.add(onset, CueKind::TurnStart);
        }
        self.open = Some((c, onset));
    }

    /// Closes the open phone at `t`.
    fn close(&mut self, t: f64) {
        let Some((c, o)) = self.open.take() else {
            return;
        };
        let d = t - o;
        match c {
            Class::Vowel if d > 0.0 => {
                let ratio = d / self.mean_vowel.max(1e-3);
                if ratio >= ACCENT_RATIO && self.vowels >= 2 {
                    self.add(
                        t,
                        CueKind::Accent {
                            strength: ratio as f32,
                            energy: 1.0,
                        },
                    );
                }
                self.vowels += 1;
                let k = f64::from(self.vowels.min(20));
                self.mean_vowel += (d - self.mean_vowel) / k;
            }
            Class::Pause if d >= TURN_PAUSE_S && self.speaking => {
                self.speaking = false;
                self.add(o, CueKind::TurnEnd);
            }
            _ => {}
        }
    }

    /// Ends the utterance at `end` seconds.
    pub fn finish(&mut self, end: f64) {
        if self.finished || !end.is_finite() {
            return;
        }
        let pause_from = match self.open {
            Some((Class::Pause, o)) => Some(o),
            _ => None,
        };
        let at = pause_from.unwrap_or(end);
        if self.speaking && self.question {
            self.add(at, CueKind::QuestionEnd);
        }
        self.close(end);
        if self.speaking {
            self.speaking = false;
            self.add(at, CueKind::TurnEnd);
        }
        self.finished = true;
    }

    /// Weighs every accent by the audio's level over the last 120 ms of its vowel against the
    /// median accent's (`samples` mono at `rate` Hz, `t = 0` at the first sample): a louder
    /// syllable nods deeper. For a whole utterance (`say`, `Head::speak`), after its cues.
    pub fn weigh_by_energy(&mut self, samples: &[f32], rate: u32) {
        let rate = f64::from(rate.max(1));
        let level = |t: f64| {
            let b = ((t * rate).max(0.0) as usize).min(samples.len());
            let a = (((t - 0.12) * rate).max(0.0) as usize).min(b);
            let w = &samples[a..b];
            if w.is_empty() {
                return 0.0;
            }
            (w.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>() / w.len() as f64).sqrt()
        };
        let mut levels: Vec<f64> = self
            .cues
            .iter()
            .filter(|c| matches!(c.kind, CueKind::Accent { .. }))
            .map(|c| level(c.t))
            .collect();
        levels.sort_by(f64::total_cmp);
        let Some(&median) = levels.get(levels.len() / 2) else {
            return;
        };
        if median <= 0.0 {
            return;
        }
        for c in &mut self.cues {
            if let CueKind::Accent { energy, .. } = &mut c.kind {
                *energy = (level(c.t) / median).clamp(0.5, 1.5) as f32;
            }
        }
    }

    /// Drops cues before `t` minus `keep` seconds (they can no longer act).
    pub fn advance(&mut self, t: f64, keep: f64) {
        let cut = self.cues.partition_point(|c| c.t < t - keep);
        self.cues.drain(..cut);
    }

    /// The cues, in time order.
    pub fn cues(&self) -> &[Cue] {
        &self.cues
    }

    /// The cues between `a` and `b` seconds (inclusive).
    pub fn between(&self, a: f64, b: f64) -> &[Cue] {
        let i = self.cues.partition_point(|c| c.t < a);
        let j = self.cues.partition_point(|c| c.t <= b);
        &self.cues[i..j.max(i)]
    }

    /// Whether `t` lies within speech (after a turn start, before its turn end).
    pub fn speaking_at(&self, t: f64) -> bool {
        let i = self.cues.partition_point(|c| c.t <= t);
        self.cues[..i]
            .iter()
            .rev()
            .find_map(|c| match c.kind {
                CueKind::TurnStart => Some(true),
                CueKind::TurnEnd => Some(false),
                _ => None,
            })
            .unwrap_or(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turns_accents_and_questions_come_from_the_phones() {
        // _ h a l o: (long vowel) _ (pause 0.5 s) v a d ?
        let ev = [
            ("_", 0.0),
            ("h", 0.2),
            ("a", 0.25),
            ("l", 0.33),
            ("a", 0.38),
            ("t", 0.46),
            ("oː", 0.5),
            ("_", 0.75),
            ("v", 1.3),
            ("a", 1.35),
            ("d", 1.43),
            ("_", 1.5),
        ];
        let c = Cues::from_onsets(ev, 1.8, true);
        let kinds: Vec<_> = c.cues().iter().map(|c| (c.t, c.kind)).collect();
        assert_eq!(kinds[0], (0.2, CueKind::TurnStart));
        assert!(
            matches!(kinds[1], (t, CueKind::Accent { .. }) if (t - 0.75).abs() < 1e-9),
            "{kinds:?}"
        );
        assert_eq!(kinds[2], (0.75, CueKind::TurnEnd));
        assert_eq!(kinds[3], (1.3, CueKind::TurnStart));
        assert_eq!(kinds[4], (1.5, CueKind::QuestionEnd));
        assert_eq!(kinds[5], (1.5, CueKind::TurnEnd));
        assert!(c.speaking_at(0.5) && !c.speaking_at(1.0) && c.speaking_at(1.4));
        assert_eq!(c.between(0.7, 1.31).len(), 3);
    }

    #[test]
    fn accents_are_weighed_by_the_audio_level() {
        let ev = [
            ("_", 0.0),
            ("t", 0.1),
            ("a", 0.15),
            ("t", 0.23),
            ("a", 0.28),
            ("t", 0.36),
            ("aː", 0.4),
            ("t", 0.6),
            ("aː", 0.65),
            ("_", 0.85),
        ];
        let mut c = Cues::from_onsets(ev, 1.0, false);
        // Loud before 0.7 s, quiet after.
        let rate = 1000;
        let pcm: Vec<f32> = (0..1000)
            .map(|i| if i < 700 { 0.5 } else { 0.1 } * if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        c.weigh_by_energy(&pcm, rate);
        let e: Vec<f32> = c
            .cues()
            .iter()
            .filter_map(|c| match c.kind {
                CueKind::Accent { energy, .. } => Some(energy),
                _ => None,
            })
            .collect();
        assert_eq!(e.len(), 2, "{:?}", c.cues());
        assert!(e[0] > e[1] && e[1] >= 0.5, "{e:?}");
    }
}
