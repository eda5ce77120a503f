//! Laser rangefinder: samples the true position at a fixed rate, adds white noise,
//! quantises to its resolution and holds the value between samples (what the PLC reads).

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Debug, Clone)]
pub(crate) struct Laser {
    period_s: f64,
    resolution_m: f64,
    noise_sigma_m: f64,
    /// Index of the next sample; its time is `next_index * period_s` (no drift).
    next_index: u64,
    value_m: f64,
    samples: u64,
}

impl Laser {
    pub(crate) fn new(rate_hz: f64, resolution_m: f64, noise_sigma_m: f64) -> Self {
        Self {
            period_s: 1.0 / rate_hz,
            resolution_m,
            noise_sigma_m,
            next_index: 0,
            value_m: 0.0,
            samples: 0,
        }
    }

    /// Time of the next sample, s.
    pub(crate) fn next_sample_s(&self) -> f64 {
        self.next_index as f64 * self.period_s
    }

    /// Take the sample due now from the true position.
    pub(crate) fn sample(&mut self, true_position_m: f64, rng: &mut ChaCha8Rng) {
        let noise: f64 = if self.noise_sigma_m > 0.0 {
            let z: f64 = StandardNormal.sample(rng);
            z * self.noise_sigma_m
        } else {
            0.0
        };
        self.value_m = quantise(true_position_m + noise, self.resolution_m);
        self.next_index += 1;
        self.samples += 1;
    }

    pub(crate) fn value_m(&self) -> f64 {
        self.value_m
    }

    pub(crate) fn samples(&self) -> u64 {
        self.samples
    }
}

/// Round to the nearest multiple of `resolution_m` (0 = unchanged).
pub(crate) fn quantise(value_m: f64, resolution_m: f64) -> f64 {
    if resolution_m > 0.0 {
        (value_m / resolution_m).round() * resolution_m
    } else {
        value_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn quantises_to_resolution() {
        assert!((quantise(1.23456, 1e-4) - 1.2346).abs() < 1e-12);
        assert_eq!(quantise(1.23456, 0.0), 1.23456);
    }

    #[test]
    fn sample_times_do_not_drift() {
        let mut l = Laser::new(500.0, 1e-4, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for _ in 0..100_000 {
            l.sample(0.0, &mut rng);
        }
        assert!((l.next_sample_s() - 200.0).abs() < 1e-9);
    }
}
