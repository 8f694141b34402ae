//! Status codes, the calling thread's last error, and the panic boundary every exported body
//! runs in.

use std::any::Any;
use std::cell::RefCell;
use std::ffi::CStr;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::log::{log, TH_LOG_DEBUG, TH_LOG_ERROR};

/// `s` (which ends in its only NUL) as a C string.
const fn cstr(s: &'static str) -> &'static CStr {
    match CStr::from_bytes_with_nul(s.as_bytes()) {
        Ok(c) => c,
        Err(_) => c"?",
    }
}

/// Declares the status table once: the Rust enum `th_status` (which the header's enum is
/// written from, see [`header_enum`]), `ALL_STATUSES`, and each status's name and message.
macro_rules! statuses {
    ($($variant:ident = $value:literal, $name:literal, $message:literal;)*) => {
        /// The result of every fallible call. Values are numbered in blocks and never reused:
        /// 0 success; 1–99 general; 100s input/output and parsing; 200s model; 300s
        /// rendering; 400s audio; 500s text-to-speech.
        #[repr(u32)]
        #[must_use]
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum th_status {
            $(#[doc = $message] $variant = $value,)*
        }

        /// Every status, in the order of the table.
        pub const ALL_STATUSES: &[th_status] = &[$(th_status::$variant,)*];

        impl th_status {
            /// The status's name (`TH_STATUS_OK`, …) as a NUL-terminated string.
            pub fn name(self) -> &'static CStr {
                match self {
                    $(th_status::$variant => cstr(concat!($name, "\0")),)*
                }
            }

            /// What the status means, one sentence, as a NUL-terminated string.
            pub fn message(self) -> &'static CStr {
                match self {
                    $(th_status::$variant => cstr(concat!($message, "\0")),)*
                }
            }
        }
    };
}

statuses! {
    Ok = 0, "TH_STATUS_OK", "Success.";
    NullArgument = 1, "TH_STATUS_NULL_ARGUMENT", "A pointer argument that must not be NULL was NULL.";
    InvalidArgument = 2, "TH_STATUS_INVALID_ARGUMENT", "An argument is outside what the call accepts (zero length, NaN, out of range, unknown enumerator value, a segment out of order, ...); the last error message says which.";
    Panic = 3, "TH_STATUS_PANIC", "The call panicked inside the library; the handle it was given is now poisoned.";
    Poisoned = 4, "TH_STATUS_POISONED", "The handle was poisoned by an earlier panic: only its _free call may be made on it.";
    BufferTooSmall = 5, "TH_STATUS_BUFFER_TOO_SMALL", "An output buffer is too small; where the call has a `needed` output, it says how big.";
    Unsupported = 6, "TH_STATUS_UNSUPPORTED", "The operation is not supported by this build or this head.";
    InvalidUtf8 = 7, "TH_STATUS_INVALID_UTF8", "A string argument is not valid UTF-8.";
    AbiMismatch = 8, "TH_STATUS_ABI_MISMATCH", "The ABI version passed at creation is not this library's (see th_abi_version).";
    StructSize = 9, "TH_STATUS_STRUCT_SIZE", "An options struct's struct_size is none this library knows (smaller than the first version's, larger than this header's, or between versions); the message lists the sizes accepted.";
    Io = 100, "TH_STATUS_IO", "A file could not be read or written.";
    Parse = 101, "TH_STATUS_PARSE", "A file is malformed (the message names the place).";
    Model = 200, "TH_STATUS_MODEL", "The model is invalid (its parts do not fit together).";
    UnknownParameter = 201, "TH_STATUS_UNKNOWN_PARAMETER", "A parameter name the model does not have.";
    Render = 300, "TH_STATUS_RENDER", "The GPU (or software Vulkan) failed: a validation or internal device error, or a readback that failed.";
    NoRenderer = 301, "TH_STATUS_NO_RENDERER", "The call needs a renderer and none is attached (th_head_attach_renderer).";
    NoAdapter = 302, "TH_STATUS_NO_ADAPTER", "No graphics adapter was found: no GPU driver and no software Vulkan (the message says what to install).";
    DeviceLost = 303, "TH_STATUS_DEVICE_LOST", "The GPU device was lost (driver reset, removal); the renderer keeps failing: detach it and attach a new one.";
    DeviceOutOfMemory = 304, "TH_STATUS_DEVICE_OUT_OF_MEMORY", "The GPU device ran out of memory (try a smaller image, fewer samples or fewer frames in flight).";
    Audio = 400, "TH_STATUS_AUDIO", "No usable audio device, or it failed.";
    Tts = 500, "TH_STATUS_TTS", "The text-to-speech engine (eSpeak NG) is missing or failed; the message says how to install it.";
}

/// `text` of the status numbered `value`, or `unknown` for a number that is none, as the
/// pointer `th_status_str` and `th_status_string` return.
pub fn describe(
    value: u32,
    text: fn(th_status) -> &'static CStr,
    unknown: &'static CStr,
) -> *const std::ffi::c_char {
    ALL_STATUSES
        .iter()
        .find(|s| **s as u32 == value)
        .map_or(unknown, |s| text(*s))
        .as_ptr()
}

/// The header's `th_status` enum, written from the table above (the header generator puts it
/// before the declarations). In C before C23 `th_status` is a `uint32_t`; in C++ and C23 the
/// enum itself, with `uint32_t` as its type.
pub fn header_enum() -> String {
    let mut s = String::from(
        "// The result of every fallible call. Values are numbered in blocks and never reused:\n\
         // 0 success; 1-99 general; 100s input/output and parsing; 200s model; 300s rendering;\n\
         // 400s audio; 500s text-to-speech. th_status_str gives the name, th_status_string the\n\
         // meaning.\n\
         enum th_status\n\
         #if defined(__cplusplus) || __STDC_VERSION__ >= 202311L\n  : uint32_t\n\
         #endif\n {\n",
    );
    for st in ALL_STATUSES {
        let mut line = String::from("  //");
        for word in st.message().to_string_lossy().split(' ') {
            if line.len() + 1 + word.len() > 95 {
                s.push_str(&line);
                s.push('\n');
                line = String::from("  //");
            }
            line.push(' ');
            line.push_str(word);
        }
        s.push_str(&format!(
            "{line}\n  {} = {},\n",
            st.name().to_string_lossy(),
            *st as u32
        ));
    }
    s.push_str(
        "};\n#ifndef __cplusplus\n#if __STDC_VERSION__ >= 202311L\n\
         typedef enum th_status th_status;\n#else\ntypedef uint32_t th_status;\n\
         #endif\n#endif\n",
    );
    s
}

/// A failed call: its status and the message the calling thread's last error gets.
#[derive(Debug)]
pub struct Failure {
    /// The status returned.
    pub status: th_status,
    /// What went wrong, naming the argument or input.
    pub message: String,
}

impl Failure {
    /// A failure with `status` and `message`.
    pub fn new(status: th_status, message: impl Into<String>) -> Failure {
        Failure {
            status,
            message: message.into(),
        }
    }

    /// A NULL-argument failure naming the argument.
    pub fn null(what: &str) -> Failure {
        Failure::new(th_status::NullArgument, format!("`{what}` is NULL"))
    }

    /// An invalid-argument failure.
    pub fn invalid(message: impl Into<String>) -> Failure {
        Failure::new(th_status::InvalidArgument, message)
    }
}

impl From<talkinghead::Error> for Failure {
    fn from(e: talkinghead::Error) -> Failure {
        use talkinghead::Error as E;
        let status = match &e {
            E::Io { .. } => th_status::Io,
            E::Parse { .. } => th_status::Parse,
            E::Invalid(_) => th_status::InvalidArgument,
            E::UnknownParameter { .. } => th_status::UnknownParameter,
            E::Model(_) => th_status::Model,
            E::Render(_) => th_status::Render,
            E::Device { kind, .. } => match kind {
                talkinghead::DeviceFailure::NoAdapter => th_status::NoAdapter,
                talkinghead::DeviceFailure::Lost => th_status::DeviceLost,
                talkinghead::DeviceFailure::OutOfMemory => th_status::DeviceOutOfMemory,
            },
            E::Audio(_) => th_status::Audio,
            E::Tts(_) => th_status::Tts,
        };
        Failure::new(status, e.to_string())
    }
}

/// The result of an exported body.
pub type FfiResult<T = ()> = Result<T, Failure>;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Sets the calling thread's last error message.
pub fn set_last_error(message: &str) {
    LAST_ERROR.with(|e| {
        let mut e = e.borrow_mut();
        e.clear();
        e.push_str(message);
    });
}

/// The calling thread's last error message.
pub fn last_error() -> String {
    LAST_ERROR.with(|e| e.borrow().clone())
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

fn fail(f: Failure) -> th_status {
    set_last_error(&f.message);
    log(
        TH_LOG_DEBUG,
        &format!("{}: {}", f.status.name().to_string_lossy(), f.message),
    );
    f.status
}

/// Runs `body` inside the panic boundary: success clears the last error; a returned failure
/// becomes its status and the last error; a panic becomes [`th_status::Panic`], keeps its
/// message and sets `poison`. A set `poison` refuses the call with [`th_status::Poisoned`].
pub fn run(poison: Option<&AtomicBool>, body: impl FnOnce() -> FfiResult) -> th_status {
    if poison.is_some_and(|p| p.load(Ordering::Acquire)) {
        return fail(Failure::new(
            th_status::Poisoned,
            "the handle was poisoned by an earlier panic; free it and make a new one",
        ));
    }
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => {
            set_last_error("");
            th_status::Ok
        }
        Ok(Err(f)) => fail(f),
        Err(payload) => {
            if let Some(p) = poison {
                p.store(true, Ordering::Release);
            }
            let message = format!("panic inside talkinghead: {}", panic_message(&*payload));
            log(TH_LOG_ERROR, &message);
            set_last_error(&message);
            th_status::Panic
        }
    }
}

/// Runs an infallible `body` (one that returns a value) inside the panic boundary; a panic
/// returns `fallback` and records its message.
pub fn run_value<T>(fallback: T, body: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(v) => v,
        Err(payload) => {
            let message = format!("panic inside talkinghead: {}", panic_message(&*payload));
            log(TH_LOG_ERROR, &message);
            set_last_error(&message);
            fallback
        }
    }
}

/// The panic boundary of an exported body: `boundary!({ ... })` for calls without a handle,
/// `boundary!(poison_flag, { ... })` for calls on one, `boundary!(value fallback, { ... })`
/// for infallible calls that return a value. The body evaluates to [`FfiResult`] (or the
/// value).
#[macro_export]
macro_rules! boundary {
    (value $fallback:expr, $body:block) => {
        $crate::status::run_value($fallback, || $body)
    };
    ($poison:expr, $body:block) => {
        $crate::status::run(Some($poison), || $body)
    };
    ($body:block) => {
        $crate::status::run(None, || $body)
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_returns_a_status_keeps_its_message_and_poisons() {
        let flag = AtomicBool::new(false);
        let s = run(Some(&flag), || panic!("boom {}", 7));
        assert_eq!(s, th_status::Panic);
        assert!(last_error().contains("boom 7"), "{}", last_error());
        assert!(flag.load(Ordering::Acquire));
        assert_eq!(run(Some(&flag), || Ok(())), th_status::Poisoned);
        assert_eq!(run_value(5, || panic!("x")), 5);
    }

    #[test]
    fn failures_set_the_last_error_of_this_thread_only() {
        let s = run(None, || Err(Failure::invalid("bad thing")));
        assert_eq!(s, th_status::InvalidArgument);
        assert_eq!(last_error(), "bad thing");
        assert_eq!(run(None, || Ok(())), th_status::Ok);
        assert_eq!(last_error(), "", "a success clears the last error");
        let _ = run(None, || Err(Failure::invalid("bad thing")));
        let other = std::thread::spawn(last_error).join().unwrap();
        assert_eq!(other, "");
    }

    #[test]
    fn status_names_are_unique() {
        let mut names: Vec<_> = ALL_STATUSES.iter().map(|s| s.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), ALL_STATUSES.len());
    }
}
