//! Playing a track onto a model: its columns matched to the model's parameters by name.

use super::Track;
use crate::model::Model;

/// Samples a [`Track`] into a model's parameter vector: columns named after model parameters
/// drive them, other columns (measures) are ignored, parameters without a column stay neutral.
#[derive(Debug, Clone)]
pub struct Player {
    track: Track,
    /// For each track column, the output parameter it drives.
    to_out: Vec<Option<usize>>,
    neutral: Vec<f32>,
    scratch_len: usize,
}

impl Player {
    /// A player of `track` for `model`'s parameters.
    pub fn new(track: Track, model: &Model) -> Player {
        Player::for_parameters(track, &model.parameter_names(), model.neutral_values())
    }

    /// A player writing frames over `names` with `neutral` values for parameters without a
    /// column (`neutral` is padded with zeros or cut to the length of `names`).
    pub fn for_parameters(track: Track, names: &[&str], mut neutral: Vec<f32>) -> Player {
        neutral.resize(names.len(), 0.0);
        let to_out = track
            .names()
            .iter()
            .map(|c| names.iter().position(|n| n == c))
            .collect();
        let scratch_len = track.names().len();
        Player {
            track,
            to_out,
            neutral,
            scratch_len,
        }
    }

    /// Output parameters that no column drives.
    pub fn undriven(&self) -> usize {
        self.neutral.len() - self.to_out.iter().flatten().count()
    }

    /// The track.
    pub fn track(&self) -> &Track {
        &self.track
    }

    /// Writes the parameters at time `t` (seconds) into `out` (one value per output
    /// parameter). NaN values in the track leave the parameter neutral.
    pub fn sample(&self, t: f64, out: &mut [f32]) {
        let n = out.len().min(self.neutral.len());
        out[..n].copy_from_slice(&self.neutral[..n]);
        let mut buf = [0.0f32; 64];
        let mut heap;
        let frame: &mut [f32] = if self.scratch_len <= buf.len() {
            &mut buf[..self.scratch_len]
        } else {
            heap = vec![0.0f32; self.scratch_len];
            &mut heap
        };
        self.track.sample(t, frame);
        for (c, o) in self.to_out.iter().enumerate() {
            if let Some(o) = *o {
                if o < out.len() && frame[c].is_finite() {
                    out[o] = frame[c];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_map_by_name() {
        let mut t =
            Track::new(vec!["lip_aperture_mm".into(), "jaw_open".into()], 10.0, 0.0).unwrap();
        t.push_frame(&[3.0, 0.2]).unwrap();
        t.push_frame(&[4.0, 0.4]).unwrap();
        let p = Player::for_parameters(t, &["blink", "jaw_open"], vec![0.5, 0.0]);
        let mut out = [0.0; 2];
        p.sample(0.05, &mut out);
        assert_eq!(out[0], 0.5);
        assert!((out[1] - 0.3).abs() < 1e-6);
        assert_eq!(p.undriven(), 1);
    }
}
