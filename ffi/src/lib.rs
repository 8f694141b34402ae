//! C ABI of the talkinghead runtime (`libtalkinghead`), over [`talkinghead::Head`].
//!
//! Conventions: every fallible call returns a `th_status` (0 is success) and, on failure,
//! sets the calling thread's last error (`th_last_error_message`); a successful call clears it.
//! Size queries follow one rule: a NULL buffer with capacity 0 asks for the size needed (the
//! call succeeds and writes it); a buffer too small is `TH_STATUS_BUFFER_TOO_SMALL`. Outputs are written only on
//! success. Strings are `(pointer, length)` pairs of UTF-8 bytes, not NUL-terminated. Options
//! structs start with `struct_size`; initialise them with their `TH_..._INIT` macro or
//! `th_..._default()`. Times are seconds, positions millimetres in the head frame (x the
//! subject's left, y up, z forward).
//!
//! Threading: a `th_head` is used by one thread at a time (calls on one head must not
//! overlap); different heads are independent and may be used from different threads at once.
//! The functions that take no handle may be called from any thread at any time. The log
//! callback runs on the thread whose call logs.
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]
#![allow(non_camel_case_types)]

pub mod args;
pub mod audio;
pub mod behaviour;
pub mod compat;
pub mod handle;
pub mod head;
pub mod layer;
pub mod log;
pub mod mesh;
pub mod render;
pub mod status;
pub mod weights;

use std::ffi::{c_char, c_void};

pub use status::th_status;

/// The ABI version of this header; pass it to `th_head_new`. It changes whenever a function's
/// signature or a struct's layout changes incompatibly.
pub const TH_ABI_VERSION: u32 = 1;
/// Major version of the library (the header's and what `th_version` reports).
pub const TH_VERSION_MAJOR: u32 = 0;
/// Minor version of the library.
pub const TH_VERSION_MINOR: u32 = 1;
/// Patch version of the library.
pub const TH_VERSION_PATCH: u32 = 0;

/// The library's version, `"MAJOR.MINOR.PATCH"`, a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn th_version() -> *const c_char {
    boundary!(value c"?".as_ptr(), {
        static V: &std::ffi::CStr = match std::ffi::CStr::from_bytes_with_nul(
            concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes(),
        ) {
            Ok(v) => v,
            Err(_) => c"?",
        };
        V.as_ptr()
    })
}

/// The library's ABI version (compare with `TH_ABI_VERSION`).
#[no_mangle]
pub extern "C" fn th_abi_version() -> u32 {
    boundary!(value TH_ABI_VERSION, { TH_ABI_VERSION })
}

/// The name of a status (`"TH_STATUS_OK"`, …), a static NUL-terminated string;
/// `"TH_STATUS_UNKNOWN"` for a value that is none.
#[no_mangle]
pub extern "C" fn th_status_str(status: u32) -> *const c_char {
    status::describe(status, th_status::name, c"TH_STATUS_UNKNOWN")
}

/// What `status` means, one sentence (`"Success."`, …), a static NUL-terminated string; for a
/// value that is no status, a sentence saying so.
#[no_mangle]
pub extern "C" fn th_status_string(status: u32) -> *const c_char {
    status::describe(status, th_status::message, c"Not a talkinghead status.")
}

/// Copies the calling thread's last error message (empty if none, and after any successful
/// call) and a NUL into `buf[0..cap]`. `*needed` (may be NULL) gets the size required, NUL
/// included; `buf` NULL with `cap` 0 asks for it (and succeeds). Returns
/// `TH_STATUS_BUFFER_TOO_SMALL` (buffer untouched) when `cap` is less. This call does not
/// change the last error.
///
/// # Safety
/// `buf` must be NULL or valid for `cap` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_last_error_message(
    buf: *mut c_char,
    cap: usize,
    needed: Option<&mut usize>,
) -> th_status {
    let message = status::last_error();
    let s = boundary!({
        // SAFETY: the caller's contract.
        unsafe { args::copy_string(&message, buf, cap, needed, "buf") }
    });
    // Reporting must not replace the message being reported.
    status::set_last_error(&message);
    s
}

/// Installs the log callback for the whole process (NULL removes it); messages up to
/// `max_level` (`TH_LOG_ERROR` … `TH_LOG_DEBUG`) are passed. `user_data` is handed back to
/// every call; the callback runs on the thread whose library call logs (so it must be
/// thread-safe if heads are used from several threads). Do not call this from the callback.
#[no_mangle]
pub extern "C" fn th_set_log_callback(
    callback: log::th_log_callback,
    user_data: *mut c_void,
    max_level: u32,
) -> th_status {
    boundary!({
        if max_level > log::TH_LOG_DEBUG {
            return Err(status::Failure::invalid(format!(
                "`max_level` {max_level} is not a level (1 to 4)"
            )));
        }
        log::set(callback, user_data, max_level);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn version_macros_match_the_package_version() {
        let v = format!(
            "{}.{}.{}",
            super::TH_VERSION_MAJOR,
            super::TH_VERSION_MINOR,
            super::TH_VERSION_PATCH
        );
        assert_eq!(v, env!("CARGO_PKG_VERSION"));
    }
}
