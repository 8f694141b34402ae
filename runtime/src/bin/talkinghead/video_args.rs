//! Options every video command (`say`, `play`, `render`) shares: view, size and samples, and
//! the frame-rate check.

use clap::Args;
use talkinghead::render::{parse_size, Camera, CutSide, Framing, Gpu, View};
use talkinghead::{Error, Result};

/// View, image size and samples per pixel of a video command.
#[derive(Args)]
pub struct VideoArgs {
    /// front, profile, three-quarter, xray or cutaway.
    #[arg(long, default_value = "front")]
    pub view: String,
    /// Image size, WIDTHxHEIGHT (each up to 4096).
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Samples per pixel (1 or 4); by default 4 on a GPU and 1 on a software rasterizer.
    #[arg(long)]
    pub samples: Option<u32>,
    /// What the camera fits into the image: face, head, shoulders or vocal-tract; by default
    /// the face (the vocal tract in the cut-away view).
    #[arg(long)]
    pub framing: Option<String>,
}

impl VideoArgs {
    /// The parsed view.
    pub fn view(&self) -> Result<View> {
        self.view.parse()
    }

    /// The parsed size, (width, height).
    pub fn size(&self) -> Result<(u32, u32)> {
        parse_size(&self.size)
    }

    /// The camera: the view's default with the chosen framing (by default the face, or the
    /// vocal tract in the cut-away view).
    pub fn camera(&self, view: View, cut: CutSide) -> Result<Option<Camera>> {
        let d = Camera::for_view(view, cut);
        let framing = match &self.framing {
            Some(f) => f.parse()?,
            None if view == View::Cutaway => d.framing,
            None => Framing::Face,
        };
        Ok(Some(Camera { framing, ..d }))
    }

    /// Samples per pixel: the user's, or the adapter's default for video.
    pub fn samples(&self, gpu: &Gpu) -> u32 {
        self.samples.unwrap_or_else(|| gpu.default_video_samples())
    }
}

/// Checks a `--fps` value: finite, in [1, 1000] (below 1 fps no video format writes the rate
/// exactly).
pub fn check_fps(fps: f64) -> Result<()> {
    if !(fps.is_finite() && (1.0..=1000.0).contains(&fps)) {
        return Err(Error::Invalid(format!("--fps {fps} must lie in [1, 1000]")));
    }
    Ok(())
}
