//! Text-to-speech engines loaded at run time: text and a voice in, PCM samples and phoneme
//! events (IPA, sample position) out, fed to the streaming timeline as they arrive.
//!
//! [`espeak`] loads eSpeak NG (`libespeak-ng.so.1`) with libloading, so the crate does not
//! link against it; [`timing`] places each event's articulation where the listener hears it.

pub mod espeak;
pub mod ssml;
mod steady;
pub mod timing;
pub mod utterance;
pub mod words;

pub use espeak::{Espeak, Voice, LIBRARY_NAME};
pub use ssml::{check_ssml, is_ssml, Markup};
pub use timing::{EventTiming, Feeder};
pub use utterance::{speak, speak_markup, Utterance};

use crate::audio::Audio;

/// A phoneme event from a TTS: its IPA symbol and where it starts in the audio.
#[derive(Debug, Clone, PartialEq)]
pub struct PhonemeEvent {
    /// IPA symbol as the engine names it (`p`, `eː`, `aɪ`); `_` for a pause.
    pub ipa: String,
    /// Sample index (at the engine's rate) from the start of the utterance.
    pub sample: u64,
    /// The same position in seconds.
    pub time: f64,
}

/// A word event from a TTS: the word's text (as written in the input) and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct WordEvent {
    /// The word as it stands in the input text (for SSML, the characters eSpeak NG says it
    /// read: markup never).
    pub text: String,
    /// Sample index (at the engine's rate) from the start of the utterance.
    pub sample: u64,
    /// The same position in seconds.
    pub time: f64,
}

/// A whole synthesised utterance.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthesis {
    /// Mono audio at the engine's rate.
    pub audio: Audio,
    /// Phoneme events in order.
    pub events: Vec<PhonemeEvent>,
}
