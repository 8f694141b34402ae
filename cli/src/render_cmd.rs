//! `talkinghead render`: phoneme labels or a parameter track to frames (PNG sequence, Y4M,
//! raw RGBA or MP4), frame `i` at `t = i / fps`, as long as the audio, labels or track last.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::coart::Evaluator;
use talkinghead::pipeline::refuse_overwrite;
use talkinghead::render::sink::open_sink_with_alpha;
use talkinghead::render::{parse_background, Gpu, RenderSettings, VideoFormat};
use talkinghead::track::{Player, Track};
use talkinghead::{Error, Head, Result, Source};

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
    /// Background colour, #rrggbb, or `transparent` (alpha 0; for FILE.webm, PNG frames or
    /// FILE.rgba, the outputs that keep alpha).
    #[arg(long, default_value = "#eceef2")]
    background: String,
    /// Which half the cut-away view keeps: right or left.
    #[arg(long, default_value = "right")]
    cut: String,
    /// Also write the phones read from `--phonemes` (and the words of word timestamps) as a
    /// Praat TextGrid (long text format, tiers `words` and `phones`).
    #[arg(long, requires = "phonemes")]
    textgrid_out: Option<PathBuf>,
    /// A directory (PNG sequence frame_00001.png …), FILE.y4m, `-` (Y4M on standard output),
    /// FILE.mp4/.mov/.mkv/.webm/.avi/.gif (through ffmpeg) or FILE.rgba (raw frames). Written
    /// under a temporary name and renamed into place when complete. FILE.glb: the head with
    /// the animation (no rendering), and the --audio copied to FILE.wav.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    weights: crate::weights_args::WeightArgs,
}

/// Duration of a WAV file in seconds (the library's one reader).
pub fn wav_duration(path: &Path) -> Result<f64> {
    talkinghead::pipeline::wav_duration(path)
}

/// Runs `render`.
pub fn run(a: RenderArgs) -> Result<()> {
    check_fps(a.fps)?;
    a.weights.check(false)?;
    a.video.view()?; // checked before any work
    let (width, height) = a.video.size()?;
    let background = parse_background(&a.background)?;
    let cut = parse_cut(&a.cut)?;
    let inputs: Vec<&Path> = [&a.phonemes, &a.track, &a.audio, &a.mapping, &a.model]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    refuse_overwrite(&a.out, &inputs)?;
    if let Some(w) = a.weights.out() {
        refuse_overwrite(w, &inputs)?;
    }
    if let Some(t) = &a.textgrid_out {
        refuse_overwrite(t, &inputs)?;
    }
    let model = load_model(a.model.as_ref())?;
    let mut head = Head::new(model)?;
    // What the labels say was spoken (words, phones), for --textgrid-out.
    let mut spoken = None;
    // The source of parameters: the labels through the batch evaluator, or the track.
    match (&a.phonemes, &a.track) {
        (Some(labels), _) => {
            let read = a.labels.read_with_words(labels)?;
            let timeline = read.timeline;
            spoken = Some((read.words, timeline.clone()));
            let mapping = load_mapping(a.mapping.as_ref())?;
            let ev = Evaluator::new(&mapping, head.model())?.with_timeline(&timeline);
            note_fallbacks(ev.fallbacks());
            head.set_custom_source(Box::new(ev));
            let segs = timeline.segments().iter();
            head.set_cues(talkinghead::behaviour::Cues::from_segments(
                segs.map(|s| (s.phone.as_str(), s.start, s.end)),
                timeline.end(),
                false,
            ));
        }
        (None, Some(path)) => {
            let track = Track::read(path)?;
            let player = Player::new(track.clone(), head.model());
            if player.undriven() == head.parameter_count() {
                return Err(Error::Invalid(format!(
                    "{}: no column is named after a parameter of the model",
                    path.display()
                )));
            }
            head.set_track(track);
            head.set_source(Source::Track)?;
        }
        (None, None) => {
            return Err(Error::Invalid(
                "give --phonemes FILE or --track FILE".into(),
            ));
        }
    };
    a.video.add_layers(&mut head)?;
    let audio_end = a.audio.as_deref().map(wav_duration).transpose()?;
    let frames = head.frame_count(a.fps, None, audio_end)?;
    if let (Some(t), Some((words, timeline))) = (&a.textgrid_out, &spoken) {
        let end = audio_end.unwrap_or(0.0);
        talkinghead::phoneme::textgrid::write_file(t, words, timeline, end)?;
    }
    a.weights.write(&head, frames, a.fps)?;
    if crate::anim_out::is_glb(&a.out) {
        let duration = talkinghead::pipeline::duration(None, head.end(), audio_end)?;
        let audio = a
            .audio
            .as_deref()
            .map(talkinghead::audio::Audio::read)
            .transpose()?;
        let wav = a.out.with_extension("wav");
        if a.audio.as_deref() == Some(wav.as_path()) {
            return Err(Error::Invalid(format!(
                "--out {}: its WAV would replace the input --audio {}",
                a.out.display(),
                wav.display()
            )));
        }
        return crate::anim_out::write(
            &head,
            frames,
            a.fps,
            duration,
            &a.out,
            audio.as_ref().map(|w| (w, wav.as_path())),
        );
    }
    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        background: background.rgb(),
        transparent: background.is_transparent(),
        ..a.video.render_settings(&gpu, cut)?
    };
    head.attach_renderer_on(&gpu, settings)?;
    let format = VideoFormat {
        width,
        height,
        fps: a.fps,
    };
    let alpha = background.is_transparent();
    let mut sink = open_sink_with_alpha(&a.out, format, a.audio.as_deref(), alpha)?;
    let bar = progress::bar(frames, "rendering");
    let stats = head.dump_to(frames, a.fps, sink.as_mut(), &mut |_| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    })?;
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
