//! Audio through the C ABI: WAV files, and eSpeak NG speaking into a head (text and voice in,
//! PCM out as a library-owned `th_audio` that copies into caller buffers).

use std::ffi::c_char;

use talkinghead::audio::Audio;
use talkinghead::tts::{Espeak, Markup};

use crate::args::{self, out_slice, str_arg};
use crate::handle::{self, impl_handle, into_raw, need, put, read, write, Guarded};
use crate::head::{reporting, th_head};
use crate::log::{log, TH_LOG_WARN};
use crate::status::{th_status, Failure};

/// Sampled audio owned by the library (opaque): from `th_wav_load` or `th_head_speak`; free it
/// with `th_audio_free`.
pub struct th_audio(Guarded<Audio>);
impl_handle!(th_audio, Audio, "audio");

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
    out: Option<&mut *mut th_audio>,
) -> th_status {
    // SAFETY: the caller's contract.
    handle::create(out, || {
        Ok(Audio::read(&unsafe { args::path_arg(path, len, "path")? })?)
    })
}

/// Frees audio; `th_audio_free(NULL)` does nothing.
///
/// # Safety
/// `audio` NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn th_audio_free(audio: Option<Box<th_audio>>) {
    handle::free(audio);
}

/// The audio's rate (frames a second), channels, and length in frames (each may be NULL).
///
/// # Safety
/// `audio` a live handle; the outputs NULL or writable.
#[no_mangle]
pub extern "C" fn th_audio_info(
    audio: Option<&th_audio>,
    rate: Option<&mut u32>,
    channels: Option<&mut u32>,
    frames: Option<&mut usize>,
) -> th_status {
    read(audio, |a| {
        put(rate, a.rate);
        put(channels, u32::from(a.channels));
        put(frames, a.frames());
        Ok(())
    })
}

/// Copies `a`'s samples, converted by `f`, into the caller's `out[0..len]`.
///
/// # Safety
/// `out` NULL or writable for `len` values.
unsafe fn copy_samples<T>(
    audio: Option<&th_audio>,
    out: *mut T,
    len: usize,
    f: impl Fn(f32) -> T,
) -> th_status {
    read(audio, |a| {
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, a.samples.len(), "out")? };
        for (o, s) in out.iter_mut().zip(&a.samples) {
            *o = f(*s);
        }
        Ok(())
    })
}

/// Copies the samples, interleaved, in [-1, 1], into `out[0..len]` (`len` ≥ frames × channels).
///
/// # Safety
/// `audio` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_audio_samples(
    audio: Option<&th_audio>,
    out: *mut f32,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { copy_samples(audio, out, len, |s| s) }
}

/// Copies the samples, interleaved, as 16-bit PCM (clipped, rounded) into `out[0..len]`
/// (`len` ≥ frames × channels).
///
/// # Safety
/// `audio` a live handle; `out` writable for `len` values.
#[no_mangle]
pub unsafe extern "C" fn th_audio_samples_i16(
    audio: Option<&th_audio>,
    out: *mut i16,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        copy_samples(audio, out, len, |s| {
            (s.clamp(-1.0, 1.0) * 32767.0).round() as i16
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
    head: Option<&mut th_head>,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: Option<&mut *mut th_audio>,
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
    head: Option<&mut th_head>,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: Option<&mut *mut th_audio>,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { speak(head, text, len, voice, voice_len, out, Markup::Ssml) }
}

/// # Safety
/// As `th_head_speak`.
unsafe fn speak(
    head: Option<&mut th_head>,
    text: *const c_char,
    len: usize,
    voice: *const c_char,
    voice_len: usize,
    out: Option<&mut *mut th_audio>,
    markup: Markup,
) -> th_status {
    write(head, |h| {
        let out = need(out, "out")?;
        // SAFETY: the caller's contract.
        let (text, voice) = unsafe {
            (
                str_arg(text, len, "text")?,
                args::optional_str(voice, voice_len, "voice")?,
            )
        };
        if text.contains('\0') {
            return Err(Failure::invalid("`text` contains a NUL byte"));
        }
        let mut engine = Espeak::lock(None)?;
        if let Some(v) = voice {
            engine.set_voice(v)?;
        }
        let (audio, rejected) = reporting(h, |h| h.speak_markup(&mut engine, text, markup))?;
        drop(engine);
        if rejected > 0 {
            log(
                TH_LOG_WARN,
                &format!(
                    "{rejected} phoneme events of the utterance were out of order and skipped"
                ),
            );
        }
        *out = into_raw(audio);
        Ok(())
    })
}
