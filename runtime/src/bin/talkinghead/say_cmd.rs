//! `talkinghead say`: text → eSpeak NG → coarticulated articulation → video with its audio.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::audio::WavFormat;
use talkinghead::measures::{MeasureSet, MEASURE_NAMES};
use talkinghead::render::{
    dump, frame_count, open_sink, Gpu, RenderSettings, Renderer, VideoFormat,
};
use talkinghead::track::Track;
use talkinghead::tts::{speak, Espeak, EventTiming, Utterance};
use talkinghead::{Error, Model, Result};

use crate::model_cmd::load_model;
use crate::params_cmd::load_mapping;
use crate::progress;
use crate::stdout::outln;
use crate::video_args::{check_fps, VideoArgs};

/// Arguments of `say`.
#[derive(Args)]
pub struct SayArgs {
    /// The text to speak (UTF-8); not needed with `--voice list`.
    text: Option<String>,
    /// eSpeak NG voice: a language (`sv`, `en`, `en-us`) or a voice name; `--voice list`
    /// lists the installed voices.
    #[arg(long, default_value = "sv")]
    voice: String,
    #[command(flatten)]
    video: VideoArgs,
    /// Frames a second.
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Mapping file (JSON); the embedded default mapping when omitted.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// Model file (.glb); the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output: FILE.mp4 (H.264 + AAC through ffmpeg), FILE.y4m, or a directory of PNG frames.
    /// The WAV is written beside it (FILE.wav, or DIR/audio.wav). Not needed with `--voice list`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the parameters and the articulatory measures (mm) of every frame (TSV).
    #[arg(long)]
    track_out: Option<PathBuf>,
    /// Path of the eSpeak NG library (default: libespeak-ng.so.1 from the system).
    #[arg(long)]
    espeak_lib: Option<PathBuf>,
    /// Use eSpeak NG's event times as they are (no closure correction for /p t k/).
    #[arg(long)]
    raw_event_timing: bool,
}

/// Where the WAV goes for an output path.
pub fn wav_path(out: &Path) -> PathBuf {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("mp4") | Some("y4m") | Some("rgba") | Some("raw") | Some("png") => {
            out.with_extension("wav")
        }
        _ => out.join("audio.wav"),
    }
}

/// Checks a frame rate given on the command line.
/// Prints the installed voices when `voice` is `list`; returns whether it did.
pub fn list_voices(engine: &Espeak, voice: &str) -> bool {
    if voice.trim() != "list" {
        return false;
    }
    outln!(
        "eSpeak NG {} voices (language, name, file):",
        engine.version()
    );
    for v in engine.voices() {
        outln!("{}\t{}\t{}", v.languages.join(","), v.name, v.identifier);
    }
    true
}

/// Runs `say`.
pub fn run(mut a: SayArgs) -> Result<()> {
    if a.voice.trim() == "list" {
        let engine = Espeak::lock(a.espeak_lib.as_deref())?;
        list_voices(&engine, &a.voice);
        return Ok(());
    }
    let (Some(text), Some(out)) = (a.text.take(), a.out.take()) else {
        clap::Error::raw(
            clap::error::ErrorKind::MissingRequiredArgument,
            "`talkinghead say` needs TEXT and --out FILE (or --voice list)\n",
        )
        .exit()
    };
    check_fps(a.fps)?;
    let (width, height) = a.video.size()?;
    let view = a.video.view()?;
    let mut engine = Espeak::lock(a.espeak_lib.as_deref())?;
    engine.set_voice(&a.voice)?;
    let model = load_model(a.model.as_ref())?;
    let mapping = load_mapping(a.mapping.as_ref())?;
    let timing = if a.raw_event_timing {
        EventTiming::NONE
    } else {
        EventTiming::ESPEAK_NG
    };
    let utt = speak(&mut engine, &text, &mapping, &model, timing)?;
    drop(engine);
    crate::params_cmd::note_fallbacks(utt.stream.fallbacks());
    let duration = utt.audio.duration();
    if duration <= 0.0 {
        return Err(Error::Tts(format!(
            "eSpeak NG produced no audio for `{}`",
            text
        )));
    }
    let is_dir = !matches!(
        out.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("mp4") | Some("y4m") | Some("rgba") | Some("raw") | Some("png")
    );
    if is_dir {
        std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    }
    let wav = wav_path(&out);
    utt.audio.write(&wav, WavFormat::Int16)?;
    let frames = frame_count(duration, a.fps);
    if let Some(t) = &a.track_out {
        write_track(&utt, &model, frames, a.fps, t)?;
    }
    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        width,
        height,
        samples: a.video.samples(&gpu),
        view,
        camera: a.video.camera(view, Default::default())?,
        ..Default::default()
    };
    let mut renderer = Renderer::new(&gpu, &model, settings)?;
    let format = VideoFormat {
        width,
        height,
        fps: a.fps,
    };
    let mut sink = open_sink(&out, format, Some(&wav))?;
    let bar = progress::bar(frames, "rendering");
    let stream = &utt.stream;
    let stats = dump(
        &mut renderer,
        &model,
        frames,
        a.fps,
        |t, v| stream.eval(t, v),
        sink.as_mut(),
        &mut |done| {
            if let Some(b) = &bar {
                b.set_position(done);
            }
        },
    )?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    eprintln!(
        "wrote {} ({} frames at {} fps for {:.3} s of audio, {} phonemes; {:.1} frames/s, {:.2}x real time) and {}",
        out.display(),
        stats.frames,
        a.fps,
        duration,
        utt.events.len(),
        stats.frames_per_second(),
        duration / stats.seconds.max(1e-9),
        wav.display()
    );
    Ok(())
}

/// Writes the parameters and measures of every frame.
fn write_track(utt: &Utterance, model: &Model, frames: u64, fps: f64, path: &Path) -> Result<()> {
    let mut names: Vec<String> = model
        .parameter_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let np = names.len();
    names.extend(MEASURE_NAMES.iter().map(|s| s.to_string()));
    let mut track = Track::new(names, fps, 0.0)?;
    let set = MeasureSet::new(model);
    let mut pose = model.rest_pose();
    let neutral = model.neutral_values();
    let mut frame = vec![0.0f32; np + MEASURE_NAMES.len()];
    for i in 0..frames {
        let t = i as f64 / fps;
        frame[..np].copy_from_slice(&neutral);
        utt.stream.eval(t, &mut frame[..np]);
        model.deform(&frame[..np], &mut pose);
        frame[np..].copy_from_slice(&set.measure(&pose).values());
        track.push_frame(&frame)?;
    }
    track.write(path)
}
