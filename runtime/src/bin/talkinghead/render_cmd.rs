//! `talkinghead render`: phoneme labels or a parameter track to frames (PNG sequence, Y4M,
//! raw RGBA or MP4), frame `i` at `t = i / fps`, as long as the audio, labels or track last.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::Evaluator;
use talkinghead::render::{
    dump, frame_count, open_sink, parse_color, Gpu, RenderSettings, Renderer, VideoFormat,
};
use talkinghead::track::{Player, Track};
use talkinghead::{Error, Result};

use crate::model_cmd::load_model;
use crate::params_cmd::{load_mapping, note_fallbacks, LabelArgs};
use crate::progress;
use crate::still_cmd::parse_cut;
use crate::video_args::{check_fps, VideoArgs};

/// Arguments of `render`.
#[derive(Args)]
pub struct RenderArgs {
    /// Label file (.pho, .lab, .TextGrid, .marks, .json), blended with the mapping.
    #[arg(long, required_unless_present = "track", conflicts_with = "track")]
    phonemes: Option<PathBuf>,
    /// Parameter track (.tsv), columns named after the model's parameters.
    #[arg(long)]
    track: Option<PathBuf>,
    #[command(flatten)]
    labels: LabelArgs,
    /// A WAV file: muxed into an MP4, and the video lasts at least as long as it.
    #[arg(long)]
    audio: Option<PathBuf>,
    /// Mapping file (JSON); the embedded default mapping when omitted.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// A model file (.glb); the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    #[command(flatten)]
    video: VideoArgs,
    /// Frames a second.
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Background colour, #rrggbb.
    #[arg(long, default_value = "#eceef2")]
    background: String,
    /// Which half the cut-away view keeps: right or left.
    #[arg(long, default_value = "right")]
    cut: String,
    /// A directory (PNG sequence frame_00001.png …), FILE.y4m, `-` (Y4M on standard output),
    /// FILE.mp4 (through ffmpeg) or FILE.rgba (raw frames).
    #[arg(long)]
    out: PathBuf,
}

/// Duration of a PCM WAV file in seconds, from its checked header (see `WavHeader`).
pub fn wav_duration(path: &Path) -> Result<f64> {
    Ok(talkinghead::audio::wav::WavHeader::read(path)?.duration())
}

/// Runs `render`.
pub fn run(a: RenderArgs) -> Result<()> {
    check_fps(a.fps)?;
    let view = a.video.view()?;
    let (width, height) = a.video.size()?;
    let background = parse_color(&a.background)?;
    let cut = parse_cut(&a.cut)?;
    let model = load_model(a.model.as_ref())?;
    // The source of parameters, and how long it lasts.
    enum Source {
        Labels(Box<Evaluator>),
        Track(Player),
    }
    let (source, mut duration) = match (&a.phonemes, &a.track) {
        (Some(labels), _) => {
            let timeline = a.labels.read(labels)?;
            let mapping = load_mapping(a.mapping.as_ref())?;
            let ev = Evaluator::new(&mapping, &model)?.with_timeline(&timeline);
            note_fallbacks(ev.fallbacks());
            (Source::Labels(Box::new(ev)), timeline.end())
        }
        (None, Some(path)) => {
            let track = Track::read(path)?;
            let d = track.start() + track.len() as f64 / track.rate();
            let player = Player::new(track, &model);
            if player.undriven() == model.parameters.len() {
                return Err(Error::Invalid(format!(
                    "{}: no column is named after a parameter of the model",
                    path.display()
                )));
            }
            (Source::Track(player), d)
        }
        (None, None) => {
            return Err(Error::Invalid(
                "give --phonemes FILE or --track FILE".into(),
            ));
        }
    };
    if let Some(wav) = &a.audio {
        duration = duration.max(wav_duration(wav)?);
    }
    let frames = frame_count(duration, a.fps);
    if frames == 0 {
        return Err(Error::Invalid(
            "the input lasts no time: nothing to render".into(),
        ));
    }
    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        width,
        height,
        samples: a.video.samples(&gpu),
        view,
        camera: a.video.camera(view, cut)?,
        cut,
        background,
        ..Default::default()
    };
    let mut renderer = Renderer::new(&gpu, &model, settings)?;
    let format = VideoFormat {
        width,
        height,
        fps: a.fps,
    };
    let mut sink = open_sink(&a.out, format, a.audio.as_deref())?;
    let bar = progress::bar(frames, "rendering");
    let params = |t: f64, p: &mut [f32]| match &source {
        Source::Labels(ev) => ev.eval(t, p),
        Source::Track(player) => player.sample(t, p),
    };
    let stats = dump(
        &mut renderer,
        &model,
        frames,
        a.fps,
        params,
        sink.as_mut(),
        &mut |_| {
            if let Some(b) = &bar {
                b.inc(1);
            }
        },
    )?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let shown = if a.out == Path::new("-") {
        "standard output".to_string()
    } else {
        a.out.display().to_string()
    };
    eprintln!(
        "wrote {shown} ({} frames at {} fps, {:.1} s; {:.1} frames/s on {})",
        stats.frames,
        a.fps,
        stats.frames as f64 / a.fps,
        stats.frames_per_second(),
        gpu.adapter_name()
    );
    Ok(())
}
