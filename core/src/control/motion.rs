//! Does the axis follow its speed reference? Pure (fault 11).
//!
//! The most common commissioning mistake is a drive or a laser wired with the
//! wrong sign: the reference says "towards larger positions" and the laser
//! falls. Position checks alone (faults 2 and 3) see a plausible, changing
//! value and let the axis run into the end stop. Two checks, every cycle the
//! daemon commands the axis, in every mode and profile:
//! - **direction**: once the reference has a sign (|ref| ≥ `v_min`/2), the laser
//!   may fall back from the furthest point it reached in that direction by at
//!   most [`AGAINST_LIMIT_M`]. A reversal of the reference starts afresh after
//!   [`REVERSAL_GRACE_S`] plus twice the drive delay: the delay and the lag carry
//!   the axis on the old way, decimetres after a fast joystick reversal on a slow
//!   drive.
//! - **runaway**: the laser's speed over [`SPEED_WINDOW_S`] (from the values'
//!   arrival stamps) may exceed the largest |reference| of the last
//!   [`REF_HISTORY_S`] (plus twice the drive delay) by at most
//!   [`RUNAWAY_FACTOR`]× + [`RUNAWAY_MARGIN_MPS`]: a setpoint scaled ten times
//!   too high, or a drive that runs on its own.
//!
//! The measured speed is also what the limit guard predicts a stop from
//! ([`super::stopping`]), so a wrong-sign axis heading for a limit is stopped in time.

use super::fault::{Fault, FaultCode};
use crate::planner::LaserSample;

/// Travel against the reference's sign that latches fault 11, m. Far above the
/// laser noise and the few centimetres the drive delay carries an axis the old
/// way when the reference reverses; well below the 0.3 m an integrator allows.
pub const AGAINST_LIMIT_M: f64 = 0.1;
/// Laser speed measured over at least this span of arrival stamps, s.
pub const SPEED_WINDOW_S: f64 = 0.2;
/// Faster than this many times the largest recent reference is a runaway.
pub const RUNAWAY_FACTOR: f64 = 1.25;
/// ... plus this margin, m/s (noise, slip, the drive's overshoot at low speed).
pub const RUNAWAY_MARGIN_MPS: f64 = 0.05;
/// The reference history the laser speed is compared with, s (plus twice the
/// drive delay: the laser shows the reference that much later).
pub const REF_HISTORY_S: f64 = 1.0;

/// After the reference reverses, the check waits this long (plus twice the
/// drive delay) for the axis to turn before it measures again, s.
pub const REVERSAL_GRACE_S: f64 = 1.0;

/// Laser samples kept (new values only; 0.64 s at a 10 ms exchange).
const SAMPLES: usize = 64;
/// Reference history buckets.
const BUCKETS: usize = 32;
const BUCKET_S: f64 = 0.1;

#[derive(Debug, Clone)]
pub struct MotionCheck {
    /// Reference magnitude that gives it a sign, m/s (`v_min`/2).
    arm_mps: f64,
    /// Drive delay, s (lengthens the reference history).
    delay_s: f64,
    noise_m: f64,
    /// Ring of (stamp, position) of new laser values.
    samples: [(f64, f64); SAMPLES],
    len: usize,
    head: usize,
    /// Ring of (bucket index, max |reference|).
    refs: [(i64, f64); BUCKETS],
    /// The reference's sign (+1/−1; 0 none yet) and the furthest point reached
    /// along it (sign × position), m.
    sign: f64,
    peak_m: f64,
    /// Until then the furthest point follows the laser (a reversal's coast), s.
    grace_until_s: f64,
}

impl MotionCheck {
    pub fn new(v_min_mps: f64, delay_s: f64, noise_m: f64) -> Self {
        Self {
            arm_mps: 0.5 * v_min_mps,
            delay_s,
            noise_m,
            samples: [(0.0, 0.0); SAMPLES],
            len: 0,
            head: 0,
            refs: [(i64::MIN, 0.0); BUCKETS],
            sign: 0.0,
            peak_m: 0.0,
            grace_until_s: f64::NEG_INFINITY,
        }
    }

    /// Forget everything (the axis is at standstill: the daemon does not command it).
    pub fn reset(&mut self) {
        self.len = 0;
        self.head = 0;
        self.refs = [(i64::MIN, 0.0); BUCKETS];
        self.sign = 0.0;
        self.grace_until_s = f64::NEG_INFINITY;
    }

    /// The laser's speed over the last [`SPEED_WINDOW_S`] of arrival stamps, m/s;
    /// `None` until that span has been seen.
    pub fn measured_speed_mps(&self) -> Option<f64> {
        let (t_new, p_new) = self.sample(0)?;
        (1..self.len)
            .filter_map(|i| self.sample(i))
            .find(|(t, _)| t_new - t >= SPEED_WINDOW_S)
            .map(|(t, p)| (p_new - p) / (t_new - t))
    }

    /// One cycle while the daemon commands the axis. `speed_ref_mps` is the
    /// reference the drive has (published last cycle); a laser value that is not
    /// finite is skipped (faults 2 and 3 are the supervisor's).
    pub fn check(
        &mut self,
        now_s: f64,
        laser: LaserSample,
        speed_ref_mps: f64,
    ) -> Result<(), Fault> {
        if now_s.is_finite() && speed_ref_mps.is_finite() {
            self.record_ref(now_s, speed_ref_mps.abs());
        }
        let p = laser.position_m;
        if !p.is_finite() {
            return Ok(());
        }
        if laser.stamp_s.is_finite() && self.sample(0).is_none_or(|(_, last)| last != p) {
            self.push(laser.stamp_s, p);
        }
        let fault = |speed: Option<f64>| Fault {
            code: FaultCode::MotionAgainstReference,
            value: speed.unwrap_or(0.0),
        };
        // Direction.
        if speed_ref_mps.is_finite() && speed_ref_mps.abs() >= self.arm_mps {
            let s = speed_ref_mps.signum();
            if s != self.sign {
                if self.sign != 0.0 && now_s.is_finite() {
                    self.grace_until_s = now_s + REVERSAL_GRACE_S + 2.0 * self.delay_s;
                }
                self.sign = s;
                self.peak_m = s * p;
            }
        }
        if self.sign != 0.0 {
            self.peak_m = if now_s < self.grace_until_s {
                self.sign * p
            } else {
                self.peak_m.max(self.sign * p)
            };
            if self.peak_m - self.sign * p > AGAINST_LIMIT_M {
                return Err(fault(self.measured_speed_mps()));
            }
        }
        // Runaway.
        if let (Some(v), Some((t_new, _))) = (self.measured_speed_mps(), self.sample(0)) {
            let span_s = self.window_span_s(t_new);
            let allowed = RUNAWAY_FACTOR * self.max_ref_mps(now_s)
                + RUNAWAY_MARGIN_MPS
                + 2.0 * self.noise_m / span_s.max(SPEED_WINDOW_S);
            if v.abs() > allowed {
                return Err(fault(Some(v)));
            }
        }
        Ok(())
    }

    fn window_span_s(&self, t_new: f64) -> f64 {
        (1..self.len)
            .filter_map(|i| self.sample(i))
            .map(|(t, _)| t_new - t)
            .find(|dt| *dt >= SPEED_WINDOW_S)
            .unwrap_or(SPEED_WINDOW_S)
    }

    /// The `i`-th newest sample.
    fn sample(&self, i: usize) -> Option<(f64, f64)> {
        (i < self.len).then(|| self.samples[(self.head + SAMPLES - 1 - i) % SAMPLES])
    }

    fn push(&mut self, stamp_s: f64, position_m: f64) {
        self.samples[self.head] = (stamp_s, position_m);
        self.head = (self.head + 1) % SAMPLES;
        self.len = (self.len + 1).min(SAMPLES);
    }

    fn bucket(now_s: f64) -> i64 {
        // Saturating: an absurd clock only ages the history.
        (now_s / BUCKET_S).floor() as i64
    }

    fn record_ref(&mut self, now_s: f64, magnitude_mps: f64) {
        let b = Self::bucket(now_s);
        let slot = &mut self.refs[b.rem_euclid(BUCKETS as i64) as usize];
        if slot.0 == b {
            slot.1 = slot.1.max(magnitude_mps);
        } else {
            *slot = (b, magnitude_mps);
        }
    }

    /// Largest |reference| of the history window, m/s.
    fn max_ref_mps(&self, now_s: f64) -> f64 {
        let span_s = (REF_HISTORY_S + 2.0 * self.delay_s).min(BUCKET_S * (BUCKETS - 1) as f64);
        let oldest = Self::bucket(now_s - span_s);
        self.refs
            .iter()
            .filter(|(b, _)| *b >= oldest)
            .map(|(_, v)| *v)
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.01;

    fn check() -> MotionCheck {
        MotionCheck::new(0.1, 0.15, 0.005)
    }

    /// A drive that follows `sign` × the reference after `delay_s`, the reference
    /// ramping at `accel` to `v`; returns the travel against the reference when
    /// the check faults (or `None`).
    fn run(sign: f64, scale: f64, v: f64, accel: f64, delay_s: f64) -> Option<(f64, Fault)> {
        let mut c = check();
        let mut x = 1.0;
        let mut history = Vec::new();
        for i in 0..1500 {
            let t = i as f64 * DT;
            let r = (accel * t).min(v);
            history.push(r);
            let lag = (delay_s / DT) as usize;
            let drive = if i >= lag { history[i - lag] } else { 0.0 };
            x += sign * scale * drive * DT;
            if let Err(f) = c.check(t, LaserSample::read_at(x, t), r) {
                return Some((1.0 - x, f));
            }
        }
        None
    }

    #[test]
    fn an_axis_that_follows_its_reference_never_faults() {
        assert_eq!(run(1.0, 1.0, 1.0, 0.25, 0.25), None);
        assert_eq!(run(1.0, 1.0, 0.1, 0.25, 0.25), None);
        // 3 % slip either way.
        assert_eq!(run(1.0, 1.03, 1.0, 0.5, 0.15), None);
    }

    #[test]
    fn a_wrong_sign_faults_within_the_against_limit() {
        for (v, accel) in [(1.0, 0.25), (0.1, 0.25), (1.0, 1.0)] {
            let (against_m, f) = run(-1.0, 1.0, v, accel, 0.15).expect("faults");
            assert_eq!(f.code, FaultCode::MotionAgainstReference);
            assert!(against_m <= AGAINST_LIMIT_M + 0.02, "{against_m}");
            assert!(
                f.value < 0.0,
                "the measured speed shows the sign: {}",
                f.value
            );
        }
    }

    #[test]
    fn a_setpoint_scaled_too_high_is_a_runaway() {
        let (_, f) = run(1.0, 3.0, 0.1, 0.25, 0.15).expect("faults");
        assert_eq!(f.code, FaultCode::MotionAgainstReference);
        assert!(f.value > 0.2, "{}", f.value);
    }

    /// A reference at `v` that reverses at 4 s through 0 to `-v` at `accel`, to a
    /// drive with `sign`, `dead_cycles` of dead time and a first-order `lag_s`
    /// (0: none): the time of the first fault, if any.
    fn reversal(v: f64, accel: f64, sign: f64, dead_cycles: usize, lag_s: f64) -> Option<f64> {
        let mut c = check();
        let (mut x, mut v_axis) = (5.0, 0.0);
        let mut refs = Vec::new();
        for i in 0..1200 {
            let t = i as f64 * DT;
            let r: f64 = if t < 4.0 {
                v
            } else {
                (v - accel * (t - 4.0)).max(-v)
            };
            refs.push(r);
            let delayed = if i >= dead_cycles {
                refs[i - dead_cycles]
            } else {
                0.0
            };
            v_axis = if lag_s > 0.0 {
                v_axis + (delayed - v_axis) * DT / lag_s
            } else {
                delayed
            };
            x += sign * v_axis * DT;
            if c.check(t, LaserSample::read_at(x, t), r).is_err() {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn a_reversal_of_the_reference_carries_the_axis_on_without_a_fault() {
        // ±0.5 m/s at 0.5 m/s², 0.25 s dead time and a 0.1 s lag.
        assert_eq!(reversal(0.5, 0.5, 1.0, 25, 0.1), None);
    }

    #[test]
    fn a_fast_reversal_on_a_slow_drive_coasts_decimetres_without_a_fault() {
        // ±0.8 m/s at 1 m/s² (a direct axis's a_max); the drive: 0.4 s dead time
        // and a 0.3 s lag against the configured 0.15 s.
        assert_eq!(reversal(0.8, 1.0, 1.0, 40, 0.3), None);
        // The same reversal with the drive's sign wrong is still caught.
        assert!(reversal(0.8, 1.0, -1.0, 0, 0.0).is_some());
    }

    #[test]
    fn the_measured_speed_needs_the_window_and_skips_repeats() {
        let mut c = check();
        c.check(0.0, LaserSample::read_at(1.0, 0.0), 0.0).unwrap();
        assert_eq!(c.measured_speed_mps(), None);
        for i in 1..=30 {
            let t = i as f64 * DT;
            // A PLC that refreshes every third cycle.
            let x = 1.0 + 0.5 * (t / 0.03).floor() * 0.03;
            c.check(t, LaserSample::read_at(x, t - t % 0.03), 0.5)
                .unwrap();
        }
        let v = c.measured_speed_mps().unwrap();
        assert!((v - 0.5).abs() < 0.02, "{v}");
        c.reset();
        assert_eq!(c.measured_speed_mps(), None);
    }

    #[test]
    fn non_finite_inputs_are_skipped() {
        let mut c = check();
        assert_eq!(
            c.check(0.0, LaserSample::read_at(f64::NAN, 0.0), 1.0),
            Ok(())
        );
        assert_eq!(
            c.check(f64::NAN, LaserSample::read_at(1.0, f64::NAN), f64::NAN),
            Ok(())
        );
    }
}
