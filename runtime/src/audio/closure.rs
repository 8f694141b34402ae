//! Acoustic closures in speech audio: the stretches where the vocal tract is closed at the
//! lips (or elsewhere), found from short-time energy alone.
//!
//! A closure frame is one whose energy above ~1 kHz falls far below the utterance's loud
//! frames: the silence of a voiceless stop's closure, the voice bar of a voiced one, or — with
//! a smaller drop but most of the energy at low frequencies — a nasal murmur. The sync test
//! uses these to check the lips against what the listener hears, not against the TTS's own
//! event times.

/// Thresholds of [`find_closures`]; the defaults suit eSpeak NG at 16–48 kHz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosureOptions {
    /// Analysis window, seconds.
    pub window_s: f64,
    /// Hop between windows, seconds.
    pub hop_s: f64,
    /// High-pass corner of the "high band", Hz.
    pub high_hz: f64,
    /// A frame whose high-band level is this far (dB) under the reference is closed.
    pub drop_db: f64,
    /// A frame with a smaller drop (≥ `murmur_drop_db`) is closed when its total level exceeds
    /// its high-band level by at least `murmur_tilt_db` (energy concentrated low: a murmur).
    pub murmur_drop_db: f64,
    /// See `murmur_drop_db`, dB.
    pub murmur_tilt_db: f64,
    /// Shortest closure kept, seconds.
    pub min_s: f64,
}

impl Default for ClosureOptions {
    fn default() -> Self {
        ClosureOptions {
            window_s: 0.010,
            hop_s: 0.005,
            high_hz: 1000.0,
            drop_db: 25.0,
            murmur_drop_db: 15.0,
            murmur_tilt_db: 9.5,
            min_s: 0.015,
        }
    }
}

/// One closure, seconds from the first sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closure {
    /// Start (centre of its first closed window).
    pub start: f64,
    /// End (centre of its last closed window).
    pub end: f64,
    /// Whether the closure is near silence (three quarters of its windows 45 dB under the
    /// reference level):
    /// a voiceless stop's closure or a pause.
    pub silent: bool,
}

impl Closure {
    /// The middle, seconds.
    pub fn middle(&self) -> f64 {
        0.5 * (self.start + self.end)
    }
}

/// Short-time levels: (time of window centre, total dB, high-band dB) per hop.
pub fn levels(samples: &[f32], rate: u32, o: &ClosureOptions) -> Vec<(f64, f64, f64)> {
    let rate_f = f64::from(rate.max(1));
    let win = ((o.window_s * rate_f) as usize).max(1);
    let hop = ((o.hop_s * rate_f) as usize).max(1);
    let high = highpass(samples, rate_f, o.high_hz);
    let db = |v: &[f32]| {
        let e = v.iter().map(|&s| f64::from(s) * f64::from(s)).sum::<f64>() / v.len() as f64;
        10.0 * (e + 1e-12).log10()
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i + win <= samples.len() {
        let t = (i as f64 + win as f64 / 2.0) / rate_f;
        out.push((t, db(&samples[i..i + win]), db(&high[i..i + win])));
        i += hop;
    }
    out
}

/// Finds the closures of mono `samples` at `rate` Hz.
pub fn find_closures(samples: &[f32], rate: u32, o: &ClosureOptions) -> Vec<Closure> {
    let lv = levels(samples, rate, o);
    // Reference: the 90th percentile of the high band over the voiced frames.
    let mut loud: Vec<f64> = lv.iter().filter(|l| l.1 > -60.0).map(|l| l.2).collect();
    if loud.is_empty() {
        return Vec::new();
    }
    loud.sort_by(f64::total_cmp);
    let reference = loud[(loud.len() * 9 / 10).min(loud.len() - 1)];
    let mut total: Vec<f64> = lv.iter().map(|l| l.1).collect();
    total.sort_by(f64::total_cmp);
    let total_ref = total[(total.len() * 9 / 10).min(total.len() - 1)];
    let closed = |l: &(f64, f64, f64)| {
        let drop = reference - l.2;
        drop >= o.drop_db || (drop >= o.murmur_drop_db && l.1 - l.2 >= o.murmur_tilt_db)
    };
    let mut out = Vec::new();
    let mut k = 0;
    while k < lv.len() {
        if !closed(&lv[k]) {
            k += 1;
            continue;
        }
        let mut j = k;
        let mut quiet = 0usize;
        while j < lv.len() && closed(&lv[j]) {
            quiet += usize::from(lv[j].1 < total_ref - 45.0);
            j += 1;
        }
        // Windows straddling the edges see the neighbours: most of the run decides.
        let silent = quiet * 4 >= (j - k) * 3;
        let c = Closure {
            start: lv[k].0,
            end: lv[j - 1].0,
            silent,
        };
        if c.end - c.start + o.hop_s >= o.min_s {
            out.push(c);
        }
        k = j;
    }
    out
}

/// How long before a stop's event its closure may start, seconds.
pub const MAX_STOP_CLOSURE_S: f64 = 0.15;

/// The acoustic closure that ends at the stop event at `t` seconds, if the event is
/// release-aligned: a closure (a strong high-band drop, not a nasal murmur's smaller one)
/// whose last window lies within 30 ms before to 12 ms after `t`. `samples` start at `t0`
/// seconds (a window of the utterance is enough: from 0.3 s before `t` on); the returned
/// times are absolute, the start at most [`MAX_STOP_CLOSURE_S`] before `t`. `None` when the
/// audio before the event is not closed there (the event comes at the start of a voiced
/// closure, or the stop is not audible as a closure).
pub fn closure_before(samples: &[f32], t0: f64, rate: u32, t: f64) -> Option<Closure> {
    let strict = ClosureOptions {
        murmur_drop_db: ClosureOptions::default().drop_db,
        ..Default::default()
    };
    find_closures(samples, rate, &strict)
        .into_iter()
        .map(|c| Closure {
            start: (c.start + t0).max(t - MAX_STOP_CLOSURE_S),
            end: c.end + t0,
            silent: c.silent,
        })
        .filter(|c| c.end >= t - 0.030 && c.end <= t + 0.012 && c.start < c.end)
        .max_by(|a, b| a.end.total_cmp(&b.end))
}

/// Second-order high-pass (RBJ biquad, Q = 1/√2).
fn highpass(x: &[f32], rate: f64, f0: f64) -> Vec<f32> {
    let w = 2.0 * std::f64::consts::PI * (f0 / rate).clamp(1e-4, 0.49);
    let alpha = w.sin() / (2.0 * std::f64::consts::FRAC_1_SQRT_2);
    let c = w.cos();
    let a0 = 1.0 + alpha;
    let (b0, b1, b2) = ((1.0 + c) / 2.0 / a0, -(1.0 + c) / a0, (1.0 + c) / 2.0 / a0);
    let (a1, a2) = (-2.0 * c / a0, (1.0 - alpha) / a0);
    let (mut x1, mut x2, mut y1, mut y2) = (0.0f64, 0.0, 0.0, 0.0);
    x.iter()
        .map(|&v| {
            let v = f64::from(v);
            let y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1, y2, y1) = (x1, v, y1, y);
            y as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A buzz (rich in harmonics) with a silent gap and a low hum (a "murmur").
    #[test]
    fn finds_a_silent_gap_and_a_low_murmur() {
        let rate = 16000u32;
        let mut x = Vec::new();
        let buzz = |i: usize| if (i / 40) % 2 == 0 { 0.3 } else { -0.3 };
        for i in 0..3200 {
            x.push(buzz(i)); // 0.0–0.2 s
        }
        x.extend(std::iter::repeat_n(0.0, 800)); // 0.2–0.25 s silence
        for i in 0..3200 {
            x.push(buzz(i)); // 0.25–0.45
        }
        for i in 0..1600 {
            // 0.45–0.55: 150 Hz sine, no high band
            x.push(0.2 * (i as f32 * 2.0 * std::f32::consts::PI * 150.0 / 16000.0).sin());
        }
        for i in 0..3200 {
            x.push(buzz(i));
        }
        let c = find_closures(&x, rate, &ClosureOptions::default());
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(c[0].silent && (c[0].middle() - 0.225).abs() < 0.01, "{c:?}");
        assert!(!c[1].silent && (c[1].middle() - 0.5).abs() < 0.01, "{c:?}");
        assert!(find_closures(&[], rate, &ClosureOptions::default()).is_empty());
    }
}
