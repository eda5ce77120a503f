//! The laser value's staleness, for the laser switches (2→3 in the cruise, 4→5 in
//! the creep).
//!
//! A PLC forwards the laser on its own cycle, and a PLC or a loopback link under
//! load delivers late now and then: the planner then reads the same value for
//! several cycles while the trolley moves on. Taken as it is, a value that is one
//! cycle staler than usual at the crossing delays the switch by that cycle (10 mm
//! at 1 m/s before the 2→3 switch, which shortens the creep by 0.1 s and leaves
//! ≈ 0.15° at rope 4 m); a PLC cycle 100 ms late, 1 s of creep. So during the two
//! constant-speed stages whose end is taken from the laser, a repeated value is
//! moved on by the trolley's speed (the stage's reference × the measured speed
//! ratio) for the time since it first appeared, for at most
//! [`MAX_EXTRAPOLATION_S`]: beyond that the value is held (a stuck laser is the
//! shell's to fault). The position a value stands for is then the one at its first
//! appearance, which is also how the delay fits take it (they skip repeats), so
//! the learned delay and the switch agree on the laser's age.

/// Longest a repeated laser value is moved on, s.
pub const MAX_EXTRAPOLATION_S: f64 = 0.1;

/// The last distinct laser value and when it first appeared.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LaserAge {
    last: Option<(f64, f64)>,
}

impl LaserAge {
    /// Feed this cycle's reading; returns how long it has been read unchanged, s
    /// (0 for a new value), capped at [`MAX_EXTRAPOLATION_S`].
    pub(super) fn observe(&mut self, now_s: f64, position_m: f64) -> f64 {
        match self.last {
            Some((x, t)) if x == position_m => (now_s - t).clamp(0.0, MAX_EXTRAPOLATION_S),
            _ => {
                self.last = position_m.is_finite().then_some((position_m, now_s));
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_value_ages_until_a_new_one_comes_and_the_age_is_capped() {
        let mut a = LaserAge::default();
        assert_eq!(a.observe(0.0, 1.0), 0.0);
        assert!((a.observe(0.01, 1.0) - 0.01).abs() < 1e-12);
        assert!((a.observe(0.03, 1.0) - 0.03).abs() < 1e-12);
        assert_eq!(a.observe(0.04, 1.001), 0.0);
        assert_eq!(a.observe(5.0, 1.001), MAX_EXTRAPOLATION_S);
        // A missing value is no value: the next one counts as new.
        assert_eq!(a.observe(5.01, f64::NAN), 0.0);
        assert_eq!(a.observe(5.02, 1.001), 0.0);
    }
}
