//! Rendering through a head: a renderer with options (size, view, multisampling), frames at
//! time `t` into a caller RGBA buffer with a stride, and dumps of the whole source to video.

use std::ffi::c_char;

use talkinghead::render::{RenderSettings, View, MAX_SIZE};

use crate::args::{self, finite, need_out, write_out};
use crate::boundary;
use crate::head::{th_head, with_head};
use crate::log::{log, TH_LOG_INFO};
use crate::status::{th_status, Failure, FfiResult};

/// Opaque head from the front.
pub const TH_VIEW_FRONT: u32 = 0;
/// Opaque head from the subject's left.
pub const TH_VIEW_PROFILE: u32 = 1;
/// Opaque head from 35° to the subject's left and a little above.
pub const TH_VIEW_THREE_QUARTER: u32 = 2;
/// Translucent skin over teeth, tongue and mouth cavity.
pub const TH_VIEW_XRAY: u32 = 3;
/// The head cut at the midsagittal plane, seen from the cut.
pub const TH_VIEW_CUTAWAY: u32 = 4;

/// Options of a renderer. Initialise with `TH_RENDER_OPTIONS_INIT` or
/// `th_render_options_default()`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct th_render_options {
    /// `sizeof(th_render_options)`.
    pub struct_size: u32,
    /// Image width, pixels, 1 to 4096 (default 640).
    pub width: u32,
    /// Image height, pixels, 1 to 4096 (default 480).
    pub height: u32,
    /// Samples per pixel, 1 or 4 (default 4).
    pub samples: u32,
    /// A `TH_VIEW_` value (default `TH_VIEW_FRONT`).
    pub view: u32,
    /// Background colour `0xRRGGBB`, sRGB (default `0xECEEF2`).
    pub background_rgb: u32,
    /// Frames `th_head_render_submit` may queue before one is received, 1 to 8 (default 3).
    pub frames_in_flight: u32,
}

/// The default render options: 640×480, 4 samples, front view.
#[no_mangle]
pub extern "C" fn th_render_options_default() -> th_render_options {
    let d = th_render_options {
        struct_size: std::mem::size_of::<th_render_options>() as u32,
        width: 640,
        height: 480,
        samples: 4,
        view: TH_VIEW_FRONT,
        background_rgb: 0xECEEF2,
        frames_in_flight: 3,
    };
    boundary!(value d, { d })
}

fn view(v: u32) -> FfiResult<View> {
    Ok(match v {
        TH_VIEW_FRONT => View::Front,
        TH_VIEW_PROFILE => View::Profile,
        TH_VIEW_THREE_QUARTER => View::ThreeQuarter,
        TH_VIEW_XRAY => View::Xray,
        TH_VIEW_CUTAWAY => View::Cutaway,
        other => {
            return Err(Failure::invalid(format!(
                "`view` {other} is not a TH_VIEW_ value"
            )))
        }
    })
}

fn settings(o: &th_render_options) -> FfiResult<RenderSettings> {
    if o.background_rgb > 0xFF_FFFF {
        return Err(Failure::invalid(format!(
            "`background_rgb` {:#x} is not 0xRRGGBB",
            o.background_rgb
        )));
    }
    let [_, r, g, b] = o.background_rgb.to_be_bytes();
    let s = RenderSettings {
        width: o.width,
        height: o.height,
        samples: o.samples,
        view: view(o.view)?,
        background: [r, g, b],
        frames_in_flight: usize::try_from(o.frames_in_flight)
            .map_err(|_| Failure::invalid("`frames_in_flight` does not fit"))?,
        ..RenderSettings::default()
    };
    s.validate()?;
    Ok(s)
}

/// Attaches a renderer (replacing any earlier one): opens the GPU, or Mesa's software Vulkan
/// where there is none (`TH_STATUS_RENDER` with a message saying what to install when neither
/// works). `options` may be NULL for the defaults.
///
/// # Safety
/// `head` a live handle; `options` NULL or a readable `th_render_options`.
#[no_mangle]
pub unsafe extern "C" fn th_head_attach_renderer(
    head: *mut th_head,
    options: *const th_render_options,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let o = if options.is_null() {
                th_render_options_default()
            } else {
                args::options(options, "options")?
            };
            h.attach_renderer(settings(&o)?)?;
            if let Some(r) = h.renderer() {
                log(
                    TH_LOG_INFO,
                    &format!("renderer on {}", r.gpu().adapter_summary()),
                );
            }
            Ok(())
        })
    }
}

/// Drops the head's renderer, if any (its GPU memory is freed).
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub unsafe extern "C" fn th_head_detach_renderer(head: *mut th_head) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            h.detach_renderer();
            Ok(())
        })
    }
}

/// Changes the attached renderer's view (`TH_VIEW_`), with that view's default camera.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub unsafe extern "C" fn th_head_set_view(head: *mut th_head, view_: u32) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let v = view(view_)?;
            let r = h.renderer_mut().ok_or_else(no_renderer)?;
            Ok(r.set_view(v, None)?)
        })
    }
}

fn no_renderer() -> Failure {
    Failure::new(
        th_status::NoRenderer,
        "no renderer is attached: call th_head_attach_renderer first",
    )
}

/// Renders the head at `t` seconds into `rgba[0..len]`: RGBA8 sRGB, top row first, rows
/// `stride` bytes apart (`stride` ≥ 4 × width, `len` ≥ stride × (height − 1) + 4 × width).
/// Bytes between rows are not written.
///
/// # Safety
/// `head` a live handle; `rgba` writable for `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_render(
    head: *mut th_head,
    t: f64,
    rgba: *mut u8,
    len: usize,
    stride: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let t = finite(t, "t")?;
            let need = frame_need(h, stride)?;
            let out = args::out_slice(rgba, len, need, "rgba")?;
            Ok(h.render_at(t, &mut out[..need], stride)?)
        })
    }
}

fn frame_need(h: &talkinghead::Head, stride: usize) -> FfiResult<usize> {
    let r = h.renderer().ok_or_else(no_renderer)?;
    let (w, ht) = (r.settings().width as usize, r.settings().height as usize);
    if stride < w * 4 {
        return Err(Failure::invalid(format!(
            "`stride` {stride} is less than 4 × width = {}",
            w * 4
        )));
    }
    stride
        .checked_mul(ht - 1)
        .and_then(|n| n.checked_add(w * 4))
        .ok_or_else(|| Failure::invalid("`stride` × height overflows"))
}

/// Deforms the head at `t` seconds and queues its frame on the device without waiting (the
/// CPU can prepare the next frame meanwhile). At most `frames_in_flight` frames wait
/// (`TH_STATUS_INVALID_ARGUMENT` beyond); receive them in order with
/// `th_head_render_receive`. `th_head_render` drops frames in flight.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub unsafe extern "C" fn th_head_render_submit(head: *mut th_head, t: f64) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let t = finite(t, "t")?;
            h.renderer().ok_or_else(no_renderer)?;
            Ok(h.submit_at(t)?)
        })
    }
}

/// Waits for the oldest submitted frame and copies it into `rgba[0..len]` (layout as
/// `th_head_render`); `*t` (may be NULL) gets its time. `TH_STATUS_INVALID_ARGUMENT` when no
/// frame is in flight.
///
/// # Safety
/// `head` a live handle; `rgba` writable for `len` bytes; `t` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_render_receive(
    head: *mut th_head,
    rgba: *mut u8,
    len: usize,
    stride: usize,
    t: *mut f64,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let need = frame_need(h, stride)?;
            let out = args::out_slice(rgba, len, need, "rgba")?;
            match h.receive(&mut out[..need], stride)? {
                Some(time) => {
                    write_out(t, time);
                    Ok(())
                }
                None => Err(Failure::invalid("no frame is in flight: submit one first")),
            }
        })
    }
}

/// `*width` and `*height` get the attached renderer's image size, pixels.
///
/// # Safety
/// `head` a live handle; `width` and `height` writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_render_size(
    head: *mut th_head,
    width: *mut u32,
    height: *mut u32,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            need_out(width, "width")?;
            need_out(height, "height")?;
            let r = h.renderer().ok_or_else(no_renderer)?;
            write_out(width, r.settings().width);
            write_out(height, r.settings().height);
            Ok(())
        })
    }
}

/// Options of `th_head_dump`. Initialise with `TH_DUMP_OPTIONS_INIT` or
/// `th_dump_options_default()`; set `output`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct th_dump_options {
    /// `sizeof(th_dump_options)`.
    pub struct_size: u32,
    /// Size, view and multisampling of the frames (its own `struct_size` is checked too).
    pub render: th_render_options,
    /// Frames per second, in [1, 1000] (default 60). Frame `i` shows `t = i / fps`.
    pub fps: f64,
    /// Seconds to render; 0 for the whole source: to the later of the source's end (the
    /// pushed phonemes' end, or a track's `start + frames / rate`) and the WAV's end.
    pub duration: f64,
    /// Output as UTF-8 bytes: `*.y4m`, `*.mp4` `*.mov` `*.mkv` `*.webm` `*.avi` `*.gif`
    /// (through ffmpeg), `*.png` (one still), `*.rgba`, or a directory of PNG frames (an
    /// existing one, or a name without extension); other extensions are refused. Written
    /// under a temporary name beside it and renamed into place when complete.
    pub output: *const c_char,
    /// Length of `output`.
    pub output_len: usize,
    /// A WAV file (it starts at t = 0): muxed into a video output, and the dump lasts at
    /// least as long as it when `duration` is 0; NULL (length 0) for none.
    pub audio: *const c_char,
    /// Length of `audio`.
    pub audio_len: usize,
}

/// The default dump options (60 fps, the whole source, no output set).
#[no_mangle]
pub extern "C" fn th_dump_options_default() -> th_dump_options {
    let d = th_dump_options {
        struct_size: std::mem::size_of::<th_dump_options>() as u32,
        render: th_render_options_default(),
        fps: 60.0,
        duration: 0.0,
        output: std::ptr::null(),
        output_len: 0,
        audio: std::ptr::null(),
        audio_len: 0,
    };
    boundary!(value d, { d })
}

/// Renders the head's source (phonemes or track) from t = 0 to a video or frames, with a
/// renderer of its own (the attached one is not used). `*frames` (may be NULL) gets the number
/// of frames written.
///
/// # Safety
/// `head` a live handle; `options` a readable `th_dump_options` whose strings are readable for
/// their lengths; `frames` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_dump(
    head: *mut th_head,
    options: *const th_dump_options,
    frames: *mut u64,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe {
        with_head(head, |h| {
            let o = args::options(options, "options")?;
            let r = args::options(&o.render, "options->render")?;
            let settings = settings(&r)?;
            let fps = finite(o.fps, "options->fps")?;
            let duration = finite(o.duration, "options->duration")?;
            if duration < 0.0 {
                return Err(Failure::invalid(format!(
                    "`options->duration` {duration} is negative"
                )));
            }
            let out = args::path_arg(o.output, o.output_len, "options->output")?;
            let audio = args::optional_path(o.audio, o.audio_len, "options->audio")?;
            let duration = (duration > 0.0).then_some(duration);
            let stats = h.dump(settings, fps, duration, &out, audio.as_deref())?;
            write_out(frames, stats.frames);
            Ok(())
        })
    }
}

const _: () = assert!(MAX_SIZE == 4096, "the option docs say 4096");
