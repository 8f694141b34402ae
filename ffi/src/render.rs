//! Rendering through a head: a renderer with options (size, view, multisampling), frames at
//! time `t` into a caller RGBA buffer with a stride, and dumps of the whole source to video.

use std::ffi::c_char;

use talkinghead::render::{RenderSettings, View, MAX_SIZE};

use crate::args::{self, finite, out_slice, Options};
use crate::compat::DumpOptionsV1;
use crate::handle::{need, put, read, write};
use crate::head::th_head;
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

/// No anti-aliasing with 1 sample per pixel (`th_render_options.antialias`).
pub const TH_ANTIALIAS_NONE: u32 = 0;
/// With 1 sample per pixel, the edges of each frame smoothed as it is read back (an
/// FXAA-style filter: a few per cent of the frame's cost). The default.
pub const TH_ANTIALIAS_EDGES: u32 = 1;
/// `TH_ANTIALIAS_EDGES`, and in the opaque views the box around the mouth opening (the lips'
/// inner edges and the teeth) drawn at 2×2 samples per pixel and averaged into the frame, the
/// main pass leaving the inside of the mouth to it (about 1.15× the cost of one sample per
/// pixel on a software rasterizer; what the video commands use).
pub const TH_ANTIALIAS_EDGES_AND_LIPS: u32 = 2;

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
    /// With `samples` 1: a `TH_ANTIALIAS_` value (default `TH_ANTIALIAS_EDGES`); ignored with
    /// 4 samples. Added after the first release (ABI 1 still): a `struct_size` of the first
    /// version's 28 bytes reads as the default.
    pub antialias: u32,
    /// 1: frames are cleared to alpha 0 instead of `background_rgb` and come back with
    /// straight (not premultiplied) alpha: 0 where nothing is drawn, 255 on the head,
    /// fractional at anti-aliased edges. A dump of such frames needs an output that keeps
    /// alpha (`*.webm`, as VP9 with alpha; `*.png`; a directory of PNG frames; `*.rgba`), any
    /// other is `TH_STATUS_INVALID_ARGUMENT`. 0 (the default): opaque over `background_rgb`.
    /// Added after the first release (ABI 1 still): a `struct_size` of 28 or 32 bytes reads as
    /// 0.
    pub transparent: u32,
}

impl Options for th_render_options {
    const SIZES: &'static [usize] = &[28, 32, std::mem::size_of::<th_render_options>()];
    fn defaults() -> Self {
        th_render_options {
            struct_size: std::mem::size_of::<th_render_options>() as u32,
            width: 640,
            height: 480,
            samples: 4,
            view: TH_VIEW_FRONT,
            background_rgb: 0xECEEF2,
            frames_in_flight: 3,
            antialias: TH_ANTIALIAS_EDGES,
            transparent: 0,
        }
    }
}

fn view(v: u32) -> FfiResult<View> {
    let views = [
        (TH_VIEW_FRONT, View::Front),
        (TH_VIEW_PROFILE, View::Profile),
        (TH_VIEW_THREE_QUARTER, View::ThreeQuarter),
        (TH_VIEW_XRAY, View::Xray),
        (TH_VIEW_CUTAWAY, View::Cutaway),
    ];
    args::choice(v, &views, "view", "TH_VIEW_")
}

fn settings(o: &th_render_options) -> FfiResult<RenderSettings> {
    if o.background_rgb > 0xFF_FFFF {
        return Err(Failure::invalid(format!(
            "`background_rgb` {:#x} is not 0xRRGGBB",
            o.background_rgb
        )));
    }
    let [_, r, g, b] = o.background_rgb.to_be_bytes();
    // (smooth edges, multisampled lips)
    let modes = [
        (TH_ANTIALIAS_NONE, (false, false)),
        (TH_ANTIALIAS_EDGES, (true, false)),
        (TH_ANTIALIAS_EDGES_AND_LIPS, (true, true)),
    ];
    let (smooth_edges, supersample_mouth) =
        args::choice(o.antialias, &modes, "antialias", "TH_ANTIALIAS_")?;
    let transparent = match o.transparent {
        0 => false,
        1 => true,
        v => return Err(Failure::invalid(format!("`transparent` {v} is not 0 or 1"))),
    };
    let s = RenderSettings {
        smooth_edges,
        supersample_mouth,
        transparent,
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
    head: Option<&mut th_head>,
    options: *const th_render_options,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let o = unsafe { args::options_or_default(options, "options")? };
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

/// Drops the head's renderer, if any (its GPU memory is freed).
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_detach_renderer(head: Option<&mut th_head>) -> th_status {
    write(head, |h| {
        h.detach_renderer();
        Ok(())
    })
}

/// Changes the attached renderer's view (`TH_VIEW_`), with that view's default camera.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_set_view(head: Option<&mut th_head>, view_: u32) -> th_status {
    write(head, |h| {
        let v = view(view_)?;
        let r = h.renderer_mut().ok_or_else(no_renderer)?;
        Ok(r.set_view(v, None)?)
    })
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
    head: Option<&mut th_head>,
    t: f64,
    rgba: *mut u8,
    len: usize,
    stride: usize,
) -> th_status {
    write(head, |h| {
        let t = finite(t, "t")?;
        // SAFETY: the caller's contract.
        let out = unsafe { frame_out(h, rgba, len, stride)? };
        Ok(h.render_at(t, out, stride)?)
    })
}

/// The caller's frame buffer `rgba[0..len]`, cut to the size a frame with `stride` needs.
///
/// # Safety
/// `rgba` NULL or writable for `len` bytes.
unsafe fn frame_out<'a>(
    h: &talkinghead::Head,
    rgba: *mut u8,
    len: usize,
    stride: usize,
) -> FfiResult<&'a mut [u8]> {
    let need = frame_need(h, stride)?;
    // SAFETY: forwarded contract.
    Ok(&mut unsafe { out_slice(rgba, len, need, "rgba")? }[..need])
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
pub extern "C" fn th_head_render_submit(head: Option<&mut th_head>, t: f64) -> th_status {
    write(head, |h| {
        let t = finite(t, "t")?;
        h.renderer().ok_or_else(no_renderer)?;
        Ok(h.submit_at(t)?)
    })
}

/// Waits for the oldest submitted frame and copies it into `rgba[0..len]` (layout as
/// `th_head_render`); `*t` (may be NULL) gets its time. `TH_STATUS_INVALID_ARGUMENT` when no
/// frame is in flight.
///
/// # Safety
/// `head` a live handle; `rgba` writable for `len` bytes; `t` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_render_receive(
    head: Option<&mut th_head>,
    rgba: *mut u8,
    len: usize,
    stride: usize,
    t: Option<&mut f64>,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let out = unsafe { frame_out(h, rgba, len, stride)? };
        let time = h.receive(out, stride)?;
        put(
            t,
            time.ok_or_else(|| Failure::invalid("no frame is in flight: submit one first"))?,
        );
        Ok(())
    })
}

/// `*width` and `*height` get the attached renderer's image size, pixels.
///
/// # Safety
/// `head` a live handle; `width` and `height` writable.
#[no_mangle]
pub extern "C" fn th_head_render_size(
    head: Option<&th_head>,
    width: Option<&mut u32>,
    height: Option<&mut u32>,
) -> th_status {
    read(head, |h| {
        let (width, height) = (need(width, "width")?, need(height, "height")?);
        let r = h.renderer().ok_or_else(no_renderer)?;
        (*width, *height) = (r.settings().width, r.settings().height);
        Ok(())
    })
}

/// Options of `th_head_dump`. Initialise with `TH_DUMP_OPTIONS_INIT` or
/// `th_dump_options_default()`; set `output`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct th_dump_options {
    /// `sizeof(th_dump_options)`.
    pub struct_size: u32,
    /// Size, view and multisampling of the frames (its own `struct_size` is checked too:
    /// with 32, as the header before `transparent` had it, the 4 bytes after it are not read).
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

impl Options for th_dump_options {
    const SIZES: &'static [usize] = &[
        std::mem::size_of::<DumpOptionsV1>(),
        std::mem::size_of::<th_dump_options>(),
    ];
    fn defaults() -> Self {
        th_dump_options {
            struct_size: std::mem::size_of::<th_dump_options>() as u32,
            render: th_render_options::defaults(),
            fps: 60.0,
            duration: 0.0,
            output: std::ptr::null(),
            output_len: 0,
            audio: std::ptr::null(),
            audio_len: 0,
        }
    }
    unsafe fn read_version(ptr: *const Self, size: usize) -> Self {
        if size == std::mem::size_of::<Self>() {
            // SAFETY: a whole current struct (the caller's contract).
            return unsafe { ptr.read() };
        }
        // SAFETY: the first version's bytes (the caller's contract), aligned as this one.
        let v1 = unsafe { ptr.cast::<DumpOptionsV1>().read() };
        th_dump_options {
            struct_size: v1.struct_size,
            render: v1.render.current(),
            fps: v1.fps,
            duration: v1.duration,
            output: v1.output,
            output_len: v1.output_len,
            audio: v1.audio,
            audio_len: v1.audio_len,
        }
    }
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
    head: Option<&mut th_head>,
    options: *const th_dump_options,
    frames: Option<&mut u64>,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract; `o.render` is a whole struct.
        let o = unsafe { args::options(options, "options")? };
        let settings = settings(&unsafe { args::options(&o.render, "options->render")? })?;
        let fps = finite(o.fps, "options->fps")?;
        let duration = finite(o.duration, "options->duration")?;
        if duration < 0.0 {
            return Err(Failure::invalid(format!(
                "`options->duration` {duration} is negative"
            )));
        }
        // SAFETY: the caller's contract on the strings.
        let (out, audio) = unsafe {
            (
                args::path_arg(o.output, o.output_len, "options->output")?,
                args::optional_path(o.audio, o.audio_len, "options->audio")?,
            )
        };
        let duration = (duration > 0.0).then_some(duration);
        let stats = h.dump(settings, fps, duration, &out, audio.as_deref())?;
        put(frames, stats.frames);
        Ok(())
    })
}

// `transparent` took the 4 bytes of padding before `fps`: the dump options kept their size.
const _: () = assert!(std::mem::size_of::<th_render_options>() == 36);
const _: () = assert!(std::mem::size_of::<th_dump_options>() == 88);

const _: () = assert!(MAX_SIZE == 4096, "the option docs say 4096");

#[cfg(test)]
mod tests {
    use super::*;

    fn read_sized<T: Options>(mut o: T, size: usize) -> FfiResult<T> {
        // SAFETY: `o` is a whole T; its first field is the u32 size.
        unsafe {
            std::ptr::addr_of_mut!(o).cast::<u32>().write(size as u32);
            args::options(&o, "options")
        }
    }

    #[test]
    fn the_default_render_options_are_the_librarys_defaults() {
        assert_eq!(
            settings(&th_render_options::defaults()).unwrap(),
            RenderSettings::default()
        );
    }

    #[test]
    fn older_render_options_take_the_new_fields_defaults() {
        let mut o = th_render_options::defaults();
        o.width = 320;
        o.antialias = TH_ANTIALIAS_NONE;
        let old = read_sized(o, 28).unwrap();
        assert_eq!(old.width, 320, "the fields the old struct has are read");
        assert_eq!(
            old.antialias, TH_ANTIALIAS_EDGES,
            "the new one is the default"
        );
        let new = read_sized(o, std::mem::size_of::<th_render_options>()).unwrap();
        assert_eq!(new.antialias, TH_ANTIALIAS_NONE);
        assert!(!settings(&new).unwrap().smooth_edges);
    }

    #[test]
    fn transparent_is_read_from_the_current_size_only_and_must_be_0_or_1() {
        let mut o = th_render_options::defaults();
        o.transparent = 1;
        for (size, transparent) in [(28, false), (32, false), (36, true)] {
            let read = read_sized(o, size).unwrap();
            assert_eq!(settings(&read).unwrap().transparent, transparent, "{size}");
        }
        o.transparent = 2;
        let e = settings(&read_sized(o, 36).unwrap()).unwrap_err();
        assert_eq!(e.status, th_status::InvalidArgument);
        assert!(e.message.contains("`transparent` 2"), "{}", e.message);
    }

    /// A program built against the header before `transparent` passes 88-byte dump options
    /// (the same size as now) whose `render.struct_size` is 32: the 4 bytes after it are
    /// padding there, whatever they hold, and `transparent` takes its default.
    #[test]
    fn dump_options_with_32_byte_render_options_leave_the_padding_unread() {
        let mut o = th_dump_options::defaults();
        o.render.struct_size = 32;
        o.render.transparent = 0xDEAD_BEEF;
        o.fps = 30.0;
        // SAFETY: a whole struct.
        let d = unsafe { args::options(&o, "options") }.unwrap();
        assert_eq!(d.fps, 30.0);
        // SAFETY: a whole struct.
        let r = unsafe { args::options(&d.render, "options->render") }.unwrap();
        assert_eq!(r.transparent, 0);
        assert!(!settings(&r).unwrap().transparent);
    }

    #[test]
    fn sizes_outside_the_versions_are_refused_with_the_sizes_read() {
        let o = th_render_options::defaults();
        for (size, says) in [
            (0, "smaller than the first version's 28"),
            (24, "smaller than the first version's 28"),
            (30, "between the sizes of two versions"),
            (34, "between the sizes of two versions"),
            (40, "larger than this library's 36"),
        ] {
            let e = read_sized(o, size).unwrap_err();
            assert_eq!(e.status, th_status::StructSize);
            assert!(e.message.contains(says), "{size}: {}", e.message);
            assert!(e.message.contains("[28, 32, 36]"), "{}", e.message);
        }
    }

    #[test]
    fn first_version_dump_options_are_read_at_their_own_offsets() {
        let path = c"out.y4m";
        let mut v1 = DumpOptionsV1 {
            struct_size: 80,
            render: crate::compat::RenderOptionsV1([28, 48, 32, 1, TH_VIEW_PROFILE, 0x102030, 2]),
            fps: 25.0,
            duration: 1.5,
            output: path.as_ptr(),
            output_len: 7,
            audio: std::ptr::null(),
            audio_len: 0,
        };
        // SAFETY: a whole first-version struct, read as that version.
        let o = unsafe {
            args::options(
                std::ptr::addr_of_mut!(v1).cast::<th_dump_options>(),
                "options",
            )
        }
        .unwrap();
        assert_eq!((o.fps, o.duration, o.output_len), (25.0, 1.5, 7));
        assert_eq!(o.output, path.as_ptr());
        // SAFETY: a whole struct.
        let r = unsafe { args::options(&o.render, "options->render") }.unwrap();
        assert_eq!((r.width, r.height, r.samples), (48, 32, 1));
        assert_eq!(
            (r.view, r.background_rgb, r.frames_in_flight),
            (1, 0x102030, 2)
        );
        assert_eq!(r.antialias, TH_ANTIALIAS_EDGES);
        assert_eq!(r.transparent, 0);
    }
}
