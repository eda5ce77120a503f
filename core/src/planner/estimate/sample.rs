//! Which laser value is a new sample, and when it was taken.
//!
//! **The fresh-sample rule** ([`Fresh`]): a value is a new sample when it is finite
//! and differs from the last value taken; the same value again is the same sample
//! (a PLC forwards the laser on its own cycle and rewrites its last value). Every
//! fit over laser readings applies it to the readings it takes, and [`LaserAge`]
//! applies it to every reading for its stamp and age.
//!
//! **The stamp and the age** ([`LaserAge`]), for the laser switches (2→3 in the
//! cruise, 4→5 in the creep) and every time sample of the move:
//!
//! A value stands for where the trolley was when it arrived: its stamp
//! (`planner::LaserSample`; the daemon stamps it with the arrival of the
//! Modbus write that brought it). A PLC forwards the laser on its own cycle, and a PLC
//! or a loopback link under load delivers late now and then: the planner then reads
//! the same value for several cycles while the trolley moves on. A value read again
//! unchanged is the same sample and keeps the stamp of its *first* arrival (a PLC that
//! rewrites the laser's last value because the laser is slower than its scan sends no
//! new sample either).
//!
//! The delay fits ([`super::ramp`]) take (stamp, value) samples, so the delay
//! they learn runs from a reference change to the laser value *arriving* (the drive's
//! delay plus the laser's and the PLC's scan-to-write latency), however the PLC's clock
//! and the controller's are phased. The switches compensate that delay from `now_s`,
//! so they must take the position extrapolated to `now_s`: during the two
//! constant-speed stages whose end is taken from the laser, a value is moved on by the
//! trolley's speed (the stage's reference × the measured speed ratio) for its age
//! `now_s − stamp`, for at most [`MAX_EXTRAPOLATION_S`]: beyond that the value is held
//! (a stuck laser is the shell's to fault). Taken as it is, a value one cycle staler
//! than usual at the crossing would delay the switch by that cycle (10 mm at 1 m/s
//! before the 2→3 switch, which shortens the creep by 0.1 s and leaves ≈ 0.15° at rope
//! 4 m). Stamped with the reading cycle (no arrival stamp), a new value's age is 0 and
//! only a repeat is moved on, by the time since it was first read.
//!
//! The `direct` profile is left on the reading cycle's time: its switch and warp take
//! the value as it is (no age compensation), so its samples reach the fits stamped
//! with the reading cycle too (the planner's step), and the delay it
//! learns runs to the value being read, the frame its predictions use.

/// Longest a laser value is moved on, s.
pub const MAX_EXTRAPOLATION_S: f64 = 0.1;

/// The fresh-sample rule: a finite value that differs from the last one taken is a
/// new sample (module docs). Each fit keeps its own, over the readings it takes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Fresh {
    last: Option<f64>,
}

impl Fresh {
    /// `x` is finite and not the last value taken.
    pub fn is_fresh(&self, x: f64) -> bool {
        x.is_finite() && self.last != Some(x)
    }

    /// `x` was taken: the same value again is no new sample.
    pub fn take(&mut self, x: f64) {
        self.last = Some(x);
    }

    /// Nothing was taken (a missing value): the next finite value is new.
    pub fn forget(&mut self) {
        self.last = None;
    }
}

/// The last distinct laser value and the stamp of its first arrival.
#[derive(Debug, Clone, Copy, Default)]
pub struct LaserAge {
    fresh: Fresh,
    /// The stamp of the last value taken, s.
    stamp_s: Option<f64>,
}

/// This cycle's laser value as the planner takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenLaser {
    /// The value's stamp: its first arrival, never after `now_s`, never before the
    /// previous value's, s.
    pub stamp_s: f64,
    /// `now_s − stamp_s`, capped at [`MAX_EXTRAPOLATION_S`], s.
    pub age_s: f64,
    /// A new sample by the fresh-sample rule (finite, not the last value again).
    pub fresh: bool,
}

impl LaserAge {
    /// Feed this cycle's reading `x` stamped `stamp_s` (`now_s` monotonic). A
    /// non-finite or future stamp counts as `now_s`; a missing (non-finite) value is
    /// no value: the next one is new.
    pub fn observe(&mut self, now_s: f64, x: f64, stamp_s: f64) -> SeenLaser {
        let fresh = self.fresh.is_fresh(x);
        let stamp_s = match self.stamp_s {
            Some(t) if x.is_finite() && !fresh => t,
            last => {
                let floor = last.unwrap_or(f64::NEG_INFINITY);
                let s = if stamp_s.is_finite() {
                    stamp_s.clamp(floor.min(now_s), now_s)
                } else {
                    now_s
                };
                if x.is_finite() {
                    self.fresh.take(x);
                    self.stamp_s = Some(s);
                } else {
                    self.fresh.forget();
                    self.stamp_s = None;
                }
                s
            }
        };
        SeenLaser {
            stamp_s,
            age_s: (now_s - stamp_s).clamp(0.0, MAX_EXTRAPOLATION_S),
            fresh,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(a: &mut LaserAge, now_s: f64, x: f64) -> f64 {
        a.observe(now_s, x, now_s).age_s
    }

    #[test]
    fn the_fresh_rule_takes_a_value_once_and_never_a_missing_one() {
        let mut f = Fresh::default();
        assert!(f.is_fresh(1.0));
        f.take(1.0);
        assert!(!f.is_fresh(1.0) && f.is_fresh(1.001));
        assert!(!f.is_fresh(f64::NAN) && !f.is_fresh(f64::INFINITY));
        f.forget();
        assert!(f.is_fresh(1.0));
    }

    #[test]
    fn a_repeated_value_ages_until_a_new_one_comes_and_the_age_is_capped() {
        let mut a = LaserAge::default();
        assert_eq!(read(&mut a, 0.0, 1.0), 0.0);
        assert!((read(&mut a, 0.01, 1.0) - 0.01).abs() < 1e-12);
        assert!((read(&mut a, 0.03, 1.0) - 0.03).abs() < 1e-12);
        assert_eq!(read(&mut a, 0.04, 1.001), 0.0);
        assert_eq!(read(&mut a, 5.0, 1.001), MAX_EXTRAPOLATION_S);
        // A missing value is no value: the next one counts as new.
        assert_eq!(read(&mut a, 5.01, f64::NAN), 0.0);
        assert_eq!(read(&mut a, 5.02, 1.001), 0.0);
    }

    #[test]
    fn a_repeated_value_keeps_its_first_stamp_and_bad_stamps_are_now() {
        let mut a = LaserAge::default();
        let seen = a.observe(1.0, 2.0, 0.994);
        assert!(seen.fresh);
        assert!((seen.stamp_s - 0.994).abs() < 1e-12);
        assert!((seen.age_s - 0.006).abs() < 1e-12);
        // Rewritten later (a newer stamp), the same value is the same sample.
        let seen = a.observe(1.01, 2.0, 1.004);
        assert!(!seen.fresh);
        assert!((seen.stamp_s - 0.994).abs() < 1e-12);
        assert!((seen.age_s - 0.016).abs() < 1e-12);
        // A stamp in the future, or none, is the reading cycle's.
        assert_eq!(a.observe(1.02, 2.01, 1.5).stamp_s, 1.02);
        assert_eq!(a.observe(1.03, 2.02, f64::NAN).stamp_s, 1.03);
        // Never before the previous value's stamp (stamps only move forward).
        assert_eq!(a.observe(1.04, 2.03, 0.5).stamp_s, 1.03);
        assert_eq!(a.observe(1.05, 2.04, 1.045).stamp_s, 1.045);
    }
}
