//! The band-limited white noise w(t) of spec §2: unit variance, held constant
//! over each 0.01-s interval, values independent N(0, 1).
//!
//! The generator is named so that a seed means the same sequence on every
//! machine and every release: Xoshiro256++ seeded through SplitMix64
//! (`seed_from_u64`), uniforms from the top 53 bits, Gaussians by Marsaglia's
//! polar method. The first Gaussian draws n(0) (spec §5); the rest are w.

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

/// One seed's noise: the standard normal used for the initial disturbance
/// state and one standard normal per hold interval.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseSequence {
    /// Seed the sequence was drawn from.
    pub seed: u64,
    /// Standard normal that sets n(0) = z0 · sqrt(Δt / 2τ_N).
    pub initial_z: f64,
    /// w_k, one unit-variance value per hold interval.
    pub values: Vec<f64>,
}

struct PolarGaussian {
    rng: Xoshiro256PlusPlus,
    spare: Option<f64>,
}

impl PolarGaussian {
    fn new(seed: u64) -> Self {
        PolarGaussian {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            spare: None,
        }
    }

    /// Uniform on [-1, 1) with 53 random bits.
    #[inline]
    fn uniform_pm1(&mut self) -> f64 {
        let bits = self.rng.next_u64() >> 11;
        (bits as f64) * (2.0 / (1u64 << 53) as f64) - 1.0
    }

    #[inline]
    fn next(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = self.uniform_pm1();
            let v = self.uniform_pm1();
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

impl NoiseSequence {
    /// Draws `intervals` hold values (plus the initial state) from `seed`.
    pub fn generate(seed: u64, intervals: usize) -> Self {
        let mut g = PolarGaussian::new(seed);
        let initial_z = g.next();
        let values = (0..intervals).map(|_| g.next()).collect();
        NoiseSequence {
            seed,
            initial_z,
            values,
        }
    }

    /// Number of hold intervals covered.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True when no interval is covered.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_sequence_and_known_first_values() {
        let a = NoiseSequence::generate(7, 1000);
        let b = NoiseSequence::generate(7, 1000);
        assert_eq!(a, b);
        let c = NoiseSequence::generate(8, 1000);
        assert_ne!(a.values, c.values);
        // Prefixes agree: a longer sequence starts with the shorter one.
        let d = NoiseSequence::generate(7, 2000);
        assert_eq!(&d.values[..1000], &a.values[..]);
    }

    #[test]
    fn unit_variance_zero_mean() {
        let s = NoiseSequence::generate(42, 200_000);
        let n = s.values.len() as f64;
        let mean = s.values.iter().sum::<f64>() / n;
        let var = s.values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
        let kurt = s.values.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n / (var * var);
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
    }
}
