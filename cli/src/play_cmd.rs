//! `talkinghead play`: live playback on the audio clock. The audio goes to the sound card
//! (cpal) and every frame is rendered for the sample the device is presenting; with no audio
//! device it says so and runs on a virtual clock. Frames go to a sink; the A/V offset, the
//! event-to-frame latency and the look-ahead are reported at the end.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use clap::Args;
use talkinghead::audio::{Audio, Clock, OffsetReport, Playback, VirtualClock};
use talkinghead::pipeline::refuse_overwrite;
use talkinghead::render::{open_sink, Gpu, RenderSettings, VideoFormat};
use talkinghead::send::Sender;
use talkinghead::tts::{Espeak, EventTiming, Feeder, PhonemeEvent};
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

enum Source {
    Tts(mpsc::Receiver<Result<(Vec<i16>, Vec<PhonemeEvent>)>>),
    Done,
}

enum AnyClock {
    Device(Playback),
    Virtual(Option<VirtualClock>, f64),
}

impl AnyClock {
    fn time(&self) -> f64 {
        match self {
            AnyClock::Device(p) => p.time(),
            AnyClock::Virtual(Some(c), _) => c.time(),
            AnyClock::Virtual(None, off) => *off,
        }
    }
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

/// Runs `play`.
pub fn run(a: PlayArgs) -> Result<()> {
    check_fps(a.fps)?;
    if !a.av_offset_ms.is_finite() || a.av_offset_ms.abs() > 10_000.0 {
        return Err(Error::Invalid(format!(
            "--av-offset-ms {} must lie in [-10000, 10000]",
            a.av_offset_ms
        )));
    }
    let offset = a.av_offset_ms / 1e3;
    let (width, height) = a.video.size()?;
    let view = a.video.view()?;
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
    let mut feeder = Feeder::new(EventTiming::ESPEAK_NG);
    let mut senders = open_senders(&a, head.model())?;
    let lookahead = head.lookahead();

    // The source: a TTS thread streaming chunks, or a label file with its WAV.
    let (rate, mut source, mut pending_audio, mut duration): (u32, Source, Vec<f32>, f64);
    match (&a.text, &a.phonemes, &a.audio) {
        (Some(text), _, _) => {
            let (tx, rx) = mpsc::channel();
            let (rate_tx, rate_rx) = mpsc::channel();
            let (text, voice, lib) = (text.clone(), a.voice.clone(), a.espeak_lib.clone());
            let realtime = a.tts_realtime;
            std::thread::spawn(move || {
                let r = (|| {
                    let mut e = Espeak::lock(lib.as_deref())?;
                    e.set_voice(&voice)?;
                    let rate = f64::from(e.sample_rate());
                    let _ = rate_tx.send(Ok(e.sample_rate()));
                    let t0 = Instant::now();
                    let mut produced = 0usize;
                    e.synthesize_with(&text, &mut |s, ev| {
                        if realtime {
                            // A buffer is released once the audio before it would have played.
                            let due = t0 + Duration::from_secs_f64(produced as f64 / rate);
                            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                                std::thread::sleep(wait);
                            }
                        }
                        produced += s.len();
                        tx.send(Ok((s.to_vec(), ev.to_vec()))).is_ok()
                    })
                })();
                if let Err(err) = r {
                    let m = err.to_string();
                    let _ = rate_tx.send(Err(Error::Tts(m.clone())));
                    let _ = tx.send(Err(Error::Tts(m)));
                }
            });
            rate = rate_rx
                .recv()
                .map_err(|_| Error::Tts("the synthesis thread ended early".into()))??;
            source = Source::Tts(rx);
            pending_audio = Vec::new();
            duration = f64::INFINITY;
        }
        (None, Some(labels), Some(wav)) => {
            let timeline = read_labels(labels, None, None, None)?;
            let audio = Audio::read(wav)?;
            for s in timeline.segments() {
                if let Err(r) = head.push_phoneme(&s.phone, s.start, s.duration()) {
                    eprintln!(
                        "talkinghead: note: {}: segment `{}` skipped: {r}",
                        labels.display(),
                        s.phone
                    );
                }
            }
            head.finish(audio.duration())?;
            rate = audio.rate;
            duration = audio.duration();
            pending_audio = audio.mono();
            source = Source::Done;
        }
        _ => {
            return Err(Error::Invalid(
                "give TEXT, or --phonemes FILE with --audio WAV".into(),
            ))
        }
    }

    let mut clock = if a.no_audio {
        eprintln!("talkinghead: --no-audio: running on a virtual clock");
        AnyClock::Virtual(None, offset)
    } else {
        match Playback::open(rate, offset) {
            Ok(p) => {
                eprintln!("talkinghead: playing on {}", p.device());
                AnyClock::Device(p)
            }
            Err(e) => {
                eprintln!("talkinghead: {e}; running on a virtual clock");
                AnyClock::Virtual(None, offset)
            }
        }
    };

    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        width,
        height,
        samples: a.video.samples(&gpu),
        view,
        camera: a.video.camera(view, Default::default())?,
        frames_in_flight: 1,
        ..Default::default()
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
    let stride = width as usize * 4;
    let mut rgba = vec![0u8; stride * height as usize];

    // Warm up (pipelines, first submissions) so the first timed frame is a typical one.
    let mut render_s = 0.0f64; // running estimate of the time from eval to a finished frame
    for i in 0..3 {
        let w = Instant::now();
        // Times before the utterance: the rest pose (distinct times, so each one renders).
        head.render_at(-10.0 - f64::from(i), &mut rgba, stride)?;
        render_s = w.elapsed().as_secs_f64();
    }

    let mut pushed_frames = 0usize;
    let mut waiting: Vec<(Instant, f64)> = Vec::new(); // (arrival, audio time of the event)
    let mut latencies: Vec<f64> = Vec::new();
    let mut leads: Vec<f64> = Vec::new();
    let mut early = 0usize; // events that arrived before the clock started
    let mut report = OffsetReport::default();
    let mut started = false;
    let mut ticks = 0u64;
    let mut dropped = 0u64;
    let mut tick0 = Instant::now();
    let period = 1.0 / a.fps;
    loop {
        // Take what the TTS has produced.
        if let Source::Tts(rx) = &source {
            loop {
                match rx.try_recv() {
                    Ok(Ok((pcm, events))) => {
                        let now = Instant::now();
                        pending_audio.extend(pcm.iter().map(|&s| f32::from(s) / 32768.0));
                        for e in events {
                            if started {
                                leads.push(e.time + offset - clock.time());
                            }
                            match head.feed(&mut feeder, &e.ipa, e.time) {
                                Ok(_) if started => waiting.push((now, e.time)),
                                Ok(_) => early += 1,
                                Err(r) => {
                                    eprintln!("talkinghead: note: phoneme `{}` skipped: {r}", e.ipa)
                                }
                            }
                        }
                    }
                    Ok(Err(e)) => return Err(e),
                    Err(mpsc::TryRecvError::Empty) => break,
                    Err(mpsc::TryRecvError::Disconnected) => {
                        duration = (pushed_frames + pending_audio.len()) as f64 / f64::from(rate);
                        head.feed_finish(&mut feeder, duration);
                        source = Source::Done;
                        break;
                    }
                }
            }
        }
        if !pending_audio.is_empty() {
            if let AnyClock::Device(p) = &clock {
                p.push(&pending_audio);
            }
            pushed_frames += pending_audio.len();
            pending_audio.clear();
        }
        let buffered = pushed_frames as f64 / f64::from(rate);
        if !started {
            // Start once the timeline has its look-ahead of context (or the source is done).
            if buffered < lookahead + 0.1 && !matches!(source, Source::Done) {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            match &mut clock {
                AnyClock::Device(p) => p.play()?,
                AnyClock::Virtual(c, off) => *c = Some(VirtualClock::start(*off)),
            }
            started = true;
            tick0 = Instant::now();
        }
        let target = tick0 + Duration::from_secs_f64(ticks as f64 * period);
        let now = Instant::now();
        if target > now {
            std::thread::sleep(target - now);
        } else {
            let behind = ((now - target).as_secs_f64() / period).floor() as u64;
            dropped += behind;
            ticks += behind;
        }
        ticks += 1;
        let eval_at = Instant::now();
        // Render for the sample that will be presented when this frame is ready.
        let t = clock.time() + render_s;
        let audio_t = t - offset;
        if matches!(source, Source::Done) && audio_t >= duration {
            break;
        }
        head.advance(t - lookahead.max(0.0) - 1.0)?;
        head.render_at(t, &mut rgba, stride)?;
        for s in &mut senders {
            s.send_at(&mut head, t)?;
        }
        sink.write_frame(&rgba, stride)?;
        let done = Instant::now();
        report.add(t, clock.time());
        let took = (done - eval_at).as_secs_f64();
        render_s = if report.frames <= 1 {
            took
        } else {
            0.8 * render_s + 0.2 * took
        };
        waiting.retain(|(arr, _)| {
            if *arr <= eval_at {
                latencies.push((done - *arr).as_secs_f64());
                false
            } else {
                true
            }
        });
        if let AnyClock::Device(p) = &clock {
            if let Some(e) = p.error() {
                return Err(Error::Audio(format!("{}: {e}", p.device())));
            }
        }
    }
    if let AnyClock::Device(p) = &clock {
        let until = Instant::now() + Duration::from_secs(2);
        while !p.drained() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    sink.finish()?;
    eprintln!(
        "played {:.3} s on the {} clock: {} frames to {} ({} ticks dropped)",
        duration,
        if matches!(clock, AnyClock::Device(_)) {
            "audio-device"
        } else {
            "virtual"
        },
        sink.frames_written(),
        a.out.display(),
        dropped
    );
    eprintln!("{report}");
    if !latencies.is_empty() {
        latencies.sort_by(f64::total_cmp);
        leads.sort_by(f64::total_cmp);
        eprintln!(
            "phoneme event -> first frame rendered with it: median {:.1} ms, largest {:.1} ms over {} events ({} more arrived before playback); \
             those arrived {:.0}..{:.0} ms ahead of their audio being presented; look-ahead the timeline needs: {:.0} ms",
            latencies[latencies.len() / 2] * 1e3,
            latencies[latencies.len() - 1] * 1e3,
            latencies.len(),
            early,
            leads.first().copied().unwrap_or(0.0) * 1e3,
            leads.last().copied().unwrap_or(0.0) * 1e3,
            lookahead * 1e3
        );
    } else if early == 0 {
        eprintln!("look-ahead the timeline needs: {:.0} ms", lookahead * 1e3);
    } else {
        eprintln!(
            "all {early} phoneme events arrived before playback started (the TTS ran ahead; \
             --tts-realtime streams it); look-ahead the timeline needs: {:.0} ms",
            lookahead * 1e3
        );
    }
    Ok(())
}
