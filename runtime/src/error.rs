//! The crate's error type: every fallible operation names its input and the problem.

use std::path::PathBuf;

/// Errors of the talkinghead runtime.
///
/// Each variant carries enough context (a file, a line, a parameter name) for a user to find and
/// fix the input that caused it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file that could not be read or written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file whose contents are malformed: the message names the place (line, chunk, field).
    #[error("{path}: {message}")]
    Parse {
        /// The file (or a description of the input, such as `<stdin>`).
        path: PathBuf,
        /// What is wrong and where.
        message: String,
    },
    /// An argument outside what the operation accepts.
    #[error("{0}")]
    Invalid(String),
    /// A parameter name that the model does not have.
    #[error("unknown parameter `{name}`; valid parameters: {valid}")]
    UnknownParameter {
        /// The name that was asked for.
        name: String,
        /// The model's parameter names, comma-separated.
        valid: String,
    },
    /// A model whose parts do not fit together (indices out of range, mismatched topology).
    #[error("invalid model: {0}")]
    Model(String),
    /// The GPU (or software Vulkan) could not be used: no adapter, a device error, a lost device.
    /// The message says what failed and, where it helps, what to install.
    #[error("rendering: {0}")]
    Render(String),
    /// The graphics device could not be had or is gone: no adapter, a lost device, or the
    /// device out of memory ([`DeviceFailure`]); the message says what failed.
    #[error("rendering: {message}")]
    Device {
        /// Which failure.
        kind: DeviceFailure,
        /// What failed and, where it helps, what to install.
        message: String,
    },
    /// No usable audio output device, or the device failed while playing.
    #[error("audio: {0}")]
    Audio(String),
    /// The text-to-speech engine could not be loaded or failed; the message says how to
    /// install it where that helps.
    #[error("text-to-speech: {0}")]
    Tts(String),
}

impl Error {
    /// Builds a [`Error::Parse`] for `path` with `message`.
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            message: message.into(),
        }
    }

    /// Builds a [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// What went wrong with the graphics device ([`Error::Device`]), for callers that react
/// differently to each (the C ABI gives each its own status).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceFailure {
    /// No adapter: no GPU driver and no software Vulkan.
    NoAdapter,
    /// The device was lost (driver reset, removal, `destroy`); it keeps failing.
    Lost,
    /// The device ran out of memory.
    OutOfMemory,
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
