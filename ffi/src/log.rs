//! The log callback: one per process, called synchronously on the thread that made the call
//! that logs.

use std::ffi::{c_char, c_void};
use std::sync::RwLock;

/// Log level: a panic caught at the boundary, a device lost.
pub const TH_LOG_ERROR: u32 = 1;
/// Log level: something the caller should know (an unknown phoneme and what replaced it).
pub const TH_LOG_WARN: u32 = 2;
/// Log level: what the library did (the GPU adapter a renderer opened).
pub const TH_LOG_INFO: u32 = 3;
/// Log level: every failed call with its status and message.
pub const TH_LOG_DEBUG: u32 = 4;

/// A log callback: `user_data` as given to `th_set_log_callback`, the level (`TH_LOG_*`), and
/// the message as UTF-8 bytes (`message[0..len]`, not NUL-terminated, valid only during the
/// call). It runs on the thread that made the library call that logs, while that call is in
/// progress; it must not call `th_set_log_callback`.
pub type th_log_callback = Option<
    unsafe extern "C" fn(user_data: *mut c_void, level: u32, message: *const c_char, len: usize),
>;

#[derive(Clone, Copy)]
struct Sink {
    callback: unsafe extern "C" fn(*mut c_void, u32, *const c_char, usize),
    /// The caller's pointer, kept as an integer: the library never dereferences it.
    user_data: usize,
    max_level: u32,
}

static SINK: RwLock<Option<Sink>> = RwLock::new(None);

/// Installs (or, with a `None` callback, removes) the process's log sink.
pub fn set(callback: th_log_callback, user_data: *mut c_void, max_level: u32) {
    let sink = callback.map(|callback| Sink {
        callback,
        user_data: user_data as usize,
        max_level,
    });
    match SINK.write() {
        Ok(mut g) => *g = sink,
        Err(p) => *p.into_inner() = sink,
    }
}

/// Sends `message` at `level` to the callback, if one is installed and wants the level.
pub fn log(level: u32, message: &str) {
    let sink = match SINK.read() {
        Ok(g) => *g,
        Err(p) => *p.into_inner(),
    };
    if let Some(s) = sink {
        if level <= s.max_level {
            // SAFETY: the caller promised (th_set_log_callback's contract) that the callback
            // may be called with its user_data from any thread that calls into the library;
            // the message pointer is valid for `len` bytes during the call.
            unsafe {
                (s.callback)(
                    s.user_data as *mut c_void,
                    level,
                    message.as_ptr().cast(),
                    message.len(),
                )
            };
        }
    }
}
