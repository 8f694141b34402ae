//! The option structs as the first release's header (0.1.0, ABI 1:
//! `ffi/tests/c/compat/talkinghead-0.1.0-abi1.h`) laid them out, and the by-value
//! `th_…_options_default()` symbols that programs built against it call.
//!
//! A struct returned by value is written into room the caller made for it, as big as the
//! struct in the caller's header: a library function returning a grown struct writes past the
//! end of an older program's. So these symbols keep the first release's layouts for good, and
//! today's header defines `th_…_options_default()` inline from the `TH_…_OPTIONS_INIT` macros
//! (cbindgen.toml leaves these declarations out of it), so that every program gets the struct
//! of the header it was built with.

use std::ffi::c_char;

use crate::args::Options;
use crate::head::th_head_options;
use crate::render::{th_dump_options, th_render_options};

/// `th_render_options` of the first release (28 bytes): `struct_size`, `width`, `height`,
/// `samples`, `view`, `background_rgb`, `frames_in_flight`, the prefix of today's.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptionsV1(pub [u32; 7]);

impl RenderOptionsV1 {
    /// The first release's fields of `o`.
    fn of(o: &th_render_options) -> Self {
        let size = std::mem::size_of::<Self>() as u32;
        RenderOptionsV1([
            size,
            o.width,
            o.height,
            o.samples,
            o.view,
            o.background_rgb,
            o.frames_in_flight,
        ])
    }

    /// Today's struct with these fields and the defaults of the later ones (`struct_size`
    /// stays the first release's, so that it is read as that version).
    pub fn current(self) -> th_render_options {
        let [struct_size, width, height, samples, view, background_rgb, frames_in_flight] = self.0;
        th_render_options {
            struct_size,
            width,
            height,
            samples,
            view,
            background_rgb,
            frames_in_flight,
            ..th_render_options::defaults()
        }
    }
}

/// `th_dump_options` of the first release (80 bytes): its `render` the 28 bytes of the first
/// `th_render_options`, so every later field sat 8 bytes earlier than today. Its fields are
/// today's, in the same order (the library only reads and makes it).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct DumpOptionsV1 {
    /// 80.
    pub(crate) struct_size: u32,
    /// The render options.
    pub(crate) render: RenderOptionsV1,
    /// Frames per second.
    pub(crate) fps: f64,
    /// Seconds to render, 0 for the whole source.
    pub(crate) duration: f64,
    /// The output path's bytes.
    pub(crate) output: *const c_char,
    /// Length of `output`.
    pub(crate) output_len: usize,
    /// The WAV path's bytes, or NULL.
    pub(crate) audio: *const c_char,
    /// Length of `audio`.
    pub(crate) audio_len: usize,
}

/// The default head options (the built-in head and mapping); the struct has not changed
/// since the first release.
#[no_mangle]
pub extern "C" fn th_head_options_default() -> th_head_options {
    th_head_options::defaults()
}

/// The default render options (640×480, 4 samples, front view) in the first release's layout.
#[no_mangle]
pub extern "C" fn th_render_options_default() -> RenderOptionsV1 {
    RenderOptionsV1::of(&th_render_options::defaults())
}

/// The default dump options (60 fps, the whole source, no output set) in the first release's
/// layout.
#[no_mangle]
pub extern "C" fn th_dump_options_default() -> DumpOptionsV1 {
    let d = th_dump_options::defaults();
    DumpOptionsV1 {
        struct_size: std::mem::size_of::<DumpOptionsV1>() as u32,
        render: RenderOptionsV1::of(&d.render),
        fps: d.fps,
        duration: d.duration,
        output: d.output,
        output_len: d.output_len,
        audio: d.audio,
        audio_len: d.audio_len,
    }
}

// The sizes of the first header's structs (its test asserts them from C too).
const _: () = assert!(std::mem::size_of::<th_head_options>() == 40);
const _: () = assert!(std::mem::size_of::<RenderOptionsV1>() == 28);
const _: () = assert!(std::mem::size_of::<DumpOptionsV1>() == 80);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args;

    /// What the frozen symbols return reads, through the version logic, as today's defaults.
    #[test]
    fn the_first_release_defaults_read_as_todays_defaults() {
        let r = th_render_options_default();
        assert_eq!(r.0[0], 28);
        // SAFETY: a whole first-version struct, read as that version.
        let read = unsafe { args::options(std::ptr::from_ref(&r).cast(), "options") }.unwrap();
        let want = th_render_options {
            struct_size: 28,
            ..th_render_options::defaults()
        };
        assert_eq!(format!("{read:?}"), format!("{want:?}"));
        assert_eq!(RenderOptionsV1::of(&read), r);

        let d = th_dump_options_default();
        assert_eq!((d.struct_size, d.fps, d.duration), (80, 60.0, 0.0));
        // SAFETY: as above.
        let read: th_dump_options =
            unsafe { args::options(std::ptr::from_ref(&d).cast(), "options") }.unwrap();
        assert_eq!((read.fps, read.duration, read.output_len), (60.0, 0.0, 0));
        assert!(read.output.is_null() && read.audio.is_null());
        assert_eq!(format!("{:?}", read.render), format!("{want:?}"));
    }
}
