//! Standard output that never panics: `println!` panics when stdout is closed or full
//! (`talkinghead model info >/dev/full`, `... | head -1`). Every line the tool prints goes
//! through [`write`] (the `out!` / `outln!` macros) instead: a closed pipe stops the output
//! quietly (the command still finishes its work and exits 0), any other write error stops the
//! output and [`finish`] reports it, naming stdout, so that the process exits 1.

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// Set once a write failed: nothing more is written.
static STOPPED: AtomicBool = AtomicBool::new(false);
/// The first write error other than a closed pipe.
static FAILED: Mutex<Option<io::Error>> = Mutex::new(None);

/// Writes `args` to stdout; see the module documentation for errors.
pub fn write(args: fmt::Arguments<'_>) {
    if STOPPED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = io::stdout().lock();
    if let Err(e) = out.write_fmt(args) {
        fail(e);
    }
}

fn fail(e: io::Error) {
    STOPPED.store(true, Ordering::Relaxed);
    if e.kind() != io::ErrorKind::BrokenPipe {
        if let Ok(mut f) = FAILED.lock() {
            f.get_or_insert(e);
        }
    }
}

/// Flushes stdout; returns the first write error other than a closed pipe, as a message
/// naming stdout.
pub fn finish() -> Result<(), String> {
    if !STOPPED.load(Ordering::Relaxed) {
        if let Err(e) = io::stdout().lock().flush() {
            fail(e);
        }
    }
    match FAILED.lock().ok().and_then(|mut f| f.take()) {
        Some(e) => Err(format!("writing to stdout: {e}")),
        None => Ok(()),
    }
}

/// `print!` that never panics (see [`write`]).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!($($arg)*))
    };
}

/// `println!` that never panics (see [`write`]).
macro_rules! outln {
    () => {
        $crate::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub(crate) use {out, outln};
