//! Status codes, the calling thread's last error, and the panic boundary every exported body
//! runs in.

use std::any::Any;
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::log::{log, TH_LOG_DEBUG, TH_LOG_ERROR};

/// The result of every fallible call. Values are numbered in blocks and never reused:
/// 0 success; 1–99 general; 100s input/output and parsing; 200s model; 300s rendering;
/// 400s audio; 500s text-to-speech.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum th_status {
    /// Success.
    Ok = 0,
    /// A pointer argument that must not be NULL was NULL.
    NullArgument = 1,
    /// An argument is outside what the call accepts (zero length, NaN, out of range, unknown
    /// enumerator value, a segment out of order, …); the last error message says which.
    InvalidArgument = 2,
    /// The call panicked inside the library; the handle it was given is now poisoned.
    Panic = 3,
    /// The handle was poisoned by an earlier panic: only `_free` may be called on it.
    Poisoned = 4,
    /// An output buffer is too small; where the call has a `needed` output, it says how big.
    BufferTooSmall = 5,
    /// The operation is not supported by this build or this head.
    Unsupported = 6,
    /// A string argument is not valid UTF-8.
    InvalidUtf8 = 7,
    /// The ABI version passed at creation is not this library's (see `th_abi_version`).
    AbiMismatch = 8,
    /// An options struct whose `struct_size` this library does not know.
    StructSize = 9,
    /// A file could not be read or written.
    Io = 100,
    /// A file is malformed (the message names the place).
    Parse = 101,
    /// The model is invalid (its parts do not fit together).
    Model = 200,
    /// A parameter name the model does not have.
    UnknownParameter = 201,
    /// The GPU (or software Vulkan) is missing or failed; a lost device keeps failing.
    Render = 300,
    /// The call needs a renderer and none is attached (`th_head_attach_renderer`).
    NoRenderer = 301,
    /// No usable audio device, or it failed.
    Audio = 400,
    /// The text-to-speech engine (eSpeak NG) is missing or failed; the message says how to
    /// install it.
    Tts = 500,
}

/// Every status, for `th_status_str` and the tests.
pub(crate) const ALL_STATUSES: [th_status; 18] = [
    th_status::Ok,
    th_status::NullArgument,
    th_status::InvalidArgument,
    th_status::Panic,
    th_status::Poisoned,
    th_status::BufferTooSmall,
    th_status::Unsupported,
    th_status::InvalidUtf8,
    th_status::AbiMismatch,
    th_status::StructSize,
    th_status::Io,
    th_status::Parse,
    th_status::Model,
    th_status::UnknownParameter,
    th_status::Render,
    th_status::NoRenderer,
    th_status::Audio,
    th_status::Tts,
];

impl th_status {
    /// The status's name as a NUL-terminated string.
    pub fn name(self) -> &'static std::ffi::CStr {
        match self {
            th_status::Ok => c"TH_STATUS_OK",
            th_status::NullArgument => c"TH_STATUS_NULL_ARGUMENT",
            th_status::InvalidArgument => c"TH_STATUS_INVALID_ARGUMENT",
            th_status::Panic => c"TH_STATUS_PANIC",
            th_status::Poisoned => c"TH_STATUS_POISONED",
            th_status::BufferTooSmall => c"TH_STATUS_BUFFER_TOO_SMALL",
            th_status::Unsupported => c"TH_STATUS_UNSUPPORTED",
            th_status::InvalidUtf8 => c"TH_STATUS_INVALID_UTF8",
            th_status::AbiMismatch => c"TH_STATUS_ABI_MISMATCH",
            th_status::StructSize => c"TH_STATUS_STRUCT_SIZE",
            th_status::Io => c"TH_STATUS_IO",
            th_status::Parse => c"TH_STATUS_PARSE",
            th_status::Model => c"TH_STATUS_MODEL",
            th_status::UnknownParameter => c"TH_STATUS_UNKNOWN_PARAMETER",
            th_status::Render => c"TH_STATUS_RENDER",
            th_status::NoRenderer => c"TH_STATUS_NO_RENDERER",
            th_status::Audio => c"TH_STATUS_AUDIO",
            th_status::Tts => c"TH_STATUS_TTS",
        }
    }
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
