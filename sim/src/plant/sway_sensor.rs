//! The sway sensor: a camera on the trolley that tracks a reflector on the hook
//! (Siemens CenSOR-like). It samples the load's horizontal offset from the point
//! below the trolley, `l·sin θ`, every `period_s`, adds uniform noise of ±`noise_m`,
//! and hands the value to the PLC `latency_s` later with a new sample counter.
//! Fault injection: a frozen counter (the sensor stops) and NaN readings.

use std::collections::VecDeque;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One simulated sway sensor.
#[derive(Debug, Clone)]
pub(super) struct SwaySensor {
    period_s: f64,
    latency_s: f64,
    noise_m: f64,
    next_sample_s: f64,
    /// Samples taken and not yet handed over: (when, value).
    in_flight: VecDeque<(f64, f64)>,
    value_m: f64,
    seq: u16,
    /// The counter stops until this time.
    frozen_until_s: f64,
    /// Readings are NaN until this time.
    nan_until_s: f64,
}

impl SwaySensor {
    pub(super) fn new(period_s: f64, latency_s: f64, noise_m: f64) -> Self {
        Self {
            period_s,
            latency_s,
            noise_m,
            next_sample_s: 0.0,
            in_flight: VecDeque::new(),
            value_m: f64::NAN,
            seq: 0,
            frozen_until_s: f64::NEG_INFINITY,
            nan_until_s: f64::NEG_INFINITY,
        }
    }

    /// Time `t_s` reached with the load at `offset_m` from below the trolley.
    pub(super) fn advance(&mut self, t_s: f64, offset_m: f64, rng: &mut ChaCha8Rng) {
        while self.next_sample_s <= t_s + 1e-9 {
            let noise = if self.noise_m > 0.0 {
                rng.random_range(-self.noise_m..=self.noise_m)
            } else {
                0.0
            };
            let v = if t_s < self.nan_until_s {
                f64::NAN
            } else {
                offset_m + noise
            };
            self.in_flight
                .push_back((self.next_sample_s + self.latency_s, v));
            self.next_sample_s += self.period_s;
        }
        while let Some(&(at, v)) = self.in_flight.front() {
            if at > t_s + 1e-9 {
                break;
            }
            self.in_flight.pop_front();
            if t_s >= self.frozen_until_s {
                self.value_m = v;
                self.seq = self.seq.wrapping_add(1);
            }
        }
    }

    /// What the PLC reads: the last value handed over and its counter.
    pub(super) fn reading(&self) -> (f64, u16) {
        (self.value_m, self.seq)
    }

    pub(super) fn freeze_until(&mut self, t_s: f64) {
        self.frozen_until_s = t_s;
    }

    pub(super) fn nan_until(&mut self, t_s: f64) {
        self.nan_until_s = t_s;
    }
}
