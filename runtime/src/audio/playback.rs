//! Playback through the default output device (cpal), and the audio clock it gives.
//!
//! The clock is the sample the device is presenting: each data callback gets, from cpal, the
//! instant its first frame will be played (`OutputStreamTimestamp::playback`, the callback
//! instant plus the output latency). [`Playback::time`] extrapolates from the last callback to
//! the stream's `now()` on the same clock, so frames follow what the listener hears, not what
//! was queued.
//!
//! Samples are pushed as they are produced (a TTS streaming in), mono at their own rate; the
//! callback resamples them linearly to the device rate and writes every channel. Where no
//! sample has arrived yet it plays silence and the clock holds still.

use std::sync::{Arc, Mutex};

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use cpal::{FromSample, SizedSample, StreamInstant};

use super::clock::Clock;
use crate::error::{Error, Result};

#[derive(Debug, Default)]
struct State {
    /// Mono source samples pushed so far.
    samples: Vec<f32>,
    /// Next source frame to play (fractional).
    pos: f64,
    /// Source position at the first frame of the last callback, the instant that frame is
    /// presented, and the source position at the end of that callback's buffer.
    anchor: Option<(f64, StreamInstant, f64)>,
    /// Source frames advanced per device frame.
    step: f64,
    /// A device error reported by the stream.
    error: Option<String>,
}

/// A playing output stream (see the module documentation).
pub struct Playback {
    stream: cpal::Stream,
    state: Arc<Mutex<State>>,
    source_rate: u32,
    offset_s: f64,
    device: String,
    device_rate: u32,
}

debug_fields!(Playback {
    device,
    device_rate,
    source_rate
});

impl Playback {
    /// Opens the default output device for mono audio at `source_rate` Hz, with the clock
    /// offset `offset_s` (see [`Clock`]). The stream starts paused; call [`Playback::play`].
    ///
    /// Fails with [`Error::Audio`] when there is no output device (a headless machine, CI).
    pub fn open(source_rate: u32, offset_s: f64) -> Result<Playback> {
        let host = cpal::default_host();
        let device = host.default_output_device().ok_or_else(|| {
            Error::Audio(format!(
                "no audio output device (host {}); running on a virtual clock instead",
                host.id().name()
            ))
        })?;
        let name = device
            .description()
            .map(|d| d.name().to_string())
            .unwrap_or_else(|_| "default output".into());
        let supported = device
            .default_output_config()
            .map_err(|e| Error::Audio(format!("{name}: no output configuration: {e}")))?;
        let config = supported.config();
        let state = Arc::new(Mutex::new(State {
            step: f64::from(source_rate.max(1)) / f64::from(config.sample_rate.max(1)),
            ..State::default()
        }));
        use cpal::SampleFormat as F;
        let stream = match supported.sample_format() {
            F::F32 => build::<f32>(&device, &config, &state),
            F::I16 => build::<i16>(&device, &config, &state),
            F::U16 => build::<u16>(&device, &config, &state),
            F::I32 => build::<i32>(&device, &config, &state),
            F::U8 => build::<u8>(&device, &config, &state),
            F::I8 => build::<i8>(&device, &config, &state),
            F::F64 => build::<f64>(&device, &config, &state),
            other => {
                return Err(Error::Audio(format!(
                    "{name}: unsupported sample format {other}"
                )))
            }
        }
        .map_err(|e| Error::Audio(format!("{name}: cannot open an output stream: {e}")))?;
        Ok(Playback {
            stream,
            state,
            source_rate: source_rate.max(1),
            offset_s: if offset_s.is_finite() { offset_s } else { 0.0 },
            device: name,
            device_rate: config.sample_rate,
        })
    }

    /// Starts (or resumes) playback.
    pub fn play(&self) -> Result<()> {
        self.stream
            .play()
            .map_err(|e| Error::Audio(format!("{}: cannot start playback: {e}", self.device)))
    }

    /// Appends mono samples (source rate) to what will be played.
    pub fn push(&self, samples: &[f32]) {
        if let Ok(mut s) = self.state.lock() {
            s.samples.extend_from_slice(samples);
        }
    }

    /// Source frames pushed so far.
    pub fn pushed(&self) -> usize {
        self.state.lock().map(|s| s.samples.len()).unwrap_or(0)
    }

    /// Whether everything pushed has been presented.
    pub fn drained(&self) -> bool {
        let t = self.time() - self.offset_s;
        t * f64::from(self.source_rate) >= self.pushed() as f64
    }

    /// The device's name.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// A device error the stream reported, if any.
    pub fn error(&self) -> Option<String> {
        self.state.lock().ok().and_then(|s| s.error.clone())
    }
}

impl Clock for Playback {
    /// The presented source time (seconds), plus the offset: extrapolated from the last
    /// callback's playback instant to the stream's `now()`, never past the audio that callback
    /// wrote.
    fn time(&self) -> f64 {
        let Ok(s) = self.state.lock() else {
            return self.offset_s;
        };
        let rate = f64::from(self.source_rate);
        let Some((pos, at, end)) = s.anchor else {
            return self.offset_s;
        };
        drop(s);
        let now = self.stream.now();
        presented_frame(pos, at, end, now, rate) / rate + self.offset_s
    }
}

/// The source frame presented at `now`, given that source frame `pos` is presented at `at` and
/// the last callback wrote up to source frame `end`: `pos + (now − at) · rate`, in [0, end].
/// `now` is usually before `at` (the callback runs one output latency ahead), which gives a
/// frame of the previous buffer.
fn presented_frame(pos: f64, at: StreamInstant, end: f64, now: StreamInstant, rate: f64) -> f64 {
    let dt = (now.as_nanos() as f64 - at.as_nanos() as f64) * 1e-9;
    (pos + dt * rate).clamp(0.0, end.max(0.0))
}

fn build<T>(
    device: &cpal::Device,
    config: &cpal::StreamConfig,
    state: &Arc<Mutex<State>>,
) -> std::result::Result<cpal::Stream, cpal::Error>
where
    T: SizedSample + FromSample<f32>,
{
    let channels = usize::from(config.channels.max(1));
    let data_state = Arc::clone(state);
    let err_state = Arc::clone(state);
    device.build_output_stream::<T, _, _>(
        *config,
        move |out: &mut [T], info: &cpal::OutputCallbackInfo| {
            // Never block the audio thread on a held lock: play silence instead.
            let Ok(mut s) = data_state.try_lock() else {
                out.fill(T::from_sample(0.0));
                return;
            };
            let start = s.pos;
            let n = s.samples.len();
            for frame in out.chunks_mut(channels) {
                let i = s.pos.floor() as usize;
                let v = if i + 1 < n {
                    let f = (s.pos - i as f64) as f32;
                    s.pos += s.step;
                    s.samples[i] * (1.0 - f) + s.samples[i + 1] * f
                } else if i < n {
                    s.pos += s.step;
                    s.samples[i]
                } else {
                    0.0 // underrun: the clock holds
                };
                frame.fill(T::from_sample(v));
            }
            let end = s.pos;
            s.anchor = Some((start, info.timestamp().playback, end));
        },
        move |e| {
            if let Ok(mut s) = err_state.lock() {
                s.error = Some(e.to_string());
            }
        },
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presented_frame_is_the_callback_position_shifted_by_the_latency() {
        let at = StreamInstant::from_millis(1_000); // first frame of the buffer plays at 1 s
        let rate = 22050.0;
        // 20 ms before that instant, the listener hears 20 ms before the buffer's first frame.
        let before = presented_frame(44100.0, at, 45000.0, StreamInstant::from_millis(980), rate);
        assert!((before - (44100.0 - 441.0)).abs() < 1e-6, "{before}");
        let after = presented_frame(
            44100.0,
            at,
            45000.0,
            StreamInstant::from_millis(1_010),
            rate,
        );
        assert!((after - (44100.0 + 220.5)).abs() < 1e-6, "{after}");
        // Never past what was written (an underrun holds the clock), never negative.
        assert_eq!(
            presented_frame(
                44100.0,
                at,
                44200.0,
                StreamInstant::from_millis(2_000),
                rate
            ),
            44200.0
        );
        assert_eq!(
            presented_frame(10.0, at, 500.0, StreamInstant::from_millis(0), rate),
            0.0
        );
    }

    /// Here (and in CI) there is no sound card: opening must fail cleanly with a message.
    #[test]
    fn no_device_is_a_clear_error_or_a_working_stream() {
        match Playback::open(22050, 0.0) {
            Err(e) => {
                let m = e.to_string();
                assert!(m.starts_with("audio:"), "{m}");
            }
            Ok(p) => {
                p.push(&[0.0; 2205]);
                assert!(p.time().abs() < 1e-9);
            }
        }
    }
}
