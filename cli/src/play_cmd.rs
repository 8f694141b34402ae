//! `talkinghead play`: live playback on the audio clock (the loop is the library's
//! [`talkinghead::pipeline::live`]). The audio goes to the sound card (cpal) and every frame is
//! rendered for the sample the device is presenting; with no audio device it says so and runs
//! on a virtual clock. Frames go to a sink and the `--send` targets; the A/V offset, the
//! event-to-frame latency and the look-ahead are reported at the end.

use std::path::PathBuf;

use clap::Args;
use talkinghead::audio::Audio;
use talkinghead::pipeline::live::{self, LiveInput, LiveSettings};
use talkinghead::pipeline::refuse_overwrite;
use talkinghead::render::{open_sink, Gpu, RenderSettings, VideoFormat};
use talkinghead::send::Sender;
use talkinghead::{Error, Head, Result};

use crate::model_cmd::load_model;
use crate::params_cmd::{load_mapping, read_labels};
use crate::video_args::{check_fps, VideoArgs};

/// Arguments of `play`.
#[derive(Args)]
pub struct PlayArgs {
    /// Text to speak with eSpeak NG (streamed: frames start before synthesis ends).
    #[arg(required_unless_present = "phonemes", conflicts_with = "phonemes")]
    text: Option<String>,
    /// A label file (.pho, .lab, .TextGrid, .marks, .json) to play with --audio.
    #[arg(long, requires = "audio")]
    phonemes: Option<PathBuf>,
    /// The WAV file the labels belong to (t = 0 at its first sample).
    #[arg(long, requires = "phonemes")]
    audio: Option<PathBuf>,
    /// eSpeak NG voice (language or name).
    #[arg(long, default_value = "sv")]
    voice: String,
    #[command(flatten)]
    video: VideoArgs,
    /// Frames a second (the render loop's tick).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Mapping file (JSON); the embedded default when omitted.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// Model file (.glb); the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Where the rendered frames go: FILE.y4m, FILE.mp4 (no audio) or a directory of PNGs.
    #[arg(long)]
    out: PathBuf,
    /// Added to the presented audio time before rendering, milliseconds: positive makes the
    /// lips lead the sound.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    av_offset_ms: f64,
    /// Path of the eSpeak NG library.
    #[arg(long)]
    espeak_lib: Option<PathBuf>,
    /// Never open the audio device; run on the virtual clock.
    #[arg(long)]
    no_audio: bool,
    /// Deliver the TTS's buffers no faster than real time, as a live (network or dialogue
    /// system) TTS streams them, so that events keep arriving while the head plays.
    #[arg(long)]
    tts_realtime: bool,
    /// Send every frame's weights over UDP as it is rendered: osc://HOST:PORT (VMC protocol)
    /// or jsonl://HOST:PORT (JSON lines); repeatable.
    #[arg(long)]
    send: Vec<String>,
    /// The weights --send sends: arkit, oculus, azure, comma-separated (default arkit).
    #[arg(long, value_delimiter = ',')]
    weights: Vec<String>,
}

/// The `--send` targets, sending the `--weights` standards.
fn open_senders(a: &PlayArgs, model: &talkinghead::Model) -> Result<Vec<Sender>> {
    let wa = crate::weights_args::WeightArgs {
        weights: a.weights.clone(),
        weights_out: None,
    };
    let standards = wa.standards(true)?;
    if a.send.is_empty() && !a.weights.is_empty() {
        return Err(Error::Invalid(
            "--weights: `play` sends them with --send osc://HOST:PORT or jsonl://HOST:PORT".into(),
        ));
    }
    a.send
        .iter()
        .map(|url| Sender::open(url, model, &standards))
        .collect()
}

/// Runs `play`: the head, the input, the renderer and the sink from the arguments, then the
/// library's live loop ([`talkinghead::pipeline::live::play`]).
pub fn run(a: PlayArgs) -> Result<()> {
    check_fps(a.fps)?;
    if !a.av_offset_ms.is_finite() || a.av_offset_ms.abs() > 10_000.0 {
        return Err(Error::Invalid(format!(
            "--av-offset-ms {} must lie in [-10000, 10000]",
            a.av_offset_ms
        )));
    }
    let (width, height) = a.video.size()?;
    a.video.view()?; // checked before any work
    let inputs: Vec<&std::path::Path> = [&a.phonemes, &a.audio, &a.mapping, &a.model]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    refuse_overwrite(&a.out, &inputs)?;
    let model = load_model(a.model.as_ref())?;
    let mapping = load_mapping(a.mapping.as_ref())?;
    // The head: the live timeline, the --layer offsets, the renderer; one frame per tick.
    let mut head = Head::with_mapping(model, mapping)?;
    a.video.add_layers(&mut head)?;
    if let Some(text) = &a.text {
        // A question raises the brows at its end (the behaviour layer's cues).
        let mut cues = talkinghead::behaviour::Cues::new();
        cues.set_question(text.trim_end().ends_with('?'));
        head.set_cues(cues);
    }
    let mut senders = open_senders(&a, head.model())?;

    // The input: a TTS thread streaming chunks, or a label file with its WAV.
    let input = match (&a.text, &a.phonemes, &a.audio) {
        (Some(text), _, _) => {
            LiveInput::espeak(text, &a.voice, a.espeak_lib.as_deref(), a.tts_realtime)?
        }
        (None, Some(labels), Some(wav)) => {
            let timeline = read_labels(labels, None, None, None)?;
            let audio = Audio::read(wav)?;
            LiveInput::timeline(&mut head, &timeline, &audio, &mut |m| {
                eprintln!("talkinghead: note: {}: {m}", labels.display())
            })?
        }
        _ => {
            return Err(Error::Invalid(
                "give TEXT, or --phonemes FILE with --audio WAV".into(),
            ))
        }
    };
    if a.no_audio {
        eprintln!("talkinghead: --no-audio: running on a virtual clock");
    }

    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        frames_in_flight: 1,
        ..a.video.render_settings(&gpu, Default::default())?
    };
    head.attach_renderer_on(&gpu, settings)?;
    let mut sink = open_sink(
        &a.out,
        VideoFormat {
            width,
            height,
            fps: a.fps,
        },
        None,
    )?;
    let live = LiveSettings {
        fps: a.fps,
        av_offset: a.av_offset_ms / 1e3,
        audio_device: !a.no_audio,
    };
    let report = live::play(
        &mut head,
        input,
        &live,
        &mut |head, t, rgba, stride| {
            for s in &mut senders {
                s.send_at(head, t)?;
            }
            sink.write_frame(rgba, stride)
        },
        &mut |m| eprintln!("talkinghead: {m}"),
    )?;
    sink.finish()?;
    eprintln!(
        "played {:.3} s on the {} clock: {} frames to {} ({} ticks dropped)",
        report.duration,
        if report.device.is_some() {
            "audio-device"
        } else {
            "virtual"
        },
        sink.frames_written(),
        a.out.display(),
        report.dropped
    );
    eprintln!("{report}");
    Ok(())
}
