//! WAV files (through `hound`): read 8/16/24/32-bit integer and 32-bit float PCM, any channel
//! count and rate up to 1 MHz; write 16-bit integer or 32-bit float. The `fmt ` chunk is
//! checked before any sample is decoded (its byte rate and block size must follow from the
//! rate, channels and bits, the duration is at most 24 h), and float samples must be finite.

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
        let bytes = crate::limits::read_binary_file(path)?;
        Audio::from_bytes(path, &bytes)
    }

    /// Decodes a WAV file held in memory; `name` names it in errors.
    pub fn from_bytes(name: &Path, bytes: &[u8]) -> Result<Audio> {
        let path = name;
        WavHeader::parse(path, bytes)?;
        let reader =
            hound::WavReader::new(std::io::Cursor::new(bytes)).map_err(|e| wav_error(path, e))?;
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
        if let Some(i) = samples.iter().position(|s| !s.is_finite()) {
            return Err(Error::parse(
                path,
                format!(
                    "sample {i} (frame {}, channel {}) is {}; float samples must be finite",
                    i / spec.channels as usize,
                    i % spec.channels as usize,
                    samples[i]
                ),
            ));
        }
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

/// What a WAV file's header says, checked: the `fmt ` fields agree with each other and lie in
/// range, and the `data` chunk lasts at most [`crate::limits::MAX_TIME_S`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WavHeader {
    /// Frames a second, 1 to [`crate::limits::MAX_SAMPLE_RATE`].
    pub rate: u32,
    /// Samples a frame, ≥ 1.
    pub channels: u16,
    /// Bits a sample, 1 to 64.
    pub bits: u16,
    /// Frames in the `data` chunk (as far as the file holds it).
    pub frames: u64,
}

impl WavHeader {
    /// Reads and checks the header of the WAV file `path`.
    pub fn read(path: &Path) -> Result<WavHeader> {
        let bytes = crate::limits::read_binary_file(path)?;
        WavHeader::parse(path, &bytes)
    }

    /// Checks the header of WAV bytes; `name` names the file in errors, with byte offsets.
    pub fn parse(name: &Path, bytes: &[u8]) -> Result<WavHeader> {
        let bad = |m: String| Error::parse(name, format!("WAV header: {m}"));
        if bytes.len() < 12 || &bytes[..4] != b"RIFF" || &bytes[8..12] != b"WAVE" {
            return Err(bad("not a RIFF/WAVE file".into()));
        }
        let u16_at = |i: usize| {
            bytes
                .get(i..i + 2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
        };
        let u32_at = |i: usize| {
            bytes
                .get(i..i + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        let (mut pos, mut fmt, mut data) = (12usize, None, None);
        while pos + 8 <= bytes.len() {
            let size = u32_at(pos + 4).unwrap_or(0) as usize;
            match &bytes[pos..pos + 4] {
                b"fmt " => {
                    let f = |k: usize| u16_at(pos + 8 + k);
                    let g = |k: usize| u32_at(pos + 8 + k);
                    match (f(2), g(4), g(8), f(12), f(14)) {
                        (Some(c), Some(r), Some(br), Some(ba), Some(b)) if size >= 16 => {
                            fmt = Some((pos, c, r, br, ba, b))
                        }
                        _ => return Err(bad(format!("`fmt ` chunk at byte {pos} is truncated"))),
                    }
                }
                b"data" => data = Some(size.min(bytes.len() - pos - 8)),
                _ => {}
            }
            pos = pos.saturating_add(8 + size + (size & 1));
        }
        let Some((at, channels, rate, byte_rate, block, bits)) = fmt else {
            return Err(bad("no `fmt ` chunk".into()));
        };
        let field = |m: String| bad(format!("`fmt ` chunk at byte {at}: {m}"));
        if channels == 0 {
            return Err(field("0 channels".into()));
        }
        if rate == 0 || rate > crate::limits::MAX_SAMPLE_RATE {
            return Err(field(format!(
                "sample rate {rate} Hz is outside 1 to {} Hz",
                crate::limits::MAX_SAMPLE_RATE
            )));
        }
        if bits == 0 || bits > 64 {
            return Err(field(format!("{bits} bits a sample")));
        }
        let want_block = u32::from(channels) * u32::from(bits).div_ceil(8);
        if u32::from(block) != want_block {
            return Err(field(format!(
                "block size {block} bytes, but {channels} channels of {bits} bits take {want_block}"
            )));
        }
        if u64::from(byte_rate) != u64::from(rate) * u64::from(block) {
            return Err(field(format!(
                "byte rate {byte_rate}, but {rate} Hz × {block} bytes a frame is {}",
                u64::from(rate) * u64::from(block)
            )));
        }
        let Some(data) = data else {
            return Err(bad("no `data` chunk".into()));
        };
        let frames = data as u64 / u64::from(block);
        let seconds = frames as f64 / f64::from(rate);
        crate::limits::check_time(seconds, "duration").map_err(bad)?;
        Ok(WavHeader {
            rate,
            channels,
            bits,
            frames,
        })
    }

    /// The duration of the `data` chunk, seconds.
    pub fn duration(&self) -> f64 {
        self.frames as f64 / f64::from(self.rate)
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
        for cut in [0, 8, 12, 20, 36, 44, 45] {
            let mut ok = Vec::new();
            let a = Audio::new(8000, 2, vec![0.25; 8]).unwrap();
            a.write(&p, WavFormat::Int16).unwrap();
            ok.extend(std::fs::read(&p).unwrap());
            let n = cut.min(ok.len());
            let e = Audio::from_bytes(Path::new("cut.wav"), &ok[..n])
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("cut.wav: "), "{cut}: {e}");
        }
        let e = Audio::read(&tmp("missing.wav")).unwrap_err().to_string();
        assert!(e.contains("missing.wav"), "{e}");
        assert!(Audio::new(0, 1, vec![]).is_err());
        assert!(Audio::new(8000, 2, vec![0.0]).is_err());
    }

    /// A WAV file from its fields, as the RIFF spec lays them out (no checks).
    fn wav_bytes(
        tag: u16,
        ch: u16,
        rate: u32,
        byte_rate: u32,
        block: u16,
        bits: u16,
        data: &[u8],
    ) -> Vec<u8> {
        let mut b = b"RIFF".to_vec();
        b.extend((36 + data.len() as u32).to_le_bytes());
        b.extend(b"WAVEfmt ");
        b.extend(16u32.to_le_bytes());
        for v in [tag, ch] {
            b.extend(v.to_le_bytes());
        }
        b.extend(rate.to_le_bytes());
        b.extend(byte_rate.to_le_bytes());
        b.extend(block.to_le_bytes());
        b.extend(bits.to_le_bytes());
        b.extend(b"data");
        b.extend((data.len() as u32).to_le_bytes());
        b.extend(data);
        b
    }

    /// Hostile headers: each is an error naming the file and the field, before any sample is
    /// decoded; a NaN or infinite float sample is an error naming the sample.
    #[test]
    fn hostile_headers_and_samples_are_errors() {
        let pcm = [0u8; 64];
        let n = Path::new("h.wav");
        let ok = wav_bytes(1, 1, 16000, 32000, 2, 16, &pcm);
        assert_eq!(WavHeader::parse(n, &ok).unwrap().frames, 32);
        assert_eq!(Audio::from_bytes(n, &ok).unwrap().frames(), 32);
        for (bytes, needle) in [
            (wav_bytes(1, 0, 16000, 32000, 2, 16, &pcm), "0 channels"),
            (wav_bytes(1, 1, 0, 0, 2, 16, &pcm), "sample rate 0 Hz"),
            (
                wav_bytes(1, 1, 2_000_000, 4_000_000, 2, 16, &pcm),
                "sample rate 2000000 Hz",
            ),
            (wav_bytes(1, 1, 16000, 0, 0, 0, &pcm), "0 bits"),
            (wav_bytes(1, 1, 16000, 1, 2, 16, &pcm), "byte rate 1,"),
            (wav_bytes(1, 2, 16000, 64000, 2, 16, &pcm), "block size 2"),
            // 1 Hz: 32 frames are fine, but a data chunk of 2^31 bytes claims 34 years.
            (wav_bytes(1, 1, 1, 2, 2, 16, &pcm), ""),
        ] {
            let r = Audio::from_bytes(n, &bytes);
            if needle.is_empty() {
                assert!(r.is_ok());
                continue;
            }
            let e = r.unwrap_err().to_string();
            assert!(
                e.starts_with("h.wav: WAV header: `fmt ` chunk at byte 12: ") && e.contains(needle),
                "{e}"
            );
        }
        let mut long = wav_bytes(1, 1, 1, 2, 2, 16, &pcm);
        long[40..44].copy_from_slice(&(1u32 << 31).to_le_bytes());
        long.resize(44 + 200_000, 0); // 100,000 frames at 1 Hz: 27.8 h
        let e = WavHeader::parse(n, &long).unwrap_err().to_string();
        assert!(e.contains("duration 100000 s") && e.contains("24 h"), "{e}");
        let mut f = Vec::new();
        for v in [0.5f32, -0.5, f32::NAN, 0.0] {
            f.extend(v.to_le_bytes());
        }
        let nan = wav_bytes(3, 2, 8000, 64000, 8, 32, &f);
        let e = Audio::from_bytes(n, &nan).unwrap_err().to_string();
        assert!(e.contains("sample 2 (frame 1, channel 0) is NaN"), "{e}");
        f[12..16].copy_from_slice(&f32::INFINITY.to_le_bytes());
        f[8..12].copy_from_slice(&0.0f32.to_le_bytes());
        let inf = wav_bytes(3, 2, 8000, 64000, 8, 32, &f);
        let e = Audio::from_bytes(n, &inf).unwrap_err().to_string();
        assert!(e.contains("sample 3 (frame 1, channel 1) is inf"), "{e}");
    }
}
