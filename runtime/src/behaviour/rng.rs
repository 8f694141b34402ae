//! A small deterministic random source of our own: splitmix64 (Steele, Lea & Flood 2014) as
//! a generator and as a hash, so that every draw is a pure function of `(seed, key)` and no
//! state is shared between frames evaluated out of order or in parallel.

/// One splitmix64 step: the mixing function (a bijection on `u64`).
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of a seed and two keys (a stream tag and an index).
pub fn hash(seed: u64, tag: u64, index: u64) -> u64 {
    mix(mix(seed ^ mix(tag)) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// The key of a time in seconds (its bits; the same time always gives the same key).
pub fn time_key(t: f64) -> u64 {
    t.to_bits()
}

/// A splitmix64 generator.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator for `(seed, tag, index)`.
    pub fn new(seed: u64, tag: u64, index: u64) -> Rng {
        Rng(hash(seed, tag, index))
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0.wrapping_sub(0x9E37_79B9_7F4A_7C15))
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// A standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-12);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// A log-normal with the given median and log-standard deviation.
    pub fn lognormal(&mut self, median: f64, sigma: f64) -> f64 {
        median * (sigma * self.normal()).exp()
    }

    /// An exponential with the given mean.
    pub fn exponential(&mut self, mean: f64) -> f64 {
        -mean * (1.0 - self.uniform()).max(1e-12).ln()
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

/// Smooth value noise in about [−1, 1]: uniform values at integer lattice points of `x`,
/// joined by a cubic (C¹) interpolation. `tag` picks an independent stream.
pub fn value_noise(seed: u64, tag: u64, x: f64) -> f64 {
    let i = x.floor();
    let f = x - i;
    let at = |k: f64| {
        let h = hash(seed, tag, (k as i64) as u64);
        (h >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    };
    let s = f * f * (3.0 - 2.0 * f);
    at(i) + (at(i + 1.0) - at(i)) * s
}

/// Pink (1/f) noise: octaves of [`value_noise`] from `f0` Hz doubling `octaves` times, each
/// with the same amplitude (a 1/f spectrum has the same power per octave), scaled so that
/// its RMS is about 1.
pub fn pink(seed: u64, tag: u64, t: f64, f0: f64, octaves: u32) -> f64 {
    let mut sum = 0.0;
    let mut f = f0;
    for k in 0..octaves {
        sum += value_noise(seed, tag.wrapping_mul(31).wrapping_add(u64::from(k)), t * f);
        f *= 2.0;
    }
    // Cubic-interpolated uniform value noise has an RMS of about 0.49 (measured in the
    // tests); independent octaves add in power.
    sum / (0.49 * f64::from(octaves.max(1)).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_pure_functions_of_their_keys() {
        let mut r1 = Rng::new(7, 1, 2);
        let mut r2 = Rng::new(7, 1, 2);
        let mut r3 = Rng::new(8, 1, 2);
        let x: Vec<u64> = (0..8).map(|_| r1.next_u64()).collect();
        let y: Vec<u64> = (0..8).map(|_| r2.next_u64()).collect();
        let z: Vec<u64> = (0..8).map(|_| r3.next_u64()).collect();
        assert_eq!(x, y);
        assert_ne!(x, z);
        let mut r = Rng::new(1, 2, 3);
        let n = 20_000;
        let m: f64 = (0..n).map(|_| r.uniform()).sum::<f64>() / n as f64;
        assert!((m - 0.5).abs() < 0.01, "{m}");
        let v: f64 = (0..n).map(|_| r.normal().powi(2)).sum::<f64>() / n as f64;
        assert!((v - 1.0).abs() < 0.05, "{v}");
    }

    #[test]
    fn pink_noise_has_unit_rms_and_is_smooth() {
        let n = 200_000;
        let rms = ((0..n)
            .map(|i| pink(3, 9, i as f64 * 0.01, 0.05, 5).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        assert!((rms - 1.0).abs() < 0.15, "rms {rms}");
        let step = (pink(3, 9, 10.0, 0.05, 5) - pink(3, 9, 10.001, 0.05, 5)).abs();
        assert!(step < 0.01, "{step}");
    }
}
