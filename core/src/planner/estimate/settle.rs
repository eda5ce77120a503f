//! Standstill detection from the laser after the reference reached 0.
//!
//! The axis keeps moving after stage 5 ends (dead time, lag, brake slide), so the
//! braking distance is taken only once the laser stands still: consecutive blocks of
//! [`BLOCK_S`] whose means differ by at most [`STILL_M`]. Bounded: after
//! [`SETTLE_LIMIT_S`] without standstill there is no measurement. O(1) per sample.

/// Averaging block, s.
pub const BLOCK_S: f64 = 0.2;
/// Largest change of the block mean between two blocks at standstill, m (about 3 σ
/// of the difference of two 20-sample means of a 0.5 mm-noise laser; a trolley still
/// moving at 2.5 mm/s is not "still").
pub const STILL_M: f64 = 0.0005;
/// Longest observation after the reference reached 0, s.
pub const SETTLE_LIMIT_S: f64 = 3.0;
/// Fewest samples a block needs to count.
const MIN_BLOCK_SAMPLES: u32 = 5;

/// What the detector concluded so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Settle {
    /// Still watching.
    Watching,
    /// At rest at this position (mean of the last block), m.
    Still(f64),
    /// No standstill within the limit (or a broken clock).
    GaveUp,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandstillDetector {
    start_s: f64,
    block_start_s: f64,
    sum_m: f64,
    n: u32,
    previous_mean_m: Option<f64>,
    state: Settle,
}

impl StandstillDetector {
    /// Start watching at `now_s` (when the reference reached 0).
    pub fn new(now_s: f64) -> Self {
        Self {
            start_s: now_s,
            block_start_s: now_s,
            sum_m: 0.0,
            n: 0,
            previous_mean_m: None,
            state: Settle::Watching,
        }
    }

    pub fn state(&self) -> Settle {
        self.state
    }

    /// Feed one reading (non-finite readings are skipped, time still counts).
    pub fn observe(&mut self, now_s: f64, position_m: f64) -> Settle {
        if self.state != Settle::Watching {
            return self.state;
        }
        if !now_s.is_finite() || now_s - self.start_s > SETTLE_LIMIT_S {
            self.state = Settle::GaveUp;
            return self.state;
        }
        if position_m.is_finite() {
            self.sum_m += position_m;
            self.n += 1;
        }
        if now_s - self.block_start_s >= BLOCK_S {
            if self.n >= MIN_BLOCK_SAMPLES {
                let mean = self.sum_m / f64::from(self.n);
                if self
                    .previous_mean_m
                    .is_some_and(|p| (mean - p).abs() <= STILL_M)
                {
                    self.state = Settle::Still(mean);
                    return self.state;
                }
                self.previous_mean_m = Some(mean);
            } else {
                self.previous_mean_m = None;
            }
            self.block_start_s = now_s;
            self.sum_m = 0.0;
            self.n = 0;
        }
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_for_the_slide_to_end_then_reports_the_rest_position() {
        let mut d = StandstillDetector::new(0.0);
        let mut t = 0.0;
        let mut result = Settle::Watching;
        // Moves at 0.05 m/s decaying for 0.5 s, then still at 0.0123 m (+ noise).
        while result == Settle::Watching {
            t += 0.01;
            let x = if t < 0.5 {
                0.0123 - 0.05 * (0.5 - t) * (0.5 - t)
            } else {
                0.0123
            };
            let noise = 3e-4 * ((t * 1000.0) as i64 % 7 - 3) as f64 / 3.0;
            result = d.observe(t, x + noise);
        }
        let Settle::Still(x) = result else {
            panic!("{result:?}")
        };
        assert!((x - 0.0123).abs() < 3e-4, "{x}");
        assert!(t > 0.5 && t < 1.2, "{t}");
    }

    #[test]
    fn a_trolley_that_keeps_moving_gives_up() {
        let mut d = StandstillDetector::new(1.0);
        let mut t = 1.0;
        while d.state() == Settle::Watching {
            t += 0.01;
            d.observe(t, 0.01 * t);
        }
        assert_eq!(d.state(), Settle::GaveUp);
        assert!(t > 1.0 + SETTLE_LIMIT_S);
    }

    #[test]
    fn no_laser_gives_up() {
        let mut d = StandstillDetector::new(0.0);
        for i in 0..400 {
            d.observe(i as f64 * 0.01, f64::NAN);
        }
        assert_eq!(d.state(), Settle::GaveUp);
    }
}
