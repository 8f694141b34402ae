//! eSpeak NG, loaded at run time with libloading.
//!
//! eSpeak NG keeps global state (one voice, one callback, one synthesis at a time), so this
//! process has **one engine, behind a global lock**: [`Espeak::lock`] loads and initialises the
//! library on first use (the first library path given wins for the life of the process) and
//! returns a guard; other threads wait until it is dropped. It is initialised in
//! `AUDIO_OUTPUT_SYNCHRONOUS` mode (synthesis runs on the calling thread, which receives each
//! buffer of samples and its events through the callback) with
//! `espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_PHONEME_IPA`, the only way eSpeak NG 1.51
//! gives phoneme events, with IPA names.
//!
//! The event layout follows `speak_lib.h` (API revision 12, eSpeak NG 1.51): `espeak_EVENT` is
//! `{int type; unsigned unique_identifier; int text_position; int length; int audio_position;
//! int sample; void *user_data; union {int number; const char *name; char string[8];} id;}`,
//! and a phoneme event (type 7) carries its name in `id.string`, zero-terminated unless it
//! needs all 8 bytes; `sample` counts samples from the start of the synthesis.

use std::cell::Cell;
use std::ffi::{c_char, c_int, c_short, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use super::ssml::{check_ssml, Markup};
use super::steady::{steady_voice_file, SilentTail};
use super::{PhonemeEvent, Synthesis, WordEvent};
use crate::audio::Audio;
use crate::error::{Error, Result};

/// The library's file name on this platform.
#[cfg(target_os = "macos")]
pub const LIBRARY_NAME: &str = "libespeak-ng.1.dylib";
/// The library's file name on this platform.
#[cfg(target_os = "windows")]
pub const LIBRARY_NAME: &str = "libespeak-ng.dll";
/// The library's file name on this platform.
#[cfg(not(any(target_os = "macos", target_os = "windows")))]
pub const LIBRARY_NAME: &str = "libespeak-ng.so.1";

// The values of `speak_lib.h` (API revision 12), each under its C name.
/// `AUDIO_OUTPUT_SYNCHRONOUS`: synthesis runs in `espeak_Synth`, buffers go to the callback.
const AUDIO_OUTPUT_SYNCHRONOUS: c_int = 2;
/// `espeakINITIALIZE_PHONEME_EVENTS`: phoneme events are sent to the callback.
const INITIALIZE_PHONEME_EVENTS: c_int = 0x0001;
/// `espeakINITIALIZE_PHONEME_IPA`: those events name the phoneme in IPA.
const INITIALIZE_PHONEME_IPA: c_int = 0x0002;
/// `espeakCHARS_UTF8`: the text is UTF-8.
const CHARS_UTF8: c_uint = 1;
/// `espeakPHONEMES`: text in `[[ ]]` is eSpeak phoneme mnemonics (as the command line reads it).
const PHONEMES: c_uint = 0x100;
/// `espeakSSML`: the text is SSML (elements are interpreted, never spoken).
const SSML: c_uint = 0x10;
/// `POS_CHARACTER`: a synthesis position counts characters.
const POS_CHARACTER: c_int = 1;
/// `espeakEVENT_LIST_TERMINATED`: the end of a callback's event list.
const EVENT_LIST_TERMINATED: c_int = 0;
/// `espeakEVENT_WORD`: the start of a word.
const EVENT_WORD: c_int = 1;
/// `espeakEVENT_PHONEME`: the start of a phoneme.
const EVENT_PHONEME: c_int = 7;
/// `EE_OK`: a call succeeded.
const EE_OK: c_int = 0;

// Every member is part of the C layout, read or not.
#[allow(dead_code)]
#[repr(C)]
#[derive(Clone, Copy)]
union EventId {
    number: c_int,
    name: *const c_char,
    string: [u8; 8],
}

#[allow(dead_code)]
#[repr(C)]
struct EspeakEvent {
    kind: c_int,
    unique_identifier: c_uint,
    text_position: c_int,
    length: c_int,
    audio_position: c_int,
    sample: c_int,
    user_data: *mut c_void,
    id: EventId,
}

#[allow(dead_code)]
#[repr(C)]
struct EspeakVoice {
    name: *const c_char,
    languages: *const c_char,
    identifier: *const c_char,
    gender: u8,
    age: u8,
    variant: u8,
    xx1: u8,
    score: c_int,
    spare: *mut c_void,
}

type SynthCallback = unsafe extern "C" fn(*mut c_short, c_int, *mut EspeakEvent) -> c_int;

struct Api {
    _lib: libloading::Library,
    path: PathBuf,
    rate: u32,
    version: String,
    set_synth_callback: unsafe extern "C" fn(Option<SynthCallback>),
    /// eSpeak NG's data folder (`espeak-ng-data`), from `espeak_Info`.
    data: PathBuf,
    set_voice_by_name: unsafe extern "C" fn(*const c_char) -> c_int,
    set_voice_by_file: unsafe extern "C" fn(*const c_char) -> c_int,
    get_current_voice: unsafe extern "C" fn() -> *const EspeakVoice,
    set_voice_by_properties: unsafe extern "C" fn(*mut EspeakVoice) -> c_int,
    list_voices: unsafe extern "C" fn(*mut EspeakVoice) -> *const *const EspeakVoice,
    synth: unsafe extern "C" fn(
        *const c_void,
        usize,
        c_uint,
        c_int,
        c_uint,
        c_uint,
        *mut c_uint,
        *mut c_void,
    ) -> c_int,
}

// SAFETY: the function pointers and the library handle are only used while the global
// mutex is held, by one thread at a time.
unsafe impl Send for Api {}

static ENGINE: Mutex<Option<Api>> = Mutex::new(None);

/// An installed voice.
#[derive(Debug, Clone, PartialEq)]
pub struct Voice {
    /// The voice's name (`Swedish`, `English (Great Britain)`).
    pub name: String,
    /// Its file under `espeak-ng-data/voices` (`roa/it`, `gmw/en`).
    pub identifier: String,
    /// Languages it speaks, most preferred first (`sv`, `en-gb`, `en`).
    pub languages: Vec<String>,
}

/// The process's eSpeak NG engine, locked for the holder (see the module documentation).
pub struct Espeak {
    guard: MutexGuard<'static, Option<Api>>,
}

impl std::fmt::Debug for Espeak {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let api = self.api();
        f.debug_struct("Espeak")
            .field("library", &api.path)
            .field("version", &api.version)
            .field("rate", &api.rate)
            .finish()
    }
}

/// What the synthesis callback writes into, for the thread running `espeak_Synth`.
struct Context<'a> {
    sink: &'a mut dyn FnMut(&[i16], &[PhonemeEvent]) -> bool,
    rate: u32,
    events: Vec<PhonemeEvent>,
    /// Word events of the whole synthesis: (1-based character position, length in
    /// characters, sample).
    words: Vec<(c_int, c_int, u64)>,
    panicked: bool,
}

thread_local! {
    static CURRENT: Cell<*mut c_void> = const { Cell::new(std::ptr::null_mut()) };
}

fn load_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Tts(format!(
        "cannot load eSpeak NG from `{}`: {e}. Install it (Debian/Ubuntu: `apt-get install libespeak-ng1`, \
         Fedora: `dnf install espeak-ng`, macOS: `brew install espeak-ng`) or give the library's path (--espeak-lib)",
        path.display()
    ))
}

impl Espeak {
    /// Locks the process's engine, loading `library` (default [`LIBRARY_NAME`] from the
    /// system's search path, or `$TALKINGHEAD_ESPEAK_LIB`) and initialising it on first use.
    /// A missing library is an [`Error::Tts`] saying how to install it.
    pub fn lock(library: Option<&Path>) -> Result<Espeak> {
        let mut guard = ENGINE.lock().unwrap_or_else(|p| p.into_inner());
        if guard.is_none() {
            let path = library
                .map(Path::to_path_buf)
                .or_else(|| std::env::var_os("TALKINGHEAD_ESPEAK_LIB").map(PathBuf::from))
                .unwrap_or_else(|| PathBuf::from(LIBRARY_NAME));
            *guard = Some(load(&path)?);
            let mut engine = Espeak { guard };
            // The voice a synthesis without `set_voice` uses, steady too (English, as eSpeak's
            // own default; where that fails, eSpeak's default stays). Then one utterance to
            // throw away: the first synthesis after eSpeak NG is initialised comes out
            // differently (a quarter of a second shorter for "a papa, the cat sat") from every
            // later one, whatever came before; after any utterance the engine is in the state
            // every later synthesis starts from (see `steady_voice`).
            let _ = engine.set_voice("en");
            let _ = engine.synthesize_with("a", &mut |_, _| true);
            return Ok(engine);
        }
        Ok(Espeak { guard })
    }

    fn api(&self) -> &Api {
        // The guard holds `Some` from `lock` on.
        self.guard.as_ref().expect("engine loaded by Espeak::lock")
    }

    /// Output sample rate, Hz (22 050 for eSpeak NG's voices).
    pub fn sample_rate(&self) -> u32 {
        self.api().rate
    }

    /// The library's version string (`1.51`).
    pub fn version(&self) -> &str {
        &self.api().version
    }

    /// The installed voices.
    pub fn voices(&self) -> Vec<Voice> {
        let api = self.api();
        let mut out = Vec::new();
        // SAFETY: espeak_ListVoices(NULL) returns a NULL-terminated array of pointers to voices
        // that stay valid until the next call; we copy everything out before returning.
        unsafe {
            let list = (api.list_voices)(std::ptr::null_mut());
            if list.is_null() {
                return out;
            }
            let mut i = 0;
            loop {
                let v = *list.add(i);
                if v.is_null() {
                    break;
                }
                let v = &*v;
                out.push(Voice {
                    name: c_string(v.name),
                    identifier: c_string(v.identifier),
                    languages: languages(v.languages),
                });
                i += 1;
            }
        }
        out
    }

    /// Chooses a voice by name (`Swedish`), file identifier, or language (`sv`, `en`, `en-us`).
    pub fn set_voice(&mut self, voice: &str) -> Result<()> {
        let c = CString::new(voice.trim())
            .map_err(|_| Error::Invalid(format!("voice `{voice}` contains a NUL byte")))?;
        // eSpeak falls back to a default voice for names it does not know: check first.
        let want = voice.trim().to_ascii_lowercase();
        let voices = self.voices();
        let named = voices.iter().find(|v| {
            v.name.trim().to_ascii_lowercase() == want
                || v.identifier.to_ascii_lowercase() == want
                || v.identifier.rsplit('/').next().map(str::to_ascii_lowercase)
                    == Some(want.clone())
        });
        let speaking = voices.iter().find(|v| {
            v.languages.iter().any(|l| {
                let l = l.to_ascii_lowercase();
                l == want || l.starts_with(&format!("{want}-"))
            })
        });
        let (by_name, by_language) = (named.is_some(), speaking.is_some());
        // eSpeak NG 1.51 lists voices that neither their name nor their language selects
        // (`Cherokee_`, `chr-US-Qaaa-x-west`); their file identifier (`iro/chr`) does.
        let identifier = named
            .or(speaking)
            .and_then(|v| CString::new(v.identifier.as_str()).ok());
        let api = self.api();
        // SAFETY: `c` is a valid NUL-terminated string for the duration of the call.
        if by_name && unsafe { (api.set_voice_by_name)(c.as_ptr()) } == EE_OK {
            self.steady_voice();
            return Ok(());
        }
        let mut spec = EspeakVoice {
            name: std::ptr::null(),
            languages: c.as_ptr(),
            identifier: std::ptr::null(),
            gender: 0,
            age: 0,
            variant: 0,
            xx1: 0,
            score: 0,
            spare: std::ptr::null_mut(),
        };
        // SAFETY: `spec` is a valid espeak_VOICE whose strings outlive the call; eSpeak only
        // reads it.
        if by_language && unsafe { (api.set_voice_by_properties)(&mut spec) } == EE_OK {
            self.steady_voice();
            return Ok(());
        }
        // SAFETY: as above, for the identifier's string.
        if let Some(id) = identifier {
            if unsafe { (api.set_voice_by_name)(id.as_ptr()) } == EE_OK {
                self.steady_voice();
                return Ok(());
            }
        }
        let mut langs: Vec<String> = voices
            .into_iter()
            .filter_map(|v| v.languages.into_iter().next())
            .collect();
        langs.sort();
        langs.dedup();
        Err(Error::Tts(format!(
            "no eSpeak NG voice `{voice}`; installed languages: {}",
            langs.join(", ")
        )))
    }

    /// Reloads the current voice with its pitch flutter and its roughness off (`flutter 0`,
    /// `roughness 8`), so that one text gives one waveform however many utterances the
    /// process synthesised before.
    ///
    /// eSpeak NG 1.51 adds a slow pitch "flutter" to voiced sounds from a table whose read
    /// position (`Flutter_ix`, a static inside its wave generator's `AdvanceParameters`) moves
    /// on by one step every 64 voiced samples and is never reset: not by a new voice, nor by
    /// `espeak_Initialize`. The pitch decides where each glottal cycle ends, so the same text
    /// came out a few cycles longer or shorter from call to call (11,507, 11,530, 11,515
    /// samples for "a papa"). Without flutter that position has no effect. The "roughness"
    /// (every second glottal cycle 1/16 quieter, counted by `cycle_count`, another static
    /// never reset) made the samples of an utterance with an odd number of cycles alternate
    /// from call to call; roughness 8 is past eSpeak's table (`N_ROUGHNESS`), which turns it
    /// off. With both, and the first utterance after initialisation thrown away (see
    /// [`Espeak::lock`]), the output is the same to the bit on every call (a test). What is
    /// lost: the flutter's ±2 Hz pitch wobble and the 6 % roughness. What is left: the pause
    /// between two clauses of one utterance (at a comma) can still be longer or shorter by
    /// history (4,915 or 3,571 zero samples in "hello, the dog ran" after different earlier
    /// utterances; every other sample the same); its state was not found.
    ///
    /// The voice is read from its file in eSpeak's data folder (`lang/` or `voices/`, and a
    /// `+variant` from `voices/!v/`), the two lines are appended, and the result is loaded
    /// with `espeak_SetVoiceByFile` from a temporary file that is removed at once. Where any
    /// of that fails (a voice file not found, no writable temporary folder) the voice stays as
    /// eSpeak set it, flutter and all.
    fn steady_voice(&mut self) {
        let api = self.api();
        // SAFETY: espeak_GetCurrentVoice returns NULL or eSpeak's current voice record, whose
        // strings stay valid until the voice changes; the identifier is copied at once.
        let id = unsafe {
            let v = (api.get_current_voice)();
            if v.is_null() {
                return;
            }
            c_string((*v).identifier)
        };
        let Some(text) = steady_voice_file(&api.data, &id) else {
            return;
        };
        static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!(
            "talkinghead-espeak-voice-{}-{n}",
            std::process::id()
        ));
        // create_new: never follows a link or reuses a file someone else put at that name.
        let written = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .and_then(|mut f| std::io::Write::write_all(&mut f, text.as_bytes()));
        if written.is_err() {
            return;
        }
        if let Ok(c) = CString::new(path.to_string_lossy().into_owned()) {
            // SAFETY: `c` is a NUL-terminated path; eSpeak reads the file during the call.
            unsafe { (api.set_voice_by_file)(c.as_ptr()) };
        }
        let _ = std::fs::remove_file(&path);
    }

    /// Synthesises `text` (UTF-8), calling `sink(samples, events)` for every buffer eSpeak
    /// produces (about 60 ms each), as it is produced; the events are the phoneme events of
    /// that buffer. `sink` returns `false` to stop early. Text whose root is `<speak` is
    /// SSML ([`Markup::Auto`]); see [`Espeak::synthesize_markup`].
    pub fn synthesize_with(
        &mut self,
        text: &str,
        sink: &mut dyn FnMut(&[i16], &[PhonemeEvent]) -> bool,
    ) -> Result<()> {
        self.synthesize_markup(text, Markup::Auto, sink).map(|_| ())
    }

    /// [`Espeak::synthesize_with`] with the markup stated: with SSML (`Markup::Ssml`, or
    /// `Markup::Auto` and a `<speak` root) the text is first checked for well-formedness (an
    /// unterminated tag or an unclosed or mismatched element is an [`Error::Invalid`] naming
    /// its byte offset) and then given to eSpeak NG with its `espeakSSML` flag, so that
    /// `<break>`, `<prosody>`, `<say-as>`, `<voice>` and the rest act and no markup is read
    /// aloud; elements eSpeak NG does not know are skipped silently (its own leniency).
    /// Returns the word events of the utterance (eSpeak NG's `espeakEVENT_WORD`).
    pub fn synthesize_markup(
        &mut self,
        text: &str,
        markup: Markup,
        sink: &mut dyn FnMut(&[i16], &[PhonemeEvent]) -> bool,
    ) -> Result<Vec<WordEvent>> {
        let ssml = markup.is_ssml(text);
        if ssml {
            check_ssml(text)?;
        }
        let c = CString::new(text)
            .map_err(|_| Error::Invalid("the text contains a NUL byte".into()))?;
        let rate = self.api().rate;
        let mut tail = SilentTail::new(rate);
        let mut trimmed =
            |samples: &[i16], events: &[PhonemeEvent]| tail.pass(samples, events, sink);
        let mut ctx = Context {
            sink: &mut trimmed,
            rate,
            events: Vec::new(),
            words: Vec::new(),
            panicked: false,
        };
        let api = self.api();
        let ctx_ptr: *mut Context = &mut ctx;
        CURRENT.with(|cur| cur.set(ctx_ptr.cast()));
        let flags = CHARS_UTF8 | PHONEMES | if ssml { SSML } else { 0 };
        // SAFETY: the callback is a valid `extern "C"` function; `c` is NUL-terminated and
        // outlives the call; in synchronous mode espeak_Synth calls the callback only on this
        // thread and only before it returns, while CURRENT points at `ctx`, which lives on this
        // stack frame until after CURRENT is cleared.
        let status = unsafe {
            (api.set_synth_callback)(Some(synth_callback));
            (api.synth)(
                c.as_ptr().cast(),
                c.as_bytes_with_nul().len(),
                0,
                POS_CHARACTER,
                0,
                flags,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
            )
        };
        CURRENT.with(|cur| cur.set(std::ptr::null_mut()));
        let (panicked, words) = (ctx.panicked, std::mem::take(&mut ctx.words));
        drop(ctx);
        tail.finish(sink);
        if panicked {
            return Err(Error::Tts("the synthesis callback panicked".into()));
        }
        if status != EE_OK {
            return Err(Error::Tts(format!("espeak_Synth failed (status {status})")));
        }
        let chars: Vec<char> = text.chars().collect();
        Ok(words
            .iter()
            .map(|&(pos, len, sample)| {
                let a = (pos.max(1) as usize - 1).min(chars.len());
                let b = (a + len.max(0) as usize).min(chars.len());
                WordEvent {
                    text: chars[a..b].iter().collect(),
                    sample,
                    time: sample as f64 / f64::from(rate.max(1)),
                }
            })
            .collect())
    }

    /// Synthesises `text` to mono audio and its phoneme events.
    pub fn synthesize(&mut self, text: &str) -> Result<Synthesis> {
        let mut pcm: Vec<i16> = Vec::new();
        let mut events = Vec::new();
        self.synthesize_with(text, &mut |s, e| {
            pcm.extend_from_slice(s);
            events.extend_from_slice(e);
            true
        })?;
        Ok(Synthesis {
            audio: Audio::from_i16_mono(self.sample_rate(), &pcm),
            events,
        })
    }
}

fn load(path: &Path) -> Result<Api> {
    // SAFETY: loading eSpeak NG runs its initialisers, which have no preconditions.
    let lib = unsafe { libloading::Library::new(path) }.map_err(|e| load_error(path, e))?;
    macro_rules! sym {
        ($name:literal) => {
            // SAFETY: the symbol's type is the C prototype of speak_lib.h (revision 12).
            *unsafe { lib.get($name) }.map_err(|e| load_error(path, e))?
        };
    }
    let initialize: unsafe extern "C" fn(c_int, c_int, *const c_char, c_int) -> c_int =
        sym!(b"espeak_Initialize\0");
    let info: unsafe extern "C" fn(*mut *const c_char) -> *const c_char = sym!(b"espeak_Info\0");
    let api = Api {
        set_synth_callback: sym!(b"espeak_SetSynthCallback\0"),
        set_voice_by_name: sym!(b"espeak_SetVoiceByName\0"),
        set_voice_by_file: sym!(b"espeak_SetVoiceByFile\0"),
        get_current_voice: sym!(b"espeak_GetCurrentVoice\0"),
        data: PathBuf::new(),
        set_voice_by_properties: sym!(b"espeak_SetVoiceByProperties\0"),
        list_voices: sym!(b"espeak_ListVoices\0"),
        synth: sym!(b"espeak_Synth\0"),
        rate: 0,
        version: String::new(),
        path: path.to_path_buf(),
        _lib: lib,
    };
    // SAFETY: synchronous output, default buffer length, default data path; options as
    // documented. Returns the sample rate or -1.
    let rate = unsafe {
        initialize(
            AUDIO_OUTPUT_SYNCHRONOUS,
            0,
            std::ptr::null(),
            INITIALIZE_PHONEME_EVENTS | INITIALIZE_PHONEME_IPA,
        )
    };
    if rate <= 0 {
        return Err(Error::Tts(format!(
            "{}: espeak_Initialize failed (is espeak-ng-data installed? Debian/Ubuntu: `apt-get install espeak-ng-data`)",
            path.display()
        )));
    }
    let mut data: *const c_char = std::ptr::null();
    // SAFETY: espeak_Info returns a static version string and points `data` at its static
    // data path.
    let (version, data) = unsafe { (c_string(info(&mut data)), c_string(data)) };
    Ok(Api {
        rate: rate as u32,
        version,
        data: PathBuf::from(data),
        ..api
    })
}

/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn c_string(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: by the function's contract.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// # Safety
/// `p` is NULL or eSpeak's language list: (priority byte, NUL-terminated name) pairs ending
/// with a zero priority byte.
unsafe fn languages(mut p: *const c_char) -> Vec<String> {
    let mut out = Vec::new();
    if p.is_null() {
        return out;
    }
    // SAFETY: by the function's contract every read stays inside the list.
    unsafe {
        while *p != 0 {
            p = p.add(1);
            let s = CStr::from_ptr(p);
            out.push(s.to_string_lossy().into_owned());
            p = p.add(s.to_bytes().len() + 1);
        }
    }
    out
}

/// The phoneme name of an event: up to 8 bytes of `id.string`, NUL-terminated unless full.
fn event_name(id: &EventId) -> String {
    // SAFETY: for phoneme events eSpeak writes `string`; every bit pattern is a valid [u8; 8].
    let bytes = unsafe { id.string };
    let n = bytes.iter().position(|&b| b == 0).unwrap_or(8);
    String::from_utf8_lossy(&bytes[..n]).into_owned()
}

/// eSpeak's synthesis callback.
///
/// # Safety
/// Called by eSpeak only, during `espeak_Synth` on the thread of [`Espeak::synthesize_with`],
/// with `n` samples at `wav` (or NULL) and an event list terminated by type 0 (or NULL).
unsafe extern "C" fn synth_callback(
    wav: *mut c_short,
    n: c_int,
    events: *mut EspeakEvent,
) -> c_int {
    let ctx = CURRENT.with(Cell::get).cast::<Context>();
    if ctx.is_null() {
        return 1;
    }
    // SAFETY: CURRENT points at the live Context of the espeak_Synth call on this thread
    // (see `synthesize_with`), and nothing else touches it during the callback.
    let ctx = unsafe { &mut *ctx };
    let samples: &[i16] = if wav.is_null() || n <= 0 {
        &[]
    } else {
        // SAFETY: eSpeak passes `n` valid samples at `wav` for the duration of the call.
        unsafe { std::slice::from_raw_parts(wav, n as usize) }
    };
    ctx.events.clear();
    if !events.is_null() {
        let mut e = events;
        // SAFETY: the event list is terminated by an event of type 0; we stop there.
        unsafe {
            while (*e).kind != EVENT_LIST_TERMINATED {
                if (*e).kind == EVENT_WORD {
                    let sample = (*e).sample.max(0) as u64;
                    ctx.words.push(((*e).text_position, (*e).length, sample));
                } else if (*e).kind == EVENT_PHONEME {
                    let sample = (*e).sample.max(0) as u64;
                    let mut ipa = event_name(&(*e).id);
                    if ipa.is_empty() {
                        ipa = crate::phoneme::PAUSE.to_string();
                    }
                    ctx.events.push(PhonemeEvent {
                        ipa,
                        sample,
                        time: sample as f64 / f64::from(ctx.rate.max(1)),
                    });
                }
                e = e.add(1);
            }
        }
    }
    let events = std::mem::take(&mut ctx.events);
    let go = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        (ctx.sink)(samples, &events)
    }));
    ctx.events = events;
    match go {
        Ok(true) => 0,
        Ok(false) => 1,
        Err(_) => {
            ctx.panicked = true;
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_library_is_a_clear_error() {
        let e = load(Path::new("/nonexistent/libespeak-ng.so.1"))
            .err()
            .expect("no such library");
        let m = e.to_string();
        assert!(m.contains("apt-get install libespeak-ng1"), "{m}");
        assert!(m.contains("/nonexistent/libespeak-ng.so.1"), "{m}");
    }

    /// One clause gives one waveform, however many utterances came before it (issue 16), in
    /// other voices and after changes of voice too. (Between the clauses of one
    /// utterance the pause can still differ by history: see `steady_voice`.)
    #[test]
    fn every_listed_voice_is_selected_by_its_language_name_and_file() {
        let Ok(mut engine) = Espeak::lock(None) else {
            eprintln!("eSpeak NG is not installed: skipped");
            return;
        };
        for v in engine.voices() {
            let mut ways = vec![v.name.clone(), v.identifier.clone()];
            ways.extend(v.languages.first().cloned());
            for way in ways {
                engine
                    .set_voice(&way)
                    .unwrap_or_else(|e| panic!("`{way}` ({}): {e}", v.identifier));
            }
        }
    }

    #[test]
    fn the_same_text_gives_the_same_samples_on_every_call() {
        let Ok(mut engine) = Espeak::lock(None) else {
            eprintln!("eSpeak NG is not installed: skipped");
            return;
        };
        for voice in ["en", "sv", "en-us", "en"] {
            engine.set_voice(voice).unwrap();
            for text in ["a papa", "the cat sat"] {
                let first = engine.synthesize(text).unwrap();
                for between in ["cat sat", "a papa, the cat sat.", "x"] {
                    engine.synthesize(between).unwrap();
                    let again = engine.synthesize(text).unwrap();
                    let (a, b) = (&first.audio.samples, &again.audio.samples);
                    assert_eq!(a.len(), b.len(), "{voice} `{text}` after `{between}`");
                    assert!(a == b, "{voice} `{text}` after `{between}`: samples differ");
                    assert_eq!(first.events, again.events, "{voice} `{text}`");
                }
            }
        }
    }

    #[test]
    fn event_names_stop_at_nul_or_eight_bytes() {
        let mut id = EventId { string: [0; 8] };
        // SAFETY: writing the `string` member of a local union.
        unsafe { id.string[..3].copy_from_slice("eː".as_bytes()) };
        assert_eq!(event_name(&id), "eː");
        let id = EventId {
            string: *b"abcdefgh",
        };
        assert_eq!(event_name(&id), "abcdefgh");
        assert_eq!(
            std::mem::size_of::<EspeakEvent>(),
            if cfg!(target_pointer_width = "64") {
                40
            } else {
                32
            }
        );
    }
}
