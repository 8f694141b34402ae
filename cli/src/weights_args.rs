//! `--weights`, `--weights-out` and `--send`: standard animation weights of the frames (ARKit,
//! Oculus, Azure), to a file or live over UDP (docs/weights.md).

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::weights::track::{weight_track, write_weights};
use talkinghead::weights::Standard;
use talkinghead::{Error, Head, Result};

/// The weight options shared by `say`, `render` and `play`.
#[derive(Args, Default)]
pub struct WeightArgs {
    /// Standard weights of every frame: arkit (52 blendshapes), oculus (15 visemes), azure
    /// (viseme ID); comma-separated for several. Written as columns of --track-out, or to
    /// --weights-out.
    #[arg(long, value_delimiter = ',')]
    pub weights: Vec<String>,
    /// Write the weights (default: arkit) of every frame here: FILE.tsv (columns named after
    /// the channels) or FILE.json.
    #[arg(long)]
    pub weights_out: Option<PathBuf>,
}

impl WeightArgs {
    /// The standards asked for (ARKit when only `--weights-out` or `--send` is given and
    /// `default` holds).
    pub fn standards(&self, default: bool) -> Result<Vec<Standard>> {
        let mut out = Vec::new();
        for w in &self.weights {
            let s = Standard::parse(w).map_err(|e| Error::Invalid(format!("--weights: {e}")))?;
            if !out.contains(&s) {
                out.push(s);
            }
        }
        if out.is_empty() && (default || self.weights_out.is_some()) {
            out.push(Standard::Arkit);
        }
        Ok(out)
    }

    /// Refuses `--weights` with nowhere to write them (`track_out`: whether the command has a
    /// `--track-out` given).
    pub fn check(&self, track_out: bool) -> Result<()> {
        self.standards(false)?;
        if !self.weights.is_empty() && self.weights_out.is_none() && !track_out {
            return Err(Error::Invalid(
                "--weights: give --weights-out FILE (or --track-out on `say`) for them".into(),
            ));
        }
        Ok(())
    }

    /// Writes `--weights-out` when given (frames `i / fps`, `i < frames`).
    pub fn write(&self, head: &Head, frames: u64, fps: f64) -> Result<()> {
        if let Some(path) = &self.weights_out {
            let track = weight_track(head, &self.standards(true)?, frames, fps, false)?;
            write_weights(&track, fps, path)?;
        }
        Ok(())
    }

    /// The output path, for the overwrite checks.
    pub fn out(&self) -> Option<&Path> {
        self.weights_out.as_deref()
    }
}
