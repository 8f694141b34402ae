//! WAV files (through `hound`): read 8/16/24/32-bit integer and 32-bit float PCM, any channel
//! count and rate; write 16-bit integer or 32-bit float.

use std::path::Path;

use crate::error::{Error, Result};

/// Sampled audio: interleaved frames of `channels` samples each, values in [−1, 1]
/// (integers are scaled by 2^(bits − 1)), at `rate` frames a second.
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    /// Frames a second (Hz), ≥ 1.
    pub rate: u32,
    /// Samples a frame, ≥ 1.
    pub channels: u16,
    /// Interleaved samples; the length is a multiple of `channels`.
    pub samples: Vec<f32>,
}

/// The sample encoding [`Audio::write`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WavFormat {
    /// 16-bit signed integer PCM (clipped to [−1, 1], rounded).
    Int16,
    /// 32-bit IEEE float PCM.
    Float32,
}

impl Audio {
    /// Audio from interleaved samples; checks the rate, the channel count and the length.
    pub fn new(rate: u32, channels: u16, samples: Vec<f32>) -> Result<Audio> {
        if rate == 0 || channels == 0 {
            return Err(Error::Invalid(format!(
                "audio with rate {rate} Hz and {channels} channels: both must be at least 1"
            )));
        }
        if samples.len() % channels as usize != 0 {
            return Err(Error::Invalid(format!(
                "{} samples do not divide into frames of {channels} channels",
                samples.len()
            )));
        }
        Ok(Audio {
            rate,
            channels,
            samples,
        })
    }

    /// Mono audio from 16-bit samples (as a TTS produces them).
    pub fn from_i16_mono(rate: u32, pcm: &[i16]) -> Audio {
        Audio {
            rate: rate.max(1),
            channels: 1,
            samples: pcm.iter().map(|&s| f32::from(s) / 32768.0).collect(),
        }
    }

    /// Number of frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.samples.len() / self.channels.max(1) as usize
    }

    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / f64::from(self.rate.max(1))
    }

    /// The channels averaged into one.
    pub fn mono(&self) -> Vec<f32> {
        let c = self.channels.max(1) as usize;
        if c == 1 {
            return self.samples.clone();
        }
        self.samples
            .chunks_exact(c)
            .map(|f| f.iter().sum::<f32>() / c as f32)
            .collect()
    }

    /// Reads a WAV file: integer PCM of 8, 16, 24 or 32 bits, or 32-bit float.
    pub fn read(path: &Path) -> Result<Audio> {
        let reader = hound::WavReader::open(path).map_err(|e| wav_error(path, e))?;
        let spec = reader.spec();
        if spec.channels == 0 || spec.sample_rate == 0 {
            return Err(Error::parse(
                path,
                format!(
                    "WAV header: {} channels at {} Hz",
                    spec.channels, spec.sample_rate
                ),
            ));
        }
        let samples: Vec<f32> = match (spec.sample_format, spec.bits_per_sample) {
            (hound::SampleFormat::Float, 32) => reader
                .into_samples::<f32>()
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| wav_error(path, e))?,
            (hound::SampleFormat::Int, bits @ (8 | 16 | 24 | 32)) => {
                let scale = 1.0 / (1u64 << (bits - 1)) as f64;
                reader
                    .into_samples::<i32>()
                    .map(|s| s.map(|v| (f64::from(v) * scale) as f32))
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| wav_error(path, e))?
            }
            (fmt, bits) => {
                return Err(Error::parse(
                    path,
                    format!(
                        "unsupported WAV encoding: {bits}-bit {}; use 8/16/24/32-bit integer or 32-bit float PCM",
                        if fmt == hound::SampleFormat::Float { "float" } else { "integer" }
                    ),
                ))
            }
        };
        let frames = samples.len() / spec.channels as usize;
        let mut samples = samples;
        samples.truncate(frames * spec.channels as usize);
        Audio::new(spec.sample_rate, spec.channels, samples)
    }

    /// Writes a WAV file (overwriting it).
    pub fn write(&self, path: &Path, format: WavFormat) -> Result<()> {
        let spec = hound::WavSpec {
            channels: self.channels,
            sample_rate: self.rate,
            bits_per_sample: match format {
                WavFormat::Int16 => 16,
                WavFormat::Float32 => 32,
            },
            sample_format: match format {
                WavFormat::Int16 => hound::SampleFormat::Int,
                WavFormat::Float32 => hound::SampleFormat::Float,
            },
        };
        let mut w = hound::WavWriter::create(path, spec).map_err(|e| wav_error(path, e))?;
        for &s in &self.samples {
            let r = match format {
                WavFormat::Int16 => {
                    let v = if s.is_finite() {
                        s.clamp(-1.0, 1.0)
                    } else {
                        0.0
                    };
                    w.write_sample((v * 32767.0).round() as i16)
                }
                WavFormat::Float32 => w.write_sample(s),
            };
            r.map_err(|e| wav_error(path, e))?;
        }
        w.finalize().map_err(|e| wav_error(path, e))
    }
}

fn wav_error(path: &Path, e: hound::Error) -> Error {
    match e {
        hound::Error::IoError(io)
            if matches!(
                io.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied
            ) =>
        {
            Error::io(path, io)
        }
        hound::Error::IoError(io) => {
            Error::parse(path, format!("truncated or unreadable WAV data: {io}"))
        }
        hound::Error::FormatError(m) => Error::parse(path, format!("not a valid WAV file: {m}")),
        hound::Error::Unsupported => Error::parse(path, "unsupported WAV feature or encoding"),
        other => Error::parse(path, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("th-wav-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn every_integer_depth_and_float_reads_back_scaled() {
        for (bits, fmt) in [
            (8, hound::SampleFormat::Int),
            (16, hound::SampleFormat::Int),
            (24, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Float),
        ] {
            let path = tmp(&format!("d{bits}{fmt:?}.wav"));
            let spec = hound::WavSpec {
                channels: 2,
                sample_rate: 11025,
                bits_per_sample: bits,
                sample_format: fmt,
            };
            let mut w = hound::WavWriter::create(&path, spec).unwrap();
            let half = 1i64 << (bits - 2); // 0.5 full scale
            for _ in 0..10 {
                match fmt {
                    hound::SampleFormat::Float => {
                        w.write_sample(0.5f32).unwrap();
                        w.write_sample(-0.25f32).unwrap();
                    }
                    hound::SampleFormat::Int => {
                        w.write_sample(half as i32).unwrap();
                        w.write_sample((-half / 2) as i32).unwrap();
                    }
                }
            }
            w.finalize().unwrap();
            let a = Audio::read(&path).unwrap();
            assert_eq!((a.rate, a.channels, a.frames()), (11025, 2, 10), "{bits}");
            assert!(
                (a.samples[0] - 0.5).abs() < 1e-6,
                "{bits}: {}",
                a.samples[0]
            );
            assert!(
                (a.samples[1] + 0.25).abs() < 1e-6,
                "{bits}: {}",
                a.samples[1]
            );
            assert!((a.mono()[0] - 0.125).abs() < 1e-6);
        }
    }

    #[test]
    fn writes_16_bit_and_float() {
        let a = Audio::new(16000, 1, vec![0.0, 0.5, -1.0, 2.0]).unwrap();
        let p = tmp("w16.wav");
        a.write(&p, WavFormat::Int16).unwrap();
        let b = Audio::read(&p).unwrap();
        assert!((b.samples[1] - 0.5).abs() < 1e-4 && (b.samples[3] - 1.0).abs() < 1e-4);
        let p = tmp("wf.wav");
        a.write(&p, WavFormat::Float32).unwrap();
        assert_eq!(Audio::read(&p).unwrap().samples, a.samples);
        assert!((a.duration() - 0.00025).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_file_and_the_problem() {
        let p = tmp("bad.wav");
        std::fs::write(&p, b"RIFF\x10\0\0\0WAVEjunkjunk").unwrap();
        let e = Audio::read(&p).unwrap_err().to_string();
        assert!(e.contains("bad.wav") && e.contains("WAV"), "{e}");
        let e = Audio::read(&tmp("missing.wav")).unwrap_err().to_string();
        assert!(e.contains("missing.wav"), "{e}");
        assert!(Audio::new(0, 1, vec![]).is_err());
        assert!(Audio::new(8000, 2, vec![0.0]).is_err());
    }
}
