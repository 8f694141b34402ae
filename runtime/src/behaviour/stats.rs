//! Statistics of a parameter track as a viewer sees them (for the tests and the docs'
//! figures): blinks, saccades, RMS.

/// Blinks in a lid track sampled at `rate` Hz (closures past 50 %): their count and their
/// durations above 5 % closure, seconds.
pub fn blinks(lid: &[f64], rate: f64) -> (usize, Vec<f64>) {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &v) in lid.iter().enumerate() {
        match (start, v > 0.05) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                if lid[s..i].iter().cloned().fold(0.0, f64::max) > 0.5 {
                    out.push((i - s) as f64 / rate);
                }
                start = None;
            }
            _ => {}
        }
    }
    (out.len(), out)
}

/// Saccades in a gaze track (degrees, sampled at `rate` Hz): runs with angular speed above
/// `speed` °/s; their amplitudes, degrees.
pub fn saccades(yaw: &[f64], pitch: &[f64], rate: f64, speed: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for i in 1..yaw.len() {
        let v = (yaw[i] - yaw[i - 1]).hypot(pitch[i] - pitch[i - 1]) * rate;
        match (start, v > speed) {
            (None, true) => start = Some(i - 1),
            (Some(s), false) => {
                out.push((yaw[i - 1] - yaw[s]).hypot(pitch[i - 1] - pitch[s]));
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Root mean square about the mean.
pub fn rms(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}
