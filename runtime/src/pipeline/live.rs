//! Live playback on the audio clock: the sound goes to the sound card ([`Playback`]) and every
//! frame is rendered for the sample the device will be presenting when the frame is ready;
//! with no audio device (or when asked) it runs on a [`VirtualClock`].
//!
//! [`play`] runs the loop: it takes what a streaming TTS has produced (PCM and phoneme events)
//! or a whole utterance the head already holds, starts the clock once the timeline has its
//! look-ahead of context, ticks at the frame rate (a tick that is late is dropped, never
//! rendered late), renders the head at `clock + render time` and hands each frame to a
//! callback (a sink, a sender, a window). It returns a [`LiveReport`]: the A/V offset, the
//! event-to-frame latency and the look-ahead.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::audio::{Audio, Clock, OffsetReport, Playback, VirtualClock};
use crate::error::{Error, Result};
use crate::head::Head;
use crate::phoneme::Timeline;
use crate::tts::{Espeak, EventTiming, Feeder, PhonemeEvent};

/// One chunk of a streaming TTS: 16-bit PCM and the phoneme events it carries.
pub type Chunk = (Vec<i16>, Vec<PhonemeEvent>);

/// What [`play`] hands each frame to: `(head, t, rgba, stride)`, the head just rendered at `t`
/// seconds and its RGBA8 rows `stride` bytes apart.
pub type FrameFn<'a> = dyn FnMut(&mut Head, f64, &[u8], usize) -> Result<()> + 'a;

/// What [`play`] plays.
pub enum LiveInput {
    /// A streaming TTS: chunks arrive on `chunks` (the channel closes at the end), PCM at
    /// `rate` Hz, events timed by `timing`.
    Stream {
        /// Sample rate of the PCM, Hz.
        rate: u32,
        /// The chunks, in order; an error ends playback with it.
        chunks: mpsc::Receiver<Result<Chunk>>,
        /// How the TTS's event times relate to its audio.
        timing: EventTiming,
    },
    /// An utterance the head already holds (finished): its mono sound at `rate` Hz.
    Ready {
        /// Sample rate, Hz.
        rate: u32,
        /// Mono samples in -1..1.
        audio: Vec<f32>,
    },
}

impl LiveInput {
    /// Speaks `text` with eSpeak NG (`voice`, the library at `lib` or the system's) on a
    /// thread of its own, streaming its chunks as they are synthesised; with `realtime`, a
    /// chunk is released no earlier than the audio before it would have played (as a network
    /// or dialogue-system TTS streams them). Returns once the voice is set.
    pub fn espeak(
        text: &str,
        voice: &str,
        lib: Option<&std::path::Path>,
        realtime: bool,
    ) -> Result<LiveInput> {
        let (tx, rx) = mpsc::channel();
        let (rate_tx, rate_rx) = mpsc::channel();
        let (text, voice, lib) = (text.to_string(), voice.to_string(), lib.map(Into::into));
        std::thread::spawn(move || {
            let r = (|| {
                let lib: Option<std::path::PathBuf> = lib;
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
        let rate = rate_rx
            .recv()
            .map_err(|_| Error::Tts("the synthesis thread ended early".into()))??;
        Ok(LiveInput::Stream {
            rate,
            chunks: rx,
            timing: EventTiming::ESPEAK_NG,
        })
    }

    /// Pushes `timeline`'s segments into `head` (a segment the mapping rejects is skipped,
    /// with a line to `note`), finishes the utterance at the end of `audio`, and plays
    /// `audio` with it.
    pub fn timeline(
        head: &mut Head,
        timeline: &Timeline,
        audio: &Audio,
        note: &mut dyn FnMut(&str),
    ) -> Result<LiveInput> {
        for s in timeline.segments() {
            if let Err(r) = head.push_phoneme(&s.phone, s.start, s.duration()) {
                note(&format!("segment `{}` skipped: {r}", s.phone));
            }
        }
        head.finish(audio.duration())?;
        Ok(LiveInput::Ready {
            rate: audio.rate,
            audio: audio.mono(),
        })
    }
}

/// How [`play`] plays.
#[derive(Debug, Clone, Copy)]
pub struct LiveSettings {
    /// Frames a second (the loop's tick).
    pub fps: f64,
    /// Added to the presented audio time before rendering, seconds: positive makes the lips
    /// lead the sound.
    pub av_offset: f64,
    /// Whether to open the audio device (when it cannot be opened, the virtual clock runs).
    pub audio_device: bool,
}

/// What a [`play`] measured.
#[derive(Debug, Clone)]
pub struct LiveReport {
    /// The utterance's duration, seconds.
    pub duration: f64,
    /// The audio device played on (`None`: the virtual clock).
    pub device: Option<String>,
    /// Ticks dropped because a frame was late.
    pub dropped: u64,
    /// Frame time against presented audio time.
    pub offset: OffsetReport,
    /// Per phoneme event that arrived during playback, seconds from its arrival to the end
    /// of the first frame rendered with it (sorted).
    pub latencies: Vec<f64>,
    /// Per such event, how far ahead of its audio being presented it arrived, seconds
    /// (sorted).
    pub leads: Vec<f64>,
    /// Events that arrived before playback started.
    pub early: usize,
    /// The look-ahead the timeline needs, seconds.
    pub lookahead: f64,
}

impl std::fmt::Display for LiveReport {
    /// The A/V offset line and the latency line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.offset)?;
        let ms = self.lookahead * 1e3;
        let (lat, leads) = (&self.latencies, &self.leads);
        if !lat.is_empty() {
            write!(
                f,
                "phoneme event -> first frame rendered with it: median {:.1} ms, largest {:.1} ms over {} events ({} more arrived before playback); \
                 those arrived {:.0}..{:.0} ms ahead of their audio being presented; look-ahead the timeline needs: {ms:.0} ms",
                lat[lat.len() / 2] * 1e3,
                lat[lat.len() - 1] * 1e3,
                lat.len(),
                self.early,
                leads.first().copied().unwrap_or(0.0) * 1e3,
                leads.last().copied().unwrap_or(0.0) * 1e3,
            )
        } else if self.early == 0 {
            write!(f, "look-ahead the timeline needs: {ms:.0} ms")
        } else {
            write!(
                f,
                "all {} phoneme events arrived before playback started (the TTS ran ahead; \
                 --tts-realtime streams it); look-ahead the timeline needs: {ms:.0} ms",
                self.early
            )
        }
    }
}

/// The clock playback runs on: the audio device's, or a virtual one started with playback
/// (reading the offset until then).
enum LiveClock {
    Device(Playback),
    Virtual(Option<VirtualClock>, f64),
}

impl LiveClock {
    /// The device at `rate` Hz when `audio_device` and it opens, else the virtual clock.
    fn open(rate: u32, offset: f64, audio_device: bool, note: &mut dyn FnMut(&str)) -> LiveClock {
        if !audio_device {
            return LiveClock::Virtual(None, offset);
        }
        match Playback::open(rate, offset) {
            Ok(p) => {
                note(&format!("playing on {}", p.device()));
                LiveClock::Device(p)
            }
            Err(e) => {
                note(&format!("{e}; running on a virtual clock"));
                LiveClock::Virtual(None, offset)
            }
        }
    }

    fn time(&self) -> f64 {
        match self {
            LiveClock::Device(p) => p.time(),
            LiveClock::Virtual(Some(c), _) => c.time(),
            LiveClock::Virtual(None, off) => *off,
        }
    }

    fn start(&mut self) -> Result<()> {
        match self {
            LiveClock::Device(p) => p.play(),
            LiveClock::Virtual(c, off) => {
                *c = Some(VirtualClock::start(*off));
                Ok(())
            }
        }
    }

    fn push(&self, samples: &[f32]) {
        if let LiveClock::Device(p) = self {
            p.push(samples);
        }
    }

    /// An error the device reported while playing.
    fn check(&self) -> Result<()> {
        match self {
            LiveClock::Device(p) => match p.error() {
                Some(e) => Err(Error::Audio(format!("{}: {e}", p.device()))),
                None => Ok(()),
            },
            LiveClock::Virtual(..) => Ok(()),
        }
    }

    /// Waits (at most 2 s) for the device to play what it holds.
    fn drain(&self) {
        if let LiveClock::Device(p) = self {
            let until = Instant::now() + Duration::from_secs(2);
            while !p.drained() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
}

/// The frame ticks: tick `i` is due `i / fps` after the start; ticks already past when the
/// loop gets to them are dropped.
struct Ticker {
    start: Instant,
    ticks: u64,
    dropped: u64,
    period: f64,
}

impl Ticker {
    /// Waits for the next tick that is not already past.
    fn wait(&mut self) {
        let target = self.start + Duration::from_secs_f64(self.ticks as f64 * self.period);
        let now = Instant::now();
        if target > now {
            std::thread::sleep(target - now);
        } else {
            let behind = ((now - target).as_secs_f64() / self.period).floor() as u64;
            self.dropped += behind;
            self.ticks += behind;
        }
        self.ticks += 1;
    }
}

/// The streaming events' arrivals, for the latency and lead statistics.
#[derive(Default)]
struct Arrivals {
    /// (arrival, audio time of the event) of events no frame has used yet.
    waiting: Vec<(Instant, f64)>,
    latencies: Vec<f64>,
    leads: Vec<f64>,
    early: usize,
}

impl Arrivals {
    /// A frame evaluated at `eval_at` and finished at `done` uses every event before it.
    fn rendered(&mut self, eval_at: Instant, done: Instant) {
        let latencies = &mut self.latencies;
        self.waiting.retain(|(arr, _)| {
            if *arr <= eval_at {
                latencies.push((done - *arr).as_secs_f64());
                false
            } else {
                true
            }
        });
    }
}

/// The audio side of playback: the TTS's chunks (until its channel closes), the samples not
/// yet handed to the clock, and the utterance's duration once known.
struct Feed {
    chunks: Option<mpsc::Receiver<Result<Chunk>>>,
    feeder: Feeder,
    rate: u32,
    pending: Vec<f32>,
    pushed: usize,
    duration: f64,
}

impl Feed {
    fn new(input: LiveInput) -> Feed {
        match input {
            LiveInput::Stream {
                rate,
                chunks,
                timing,
            } => Feed {
                chunks: Some(chunks),
                feeder: Feeder::new(timing),
                rate,
                pending: Vec::new(),
                pushed: 0,
                duration: f64::INFINITY,
            },
            LiveInput::Ready { rate, audio } => Feed {
                chunks: None,
                feeder: Feeder::new(EventTiming::ESPEAK_NG),
                rate,
                duration: audio.len() as f64 / f64::from(rate.max(1)),
                pending: audio,
                pushed: 0,
            },
        }
    }

    /// Whether the whole utterance is known.
    fn done(&self) -> bool {
        self.chunks.is_none()
    }

    /// Takes what the TTS has produced: its events into `head` (timed against `clock` once
    /// `started`), its samples into the pending audio; at the end of the stream, finishes the
    /// head's timeline.
    fn take(
        &mut self,
        head: &mut Head,
        clock: &LiveClock,
        offset: f64,
        started: bool,
        arrivals: &mut Arrivals,
        note: &mut dyn FnMut(&str),
    ) -> Result<()> {
        let Some(rx) = &self.chunks else {
            return Ok(());
        };
        loop {
            match rx.try_recv() {
                Ok(Ok((pcm, events))) => {
                    let now = Instant::now();
                    self.pending
                        .extend(pcm.iter().map(|&s| f32::from(s) / 32768.0));
                    for e in events {
                        if started {
                            arrivals.leads.push(e.time + offset - clock.time());
                        }
                        match head.feed(&mut self.feeder, &e.ipa, e.time) {
                            Ok(_) if started => arrivals.waiting.push((now, e.time)),
                            Ok(_) => arrivals.early += 1,
                            Err(r) => note(&format!("note: phoneme `{}` skipped: {r}", e.ipa)),
                        }
                    }
                }
                Ok(Err(e)) => return Err(e),
                Err(mpsc::TryRecvError::Empty) => return Ok(()),
                Err(mpsc::TryRecvError::Disconnected) => {
                    self.duration =
                        (self.pushed + self.pending.len()) as f64 / f64::from(self.rate.max(1));
                    head.feed_finish(&mut self.feeder, self.duration);
                    self.chunks = None;
                    return Ok(());
                }
            }
        }
    }

    /// Hands the pending samples to the clock; returns the seconds of audio handed so far.
    fn flush(&mut self, clock: &LiveClock) -> f64 {
        if !self.pending.is_empty() {
            clock.push(&self.pending);
            self.pushed += self.pending.len();
            self.pending.clear();
        }
        self.pushed as f64 / f64::from(self.rate.max(1))
    }
}

/// Plays `input` on `head` (with a renderer attached) in real time: each frame, rendered for
/// the audio time that will be presented when it is ready, goes to `frame(head, t, rgba,
/// stride)`; `note` gets the lines worth telling a user (the device, events skipped). Returns
/// when the utterance's audio has been presented (and the device has played it, for at most
/// 2 s more).
pub fn play(
    head: &mut Head,
    input: LiveInput,
    settings: &LiveSettings,
    frame: &mut FrameFn,
    note: &mut dyn FnMut(&str),
) -> Result<LiveReport> {
    super::check_fps(settings.fps)?;
    let offset = settings.av_offset;
    if !offset.is_finite() {
        return Err(Error::Invalid(format!(
            "the A/V offset {offset} s must be a finite number"
        )));
    }
    let Some(renderer) = head.renderer() else {
        return Err(Error::Invalid("no renderer: attach one first".into()));
    };
    let (width, height) = (renderer.settings().width, renderer.settings().height);
    let lookahead = head.lookahead();
    let mut feed = Feed::new(input);
    let mut clock = LiveClock::open(feed.rate, offset, settings.audio_device, note);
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

    let mut arrivals = Arrivals::default();
    let mut report = OffsetReport::default();
    let mut ticker: Option<Ticker> = None;
    loop {
        feed.take(head, &clock, offset, ticker.is_some(), &mut arrivals, note)?;
        let buffered = feed.flush(&clock);
        if ticker.is_none() {
            // Start once the timeline has its look-ahead of context (or the source is done).
            if buffered < lookahead + 0.1 && !feed.done() {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            clock.start()?;
            ticker = Some(Ticker {
                start: Instant::now(),
                ticks: 0,
                dropped: 0,
                period: 1.0 / settings.fps,
            });
        }
        let Some(tick) = ticker.as_mut() else {
            continue;
        };
        tick.wait();
        let eval_at = Instant::now();
        // Render for the sample that will be presented when this frame is ready.
        let t = clock.time() + render_s;
        if feed.done() && t - offset >= feed.duration {
            break;
        }
        head.advance(t - lookahead.max(0.0) - 1.0)?;
        head.render_at(t, &mut rgba, stride)?;
        frame(head, t, &rgba, stride)?;
        let done = Instant::now();
        report.add(t, clock.time());
        let took = (done - eval_at).as_secs_f64();
        render_s = if report.frames <= 1 {
            took
        } else {
            0.8 * render_s + 0.2 * took
        };
        arrivals.rendered(eval_at, done);
        clock.check()?;
    }
    clock.drain();
    let (mut latencies, mut leads) = (arrivals.latencies, arrivals.leads);
    latencies.sort_by(f64::total_cmp);
    leads.sort_by(f64::total_cmp);
    Ok(LiveReport {
        duration: feed.duration,
        device: match &clock {
            LiveClock::Device(p) => Some(p.device().to_string()),
            LiveClock::Virtual(..) => None,
        },
        dropped: ticker.map_or(0, |t| t.dropped),
        offset: report,
        latencies,
        leads,
        early: arrivals.early,
        lookahead,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Model;

    fn head() -> Head {
        let mut h = Head::new(Model::default_head()).unwrap();
        crate::head::tests::attach_small_renderer(&mut h, 32, 24, 1);
        h
    }

    const LIVE: LiveSettings = LiveSettings {
        fps: 30.0,
        av_offset: 0.0,
        audio_device: false,
    };

    /// A stream whose chunks all arrived before playback: the duration comes from the
    /// samples, every event counts as early, the frames cover the audio on the virtual clock
    /// with increasing times, one offset sample each.
    #[test]
    fn a_closed_stream_plays_to_the_end_of_its_samples_on_the_virtual_clock() {
        let mut h = head();
        let (tx, rx) = mpsc::channel();
        let rate = 8000;
        let event = |ipa: &str, time: f64| PhonemeEvent {
            ipa: ipa.into(),
            sample: (time * f64::from(rate)) as u64,
            time,
        };
        tx.send(Ok((
            vec![0i16; 2400],
            vec![event("a", 0.0), event("m", 0.15)],
        )))
        .unwrap();
        tx.send(Ok((vec![0i16; 2400], vec![event("a", 0.3)])))
            .unwrap();
        drop(tx);
        let input = LiveInput::Stream {
            rate,
            chunks: rx,
            timing: EventTiming::ESPEAK_NG,
        };
        let mut times = Vec::new();
        let mut notes = Vec::new();
        let r = play(
            &mut h,
            input,
            &LIVE,
            &mut |_, t, rgba, stride| {
                assert_eq!((rgba.len(), stride), (32 * 24 * 4, 32 * 4));
                times.push(t);
                Ok(())
            },
            &mut |m| notes.push(m.to_string()),
        )
        .unwrap();
        assert!((r.duration - 0.6).abs() < 1e-9, "{}", r.duration);
        assert_eq!((r.early, r.latencies.len(), r.device.clone()), (3, 0, None));
        assert_eq!(r.offset.frames as usize, times.len());
        assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
        // 0.6 s at 30 fps on a real-time clock: about 18 frames, fewer if ticks were dropped.
        assert!((6..=19).contains(&times.len()), "{} frames", times.len());
        assert!(
            times.len() as u64 + r.dropped >= 15,
            "{times:?} {}",
            r.dropped
        );
        assert!(notes.is_empty(), "{notes:?}");
        assert!(r
            .to_string()
            .contains("all 3 phoneme events arrived before playback"));
    }

    /// A TTS error in the stream ends playback with it; a head without a renderer is refused.
    #[test]
    fn stream_errors_and_a_missing_renderer_are_errors() {
        let mut h = head();
        let (tx, rx) = mpsc::channel();
        tx.send(Err(Error::Tts("the voice broke".into()))).unwrap();
        let input = LiveInput::Stream {
            rate: 8000,
            chunks: rx,
            timing: EventTiming::ESPEAK_NG,
        };
        let e = play(&mut h, input, &LIVE, &mut |_, _, _, _| Ok(()), &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("the voice broke"), "{e}");
        let mut bare = Head::new(Model::default_head()).unwrap();
        let input = LiveInput::Ready {
            rate: 8000,
            audio: vec![0.0; 800],
        };
        let e = play(
            &mut bare,
            input,
            &LIVE,
            &mut |_, _, _, _| Ok(()),
            &mut |_| {},
        )
        .unwrap_err();
        assert!(e.to_string().contains("no renderer"), "{e}");
    }
}
