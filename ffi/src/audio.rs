//! Audio through the C ABI: WAV files, and eSpeak NG speaking into a head (text and voice in,
//! PCM out as a library-owned `th_audio` that copies into caller buffers).

use std::ffi::c_char;
use std::sync::atomic::AtomicBool;

use talkinghead::audio::Audio;
use talkinghead::tts::{Espeak, Markup};

use crate::args::{self, need_out, out_slice, str_arg, write_out};
use crate::boundary;
use crate::head::{th_head, with_head};
use crate::log::{log, TH_LOG_WARN};
use crate::status::{th_status, Failure, FfiResult};

/// Sampled audio owned by the library (opaque): from `th_wav_load` or `th_head_speak`; free it
/// with `th_audio_free`.
pub struct th_audio {
    poisoned: AtomicBool,
    audio: Audio,
}

fn hand_out(audio: Audio, out: *mut *mut th_audio) {
    let handle = Box::new(th_audio {
        poisoned: AtomicBool::new(false),
        audio,
    });
    // SAFETY: the callers check `out` for NULL before any work.
    unsafe { out.write(Box::into_raw(handle)) };
}

/// # Safety
/// `audio` NULL or a live handle from this module.
unsafe fn with_audio(audio: *mut th_audio, body: impl FnOnce(&Audio) -> FfiResult) -> th_status {
    if audio.is_null() {
        return boundary!({ Err(Failure::null("audio")) });
    }
    // SAFETY: a live handle; shared references only.
    let (poisoned, inner) = unsafe { (&(*audio).poisoned, &(*audio).audio) };
    boundary!(poisoned, { body(inner) })
}

/// Reads a WAV file (integer PCM of 8–32 bits or 32-bit float, any channel count, 1 Hz to
/// 1 MHz, at most 24 h). A header whose fields disagree, and a NaN or infinite float sample,
/// are `TH_STATUS_PARSE` naming the field or the sample. On success `*out` gets the audio.
///
/// # Safety
/// `path` readable for `len` bytes; `out` writable.
#[no_mangle]
pub unsafe extern "C" fn th_wav_load(
    path: *const c_char,
    len: usize,
    out: *mut *mut th_audio,
) -> th_status {
    boundary!({
        need_out(out, "out")?;
        // SAFETY: the caller's contract.
        let p = unsafe { args::path_arg(path, len, "path")? };
        hand_out(Audio::read(&p)?, out);
        Ok(())
    })
}

/// Frees audio; `th_audio_free(NULL)` does nothing.
///
/// # Safety
/// `audio` NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn th_audio_free(audio: *mut th_audio) {
    boundary!(value(), {
        if !audio.is_null() {
            // SAFETY: a live handle from Box::into_raw, freed once.
            drop(unsafe { Box::from_raw(audio) });
        }
    })
}

/// The audio's rate (frames a second), channels, and length in frames (each may be NULL).
///
/// # Safety
/// `audio` a live handle; the outputs NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn th_audio_info(
    audio: *mut th_audio,
    rate: *mut u32,
    channels: *mut u32,
    frames: *mut usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_audio(audio, |a| {
            write_out(rate, a.rate);
            write_out(channels, u32::from(a.channels));
            write_out(frames, a.frames());
            Ok(())
        })
    }
}

/// Copies the samples, interleaved, in [-1, 1], into `out[0..len]` (`len` ≥ frames × channels).
///
/// # Safety
/// `audio` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_audio_samples(
    audio: *mut th_audio,
    out: *mut f32,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_audio(audio, |a| {
            let out = out_slice(out, len, a.samples.len(), "out")?;
            out[..a.samples.len()].copy_from_slice(&a.samples);
            Ok(())
        })
    }
}

/// Copies the samples, interleaved, as 16-bit PCM (clipped, rounded) into `out[0..len]`
/// (`len` ≥ frames × channels).
///
/// # Safety
/// `audio` a live handle; `out` writable for `len` values.
#[no_mangle]
pub unsafe extern "C" fn th_audio_samples_i16(
    audio: *mut th_audio,
    out: *mut i16,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_audio(audio, |a| {
            let out = out_slice(out, len, a.samples.len(), "out")?;
            for (o, s) in out.iter_mut().zip(&a.samples) {
                *o = (s.clamp(-1.0, 1.0) * 32767.0).round() as i16;
            }
            Ok(())
        })
    }
}

/// Speaks `text` (UTF-8) with eSpeak NG, loaded at run time (`libespeak-ng.so.1`, or the file
/// `$TALKINGHEAD_ESPEAK_LIB` names), in `voice` (a name, file identifier or language such as
/// `"en"`, `"sv"`; NULL with length 0 keeps the engine's current voice). The head's phoneme
/// timeline becomes the utterance: cleared, every phoneme event pushed (t = 0 at the first
/// sample), finished at the audio's end. On success `*out` gets the audio (mono, at the
/// engine's rate; play it from t = 0). A missing eSpeak NG returns `TH_STATUS_TTS` with how to
/// install it. The engine is one per process: heads speaking in parallel threads take turns.
/// Text whose root element is `<speak` is SSML, as with `th_head_speak_ssml`.
///
/// # Safety
/// `head` a live handle; `text` readable for `len` bytes; `voice` NULL or readable for
/// `voice_len` bytes; `out` writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_speak(
    head: *mut th_head,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: *mut *mut th_audio,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { speak(head, text, len, voice, voice_len, out, Markup::Auto) }
}

/// `th_head_speak` with `text` read as SSML whatever it starts with: eSpeak NG acts on
/// `<break>`, `<prosody>`, `<say-as>`, `<voice>`, `<emphasis>` and the rest and reads no markup
/// aloud; elements it does not know are skipped. Malformed SSML (an unterminated tag, an
/// element never closed or closed out of order, a bare `&`) returns
/// `TH_STATUS_INVALID_ARGUMENT` with the byte offset in `th_last_error_message`.
///
/// # Safety
/// As `th_head_speak`.
#[no_mangle]
pub unsafe extern "C" fn th_head_speak_ssml(
    head: *mut th_head,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: *mut *mut th_audio,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { speak(head, text, len, voice, voice_len, out, Markup::Ssml) }
}

/// # Safety
/// As `th_head_speak`.
unsafe fn speak(
    head: *mut th_head,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: *mut *mut th_audio,
    markup: Markup,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            need_out(out, "out")?;
            let text = str_arg(text, len, "text")?;
            if text.contains('\0') {
                return Err(Failure::invalid("`text` contains a NUL byte"));
            }
            let voice = if voice.is_null() && voice_len == 0 {
                None
            } else {
                Some(str_arg(voice, voice_len, "voice")?)
            };
            let mut engine = Espeak::lock(None)?;
            if let Some(v) = voice {
                engine.set_voice(v)?;
            }
            let before = h.fallbacks().len();
            let (audio, rejected) = h.speak_markup(&mut engine, text, markup)?;
            drop(engine);
            for f in h.fallbacks().iter().skip(before) {
                log(
                    TH_LOG_WARN,
                    &format!(
                        "phoneme `{}` is not in the mapping; using `{}`",
                        f.symbol, f.used
                    ),
                );
            }
            if rejected > 0 {
                log(
                    TH_LOG_WARN,
                    &format!(
                        "{rejected} phoneme events of the utterance were out of order and skipped"
                    ),
                );
            }
            hand_out(audio, out);
            Ok(())
        })
    }
}
