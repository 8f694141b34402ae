//! Parameter trajectories: fixed-rate tracks of named values (the output of fitting, and an
//! input the head can play instead of phonemes), their TSV files (and CSV/JSON exports),
//! resampling and slicing.

mod formats;
mod player;
mod tsv;

pub use player::Player;
pub use tsv::{read_tsv, FORMAT_LINE};

use crate::error::{Error, Result};

/// Most values (frames × columns) [`Track::resample`] will produce.
pub const MAX_VALUES: usize = 100_000_000;

/// A fixed-rate track: frame `i` is at `start + i / rate` seconds and holds one value per name.
///
/// Guarantees: `rate` is finite and > 0, `start` is finite, `values.len()` is a multiple of
/// `names.len()` (row-major, frame by frame), names are unique and non-empty. Values may be NaN
/// (an absent measure), never infinite.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    names: Vec<String>,
    rate: f64,
    start: f64,
    values: Vec<f32>,
}

impl Track {
    /// An empty track over `names` at `rate` frames a second starting at `start` seconds.
    pub fn new(names: Vec<String>, rate: f64, start: f64) -> Result<Track> {
        if !(rate.is_finite() && rate > 0.0 && rate <= 1e6) {
            return Err(Error::Invalid(format!(
                "track rate {rate} must be a positive number of frames a second"
            )));
        }
        if !start.is_finite() {
            return Err(Error::Invalid("track start must be finite".into()));
        }
        if names.is_empty() {
            return Err(Error::Invalid("a track needs at least one column".into()));
        }
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() || names[..i].contains(n) || n.contains(['\t', '\n']) {
                return Err(Error::Invalid(format!(
                    "track column name `{n}` is empty, repeated or contains a tab"
                )));
            }
        }
        Ok(Track {
            names,
            rate,
            start,
            values: Vec::new(),
        })
    }

    /// Appends a frame (one value per name; infinities are rejected).
    pub fn push_frame(&mut self, frame: &[f32]) -> Result<()> {
        if frame.len() != self.names.len() {
            return Err(Error::Invalid(format!(
                "a frame of {} values for a track of {} columns",
                frame.len(),
                self.names.len()
            )));
        }
        if frame.iter().any(|v| v.is_infinite()) {
            return Err(Error::Invalid("track values must not be infinite".into()));
        }
        self.values.extend_from_slice(frame);
        Ok(())
    }

    /// Column names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Frames a second.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Time of frame 0, seconds.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.values.len() / self.names.len()
    }

    /// Whether the track has no frames.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Time of frame `i`, seconds.
    pub fn time(&self, i: usize) -> f64 {
        self.start + i as f64 / self.rate
    }

    /// Time of the last frame (the start when empty), seconds.
    pub fn end(&self) -> f64 {
        self.time(self.len().saturating_sub(1))
    }

    /// The end of the span the track covers, seconds: `start + len / rate` (its last frame
    /// lasts one period). A track played at its own rate gives `len` frames (from `t = 0`
    /// when `start` is 0); this is the end every renderer uses (see
    /// [`crate::pipeline::frame_count`]).
    pub fn span_end(&self) -> f64 {
        self.start + self.len() as f64 / self.rate
    }

    /// Frame `i`.
    pub fn frame(&self, i: usize) -> &[f32] {
        let n = self.names.len();
        &self.values[i * n..(i + 1) * n]
    }

    /// All values, frame by frame.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Samples at time `t` by linear interpolation between frames, holding the first and last
    /// frame outside the track; `out` gets one value per column (fewer if shorter). An empty
    /// track leaves `out` unchanged.
    pub fn sample(&self, t: f64, out: &mut [f32]) {
        let len = self.len();
        if len == 0 {
            return;
        }
        let n = self.names.len().min(out.len());
        let x = ((t - self.start) * self.rate).clamp(0.0, (len - 1) as f64);
        if x.is_nan() {
            out[..n].copy_from_slice(&self.frame(0)[..n]);
            return;
        }
        let i = (x.floor() as usize).min(len - 1);
        let j = (i + 1).min(len - 1);
        let w = (x - i as f64) as f32;
        let (a, b) = (self.frame(i), self.frame(j));
        for k in 0..n {
            out[k] = if w == 0.0 {
                a[k]
            } else {
                a[k] + w * (b[k] - a[k])
            };
        }
    }

    /// The track resampled to `rate` over the same time span (linear interpolation).
    pub fn resample(&self, rate: f64) -> Result<Track> {
        let mut out = Track::new(self.names.clone(), rate, self.start)?;
        if self.is_empty() {
            return Ok(out);
        }
        let span = self.end() - self.start;
        let frames_f = (span * rate + 1e-9).floor() + 1.0;
        if frames_f.is_nan() || frames_f * self.names.len() as f64 > MAX_VALUES as f64 {
            return Err(Error::Invalid(format!(
                "resampling {span} s at {rate} Hz would make more than {MAX_VALUES} values"
            )));
        }
        let frames = frames_f as usize;
        let mut buf = vec![0.0; self.names.len()];
        for i in 0..frames {
            self.sample(self.start + i as f64 / rate, &mut buf);
            out.values.extend_from_slice(&buf);
        }
        Ok(out)
    }

    /// The frames with times in `[from, to]`, seconds (keeping their times).
    pub fn slice(&self, from: f64, to: f64) -> Track {
        let len = self.len();
        let first = (((from - self.start) * self.rate - 1e-9).ceil().max(0.0) as usize).min(len);
        let last = ((((to - self.start) * self.rate + 1e-9).floor() + 1.0).max(0.0) as usize)
            .min(len)
            .max(first);
        let n = self.names.len();
        Track {
            names: self.names.clone(),
            rate: self.rate,
            start: self.time(first),
            values: self.values[first * n..last * n].to_vec(),
        }
    }

    /// The track with only the columns `keep` accepts (same frames, rate and start).
    pub fn select(&self, keep: impl Fn(&str) -> bool) -> Track {
        let cols: Vec<usize> = (0..self.names.len())
            .filter(|&k| keep(&self.names[k]))
            .collect();
        let n = self.names.len();
        Track {
            names: cols.iter().map(|&k| self.names[k].clone()).collect(),
            rate: self.rate,
            start: self.start,
            values: (0..self.len())
                .flat_map(|i| cols.iter().map(move |&k| self.values[i * n + k]))
                .collect(),
        }
    }

    /// The TSV text of the track (see [`read_tsv`] for the format).
    pub fn to_tsv(&self) -> String {
        tsv::write(self)
    }

    /// Reads a track file.
    pub fn read(path: &std::path::Path) -> Result<Track> {
        let bytes = crate::limits::read_text_file(path)?;
        let name = path.display().to_string();
        let text = crate::phoneme::read::decode_text(&name, &bytes)?;
        read_tsv(&name, &text)
    }

    /// Writes a track file (under a temporary name, renamed into place when complete: a
    /// failed write leaves an earlier file as it was).
    pub fn write(&self, path: &std::path::Path) -> Result<()> {
        let text = self.to_tsv();
        crate::pipeline::output::write_atomically(path, |p| {
            std::fs::write(p, text).map_err(|e| Error::io(p, e))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Track {
        let mut t = Track::new(vec!["a".into(), "b".into()], 10.0, 0.0).unwrap();
        for i in 0..11 {
            t.push_frame(&[i as f32, 2.0 * i as f32]).unwrap();
        }
        t
    }

    #[test]
    fn select_keeps_the_chosen_columns_of_every_frame() {
        let t = ramp().select(|n| n == "b");
        assert_eq!(t.names(), ["b"]);
        assert_eq!(t.len(), 11);
        assert_eq!(t.frame(3), [6.0]);
        assert_eq!(t.rate(), 10.0);
    }

    #[test]
    fn sample_resample_slice() {
        let t = ramp();
        let mut out = [0.0; 2];
        t.sample(0.25, &mut out);
        assert!((out[0] - 2.5).abs() < 1e-5 && (out[1] - 5.0).abs() < 1e-5);
        t.sample(5.0, &mut out);
        assert_eq!(out, [10.0, 20.0]);
        let r = t.resample(40.0).unwrap();
        assert_eq!(r.len(), 41);
        assert!((r.frame(5)[0] - 1.25).abs() < 1e-5);
        let s = t.slice(0.3, 0.5);
        assert_eq!(s.len(), 3);
        assert!((s.start() - 0.3).abs() < 1e-12);
        assert_eq!(s.frame(0)[0], 3.0);
        assert!(t.slice(2.0, 3.0).is_empty());
    }

    #[test]
    fn tsv_round_trip_and_errors() {
        let t = ramp();
        let back = read_tsv("x.tsv", &t.to_tsv()).unwrap();
        assert_eq!(back.names(), t.names());
        assert_eq!(back.len(), 11);
        assert!((back.rate() - 10.0).abs() < 1e-12);
        for i in 0..11 {
            assert_eq!(back.frame(i), t.frame(i));
        }
        let bad = t.to_tsv().replace("0.300000\t3\t", "0.300000\tx\t");
        let e = read_tsv("x.tsv", &bad).unwrap_err().to_string();
        assert!(e.contains("x.tsv") && e.contains("line 7"), "{e}");
        let bad = t.to_tsv().replace("0.300000\t", "0.900000\t");
        assert!(read_tsv("x.tsv", &bad)
            .unwrap_err()
            .to_string()
            .contains("line 7"));
    }
}
