//! The head handle: creation from the built-in model or a model file, the parameter source
//! (phonemes or a track), pushing phonemes, and evaluation at time `t` into caller arrays.

use std::ffi::c_char;
use std::path::Path;
use std::ptr;

use talkinghead::limits::MAX_TEXT_FILE_BYTES;
use talkinghead::measures::MEASURE_NAMES;
use talkinghead::phoneme::{read_bytes, Format, ReadOptions};
use talkinghead::{Head, Model, Source};

use crate::args::{self, finite, out_slice, str_arg, Options};
use crate::boundary;
use crate::handle::{self, impl_handle, need, put, read, set, write, Guarded};
use crate::log::{log, TH_LOG_WARN};
use crate::status::{th_status, Failure};
use crate::TH_ABI_VERSION;

/// A talking head (opaque): a model, its parameter source, and optionally a renderer.
pub struct th_head(Guarded<Head>);
impl_handle!(th_head, Head, "head");

/// Parameters come from the phoneme timeline through the mapping (the default).
pub const TH_SOURCE_PHONEMES: u32 = 0;
/// Parameters come from the loaded trajectory file.
pub const TH_SOURCE_TRACK: u32 = 1;

/// Options of `th_head_new`. Initialise with `TH_HEAD_OPTIONS_INIT` or `th_head_options_default()`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct th_head_options {
    /// `sizeof(th_head_options)`.
    pub struct_size: u32,
    /// Model file (`.glb`) as UTF-8 bytes; NULL (with length 0) for the built-in head.
    pub model_path: *const c_char,
    /// Length of `model_path` in bytes.
    pub model_path_len: usize,
    /// Mapping file (JSON); NULL (with length 0) for the built-in mapping.
    pub mapping_path: *const c_char,
    /// Length of `mapping_path` in bytes.
    pub mapping_path_len: usize,
}

impl Options for th_head_options {
    const SIZES: &'static [usize] = &[std::mem::size_of::<th_head_options>()];
    fn defaults() -> Self {
        th_head_options {
            struct_size: Self::SIZES[0] as u32,
            model_path: ptr::null(),
            model_path_len: 0,
            mapping_path: ptr::null(),
            mapping_path_len: 0,
        }
    }
}

/// Creates a head. `abi_version` must be `TH_ABI_VERSION` (the header's); `options` may be
/// NULL for the defaults. On success `*out` gets the handle (free it with `th_head_free`).
///
/// # Safety
/// `options` must be NULL or a readable `th_head_options` whose paths are readable for their
/// lengths; `out` writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_new(
    abi_version: u32,
    options: *const th_head_options,
    out: Option<&mut *mut th_head>,
) -> th_status {
    handle::create(out, || {
        if abi_version != TH_ABI_VERSION {
            return Err(Failure::new(
                th_status::AbiMismatch,
                format!("the program was built with ABI version {abi_version}; this library has ABI version {TH_ABI_VERSION}: rebuild against this library's talkinghead.h"),
            ));
        }
        // SAFETY: the caller's contract on `options` and its paths.
        let (model, mapping) = unsafe {
            let o = args::options_or_default(options, "options")?;
            (
                args::optional_path(o.model_path, o.model_path_len, "options->model_path")?,
                args::optional_path(o.mapping_path, o.mapping_path_len, "options->mapping_path")?,
            )
        };
        let mut head = match model {
            Some(p) => Head::from_model_file(&p)?,
            None => Head::new(Model::default_head())?,
        };
        if let Some(p) = mapping {
            head.load_mapping(&p)?;
        }
        Ok(head)
    })
}

/// Frees a head (and its renderer). `th_head_free(NULL)` does nothing; a poisoned head may be
/// freed.
///
/// # Safety
/// `head` must be NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn th_head_free(head: Option<Box<th_head>>) {
    handle::free(head);
}

/// A call on `head` with the file `path[0..len]`.
///
/// # Safety
/// `path` readable for `len` bytes.
unsafe fn with_path(
    head: Option<&mut th_head>,
    path: *const c_char,
    len: usize,
    body: impl FnOnce(&mut Head, &Path) -> talkinghead::Result<()>,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let p = unsafe { args::path_arg(path, len, "path")? };
        Ok(body(h, &p)?)
    })
}

/// Loads a mapping file (JSON) and uses it for the phoneme source; the timeline is cleared.
///
/// # Safety
/// `head` a live handle; `path` readable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_load_mapping(
    head: Option<&mut th_head>,
    path: *const c_char,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { with_path(head, path, len, Head::load_mapping) }
}

/// Loads a trajectory file (TSV track; columns named after parameters) for the track source.
/// The source is not changed (see `th_head_set_source`).
///
/// # Safety
/// `head` a live handle; `path` readable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_load_track(
    head: Option<&mut th_head>,
    path: *const c_char,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { with_path(head, path, len, Head::load_track) }
}

/// Reads a label file (`.pho`, `.lab`, `.TextGrid`, `.marks`, `.json`; the TTS vendors'
/// timing: `.azure.json`, `.oculus.json` or `.csv`, `.words.json`, or such JSON told by its
/// contents — docs/tts-timing.md) into a cleared, finished phoneme timeline.
///
/// # Safety
/// `head` a live handle; `path` readable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_load_phonemes(
    head: Option<&mut th_head>,
    path: *const c_char,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { with_path(head, path, len, |h, p| reporting(h, |h| h.load_phonemes(p))) }
}

/// Reads timing data held in memory, `data[0..len]` (UTF-8, or UTF-16 with a BOM), in the
/// format named `format[0..format_len]` — `"azure"` (Azure Speech viseme events: a JSON list
/// of `{"VisemeId", "AudioOffset"}`), `"oculus"` (OVRLipSync viseme frames, CSV or JSON),
/// `"words"` (word timestamps with text, JSON, phonemised with eSpeak NG in `voice`), or a
/// label format (`"pho"`, `"lab"`, `"textgrid"`, `"polly"`, `"json"`) — into a cleared,
/// finished phoneme timeline (docs/tts-timing.md). `voice` NULL with length 0 means `"en"`;
/// it matters only for `"words"`. A malformed input returns `TH_STATUS_PARSE` with the entry
/// or line and the problem in `th_last_error_message`; an unknown format name
/// `TH_STATUS_INVALID_ARGUMENT`.
///
/// # Safety
/// `head` a live handle; `data` readable for `len` bytes; `format` readable for `format_len`
/// bytes; `voice` NULL or readable for `voice_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_load_timing(
    head: Option<&mut th_head>,
    data: *const c_char,
    len: usize,
    format: *const c_char,
    format_len: usize,
    voice: *const c_char,
    voice_len: usize,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let (name, bytes, voice) = unsafe {
            (
                str_arg(format, format_len, "format")?,
                args::bytes_arg(data, len, MAX_TEXT_FILE_BYTES, "data")?,
                args::optional_str(voice, voice_len, "voice")?,
            )
        };
        let fmt = Format::from_name(name).ok_or_else(|| {
            Failure::invalid(format!(
                "unknown timing format `{name}` (azure, oculus, words, pho, lab, textgrid, polly, json)"
            ))
        })?;
        let options = ReadOptions {
            voice: voice.map(str::to_string),
            ..Default::default()
        };
        let timeline = read_bytes(&format!("{name} timing data"), bytes, fmt, &options)?;
        Ok(reporting(h, |h| h.set_timeline(&timeline))?)
    })
}

/// Chooses the parameter source: `TH_SOURCE_PHONEMES`, `TH_SOURCE_TRACK` (which needs a
/// loaded track) or `TH_SOURCE_CALLBACK` (which needs `th_head_set_callback_source`).
#[no_mangle]
pub extern "C" fn th_head_set_source(head: Option<&mut th_head>, source: u32) -> th_status {
    write(head, |h| {
        let sources = [
            (TH_SOURCE_PHONEMES, Source::Phonemes),
            (TH_SOURCE_TRACK, Source::Track),
            (crate::layer::TH_SOURCE_CALLBACK, Source::Custom),
        ];
        Ok(h.set_source(args::choice(source, &sources, "source", "TH_SOURCE_")?)?)
    })
}

/// Runs `f` on `h` and logs (`TH_LOG_WARN`) each phoneme it had to replace.
pub(crate) fn reporting<T>(
    h: &mut Head,
    f: impl FnOnce(&mut Head) -> talkinghead::Result<T>,
) -> talkinghead::Result<T> {
    let before = h.fallbacks().len();
    let value = f(h)?;
    for f in h.fallbacks().iter().skip(before) {
        log(
            TH_LOG_WARN,
            &format!(
                "phoneme `{}` is not in the mapping; using `{}`",
                f.symbol, f.used
            ),
        );
    }
    Ok(value)
}

/// Pushes a phoneme: IPA as UTF-8 bytes `ipa[0..len]`, onset and duration in seconds (finite,
/// duration > 0). Onsets must not go back; an onset before the previous phoneme's end cuts it.
/// A symbol the mapping lacks falls back to the nearest class (logged once, `TH_LOG_WARN`).
/// The head holds at most 65,536 phonemes ahead of its clock (over an hour of speech): call
/// `th_head_advance` as playback moves, and pushes past the cap are `TH_STATUS_INVALID_ARGUMENT`
/// saying so.
///
/// # Safety
/// `head` a live handle; `ipa` readable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_push_phoneme(
    head: Option<&mut th_head>,
    ipa: *const c_char,
    len: usize,
    onset: f64,
    duration: f64,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let ipa = unsafe { str_arg(ipa, len, "ipa")? };
        let (onset, duration) = (finite(onset, "onset")?, finite(duration, "duration")?);
        Ok(reporting(h, |h| h.push_phoneme(ipa, onset, duration))?)
    })
}

/// Pushes a phoneme event (onset only, seconds): it lasts until the next onset or
/// `th_head_finish`. The cap of `th_head_push_phoneme` applies.
///
/// # Safety
/// `head` a live handle; `ipa` readable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_push_event(
    head: Option<&mut th_head>,
    ipa: *const c_char,
    len: usize,
    onset: f64,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let ipa = unsafe { str_arg(ipa, len, "ipa")? };
        let onset = finite(onset, "onset")?;
        Ok(reporting(h, |h| h.push_event(ipa, onset))?)
    })
}

/// Ends the utterance at `end` seconds: every time is final; pushes fail until
/// `th_head_clear`. An `end` before the newest onset, and a second finish, are
/// `TH_STATUS_INVALID_ARGUMENT` (nothing changes).
#[no_mangle]
pub extern "C" fn th_head_finish(head: Option<&mut th_head>, end: f64) -> th_status {
    write(head, |h| Ok(h.finish(finite(end, "end")?)?))
}

/// Empties the phoneme timeline (a new utterance).
#[no_mangle]
pub extern "C" fn th_head_clear(head: Option<&mut th_head>) -> th_status {
    write(head, |h| {
        h.clear();
        Ok(())
    })
}

/// Drops phonemes that cannot influence times at or after `t` seconds (memory stays bounded
/// in a long stream); earlier times are no longer exact.
#[no_mangle]
pub extern "C" fn th_head_advance(head: Option<&mut th_head>, t: f64) -> th_status {
    write(head, |h| Ok(h.advance(finite(t, "t")?)?))
}

/// `*horizon` gets the latest time (seconds) whose parameters no later push can change: the
/// newest onset (of `th_head_push_phoneme` or `th_head_push_event`) minus the look-ahead; `INFINITY` after `th_head_finish` or with a track;
/// `-INFINITY` before any phoneme. `*lookahead` (may be NULL) gets the look-ahead, seconds.
#[no_mangle]
pub extern "C" fn th_head_horizon(
    head: Option<&th_head>,
    horizon: Option<&mut f64>,
    lookahead: Option<&mut f64>,
) -> th_status {
    read(head, |h| {
        *need(horizon, "horizon")? = h.horizon();
        put(lookahead, h.lookahead());
        Ok(())
    })
}

/// `*count` gets the number of parameters (the length of every parameter array).
#[no_mangle]
pub extern "C" fn th_head_parameter_count(
    head: Option<&th_head>,
    count: Option<&mut usize>,
) -> th_status {
    read(head, |h| set(count, "count", h.parameter_count()))
}

/// Copies parameter `index`'s name and a NUL into `buf[0..cap]`; `*needed` (may be NULL) gets
/// the size required (`buf` NULL with `cap` 0 asks for it only, and succeeds). Also `*min`/`*max` (each may be NULL): its valid range
/// (dimensionless, 0 neutral).
///
/// Parameters are named at run time (there are no index constants: an imported head has its
/// own table). The default head's 28, in order: the thirteen articulatory ones `jaw_open`,
/// `jaw_shift`, `jaw_thrust`, `lip_rounding`, `upper_lip_raise`, `lower_lip_depress`,
/// `upper_lip_retract`, `lower_lip_retract`, `tongue_dorsum_raise`, `tongue_body_raise`,
/// `tongue_tip_raise`, `tongue_tip_advance`, `tongue_advance`, then the fifteen expression
/// channels `eye_blink_left`, `eye_blink_right`, `eye_yaw`, `eye_pitch`, `eye_vergence`,
/// `head_yaw`, `head_pitch`, `head_roll`, `brow_inner_raise`, `brow_outer_raise`, `brow_lower`,
/// `smile`, `frown`, `cheek_raise`, `nose_wrinkle` (docs/expression.md). Look a name up by index here
/// and address parameters by name; an imported head may lack any expression channel.
///
/// # Safety
/// `buf` NULL or writable for `cap` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_parameter_info(
    head: Option<&th_head>,
    index: usize,
    buf: *mut c_char,
    cap: usize,
    needed: Option<&mut usize>,
    min: Option<&mut f32>,
    max: Option<&mut f32>,
) -> th_status {
    read(head, |h| {
        let p = &h.model().parameters[args::index(index, h.parameter_count(), "index")?];
        // SAFETY: the caller's contract.
        unsafe { args::copy_info(&p.name, (buf, cap), needed, [(min, p.min), (max, p.max)]) }
    })
}

/// Evaluates the parameters at `t` seconds into `out[0..len]` (`len` ≥ the parameter count;
/// that many are written).
///
/// # Safety
/// `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_head_eval_params(
    head: Option<&th_head>,
    t: f64,
    out: *mut f32,
    len: usize,
) -> th_status {
    read(head, |h| {
        let (t, n) = (finite(t, "t")?, h.parameter_count());
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, n, "out")? };
        let mut y = vec![0.0; n];
        h.params_at(t, &mut y)?;
        out[..n].copy_from_slice(&y);
        Ok(())
    })
}

/// The number of articulatory measures (the same for every head).
#[no_mangle]
pub extern "C" fn th_measure_count() -> usize {
    boundary!(value MEASURE_NAMES.len(), { MEASURE_NAMES.len() })
}

/// Measure `index`'s name (`"lip_aperture_mm"`, …), a static NUL-terminated string; NULL when
/// `index` is out of range.
#[no_mangle]
pub extern "C" fn th_measure_name(index: usize) -> *const c_char {
    const NAMES: [&std::ffi::CStr; 7] = [
        c"lip_aperture_mm",
        c"lip_width_mm",
        c"lip_protrusion_mm",
        c"incisor_gap_mm",
        c"tongue_tip_palate_mm",
        c"tongue_dorsum_palate_mm",
        c"lower_lip_teeth_mm",
    ];
    boundary!(value ptr::null(), {
        debug_assert!(NAMES.iter().zip(MEASURE_NAMES).all(|(a, b)| a.to_bytes() == b.as_bytes()));
        NAMES.get(index).map_or(ptr::null(), |n| n.as_ptr())
    })
}

/// Evaluates the articulatory measures (millimetres; NaN where the model lacks a part) at `t`
/// seconds into `out[0..len]` (`len` ≥ `th_measure_count()`).
///
/// # Safety
/// `head` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_head_eval_measures(
    head: Option<&mut th_head>,
    t: f64,
    out: *mut f32,
    len: usize,
) -> th_status {
    write(head, |h| {
        let t = finite(t, "t")?;
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, MEASURE_NAMES.len(), "out")? };
        let m = h.measures_at(t)?.values();
        out[..m.len()].copy_from_slice(&m);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_on_a_head_poisons_it_and_free_still_works() {
        let mut h: *mut th_head = ptr::null_mut();
        // SAFETY: valid out pointer; the handle is used on this thread only and freed once.
        unsafe {
            assert_eq!(
                th_head_new(TH_ABI_VERSION, ptr::null(), Some(&mut h)),
                th_status::Ok
            );
            let mut n = 0usize;
            assert_eq!(
                th_head_parameter_count(h.as_ref(), Some(&mut n)),
                th_status::Ok
            );
            let s = write(h.as_mut(), |_| panic!("deliberate"));
            assert_eq!(s, th_status::Panic);
            assert!(crate::status::last_error().contains("deliberate"));
            let mut m = 0usize;
            assert_eq!(
                th_head_parameter_count(h.as_ref(), Some(&mut m)),
                th_status::Poisoned
            );
            assert_eq!(m, 0, "no output on failure");
            th_head_free(Some(Box::from_raw(h)));
        }
    }
}
