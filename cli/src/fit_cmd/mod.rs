//! `talkinghead simulate`, `resynth` and `correlate`: the paper's pipeline (sections 4–5), one
//! file per command; the session folder they share is `talkinghead::fit::session_dir`.

mod correlate;
mod resynth;
mod simulate;

use std::path::Path;

use talkinghead::{Error, Result};

pub use correlate::{correlate_cmd, CorrelateArgs};
pub use resynth::{resynth_cmd, ResynthArgs};
pub use simulate::{simulate_cmd, SimulateArgs};

fn io(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Checks that every option `(name, value)` is a finite, non-negative number.
fn non_negative(options: &[(&str, f64)]) -> Result<()> {
    match options.iter().find(|(_, v)| !v.is_finite() || *v < 0.0) {
        Some((name, v)) => Err(Error::Invalid(format!(
            "{name} must be a non-negative number, not {v}"
        ))),
        None => Ok(()),
    }
}
