//! The planner's inputs: the one place every cycle's time, laser value and rope
//! length are checked ([`Inputs::sanitize`]), and what the planner keeps of them
//! from one cycle to the next (the clock and the laser).
//!
//! - **Clock**: time never runs backwards, and a non-finite reading means no time
//!   passes (the last cycle's time; 0 before the first): the same rule for `step`,
//!   `stop` and `halt`.
//! - **Laser**: a non-finite value is no value (the laser switches wait; after
//!   `POSITION_LOSS_STOP_S` the move stops); a value's stamp is its first arrival,
//!   never after now (`estimate::sample`: the fresh-sample rule).
//! - **Rope length**: a non-finite or non-positive value is no value (the last good
//!   one stays in use).

use super::LaserSample;
use crate::planner::estimate::{LaserAge, SeenLaser};

/// The controller's clock as the planner saw it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Clock {
    /// The last cycle's (monotonic) time, s; `None` before the first.
    pub last_now_s: Option<f64>,
    /// Smoothed control cycle, s (0 until measured).
    pub cycle_s: f64,
    /// The last cycle's speed reference, m/s (the sway model's acceleration input).
    pub last_speed_mps: f64,
}

/// The laser as the planner saw it.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LaserInput {
    /// target − position at the last finite laser value, m.
    pub last_remaining_m: f64,
    /// Since when the laser has been missing during a move, s.
    pub position_lost_since_s: Option<f64>,
    pub laser_age: LaserAge,
    /// This cycle's laser value as a time sample: (its stamp, travelled along the
    /// move), s and m; `None` without a finite value or a plan.
    pub laser_sample: Option<(f64, f64)>,
    /// The same value stamped when it landed, whichever the profile (the laser
    /// sway needs the true timing: a cycle that reads a value up to a link period
    /// late would be noise of `v·age` to it).
    pub landed_sample: Option<(f64, f64)>,
}

impl Clock {
    /// This cycle's time by the clock rule (module docs), s.
    pub(super) fn read(&self, now_s: f64) -> f64 {
        crate::planner::monotonic_now(self.last_now_s, now_s)
    }
}

/// One cycle's inputs, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Inputs {
    /// Monotonic time, s.
    pub now_s: f64,
    /// The laser value with its stamp and age, when it is finite.
    pub laser: Option<(f64, SeenLaser)>,
    /// The rope length, when finite and > 0, m.
    pub rope_m: Option<f64>,
}

impl Inputs {
    /// Check one cycle's raw inputs (module docs), feeding the laser's stamp keeper.
    #[inline]
    pub(super) fn sanitize(
        clock: &Clock,
        laser_input: &mut LaserInput,
        now_s: f64,
        laser: LaserSample,
        rope_length_m: f64,
    ) -> Self {
        let now_s = clock.read(now_s);
        let seen = laser_input
            .laser_age
            .observe(now_s, laser.position_m, laser.stamp_s);
        Self {
            now_s,
            laser: laser
                .position_m
                .is_finite()
                .then_some((laser.position_m, seen)),
            rope_m: (rope_length_m.is_finite() && rope_length_m > 0.0).then_some(rope_length_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::testsim::commissioned_params;
    use crate::planner::{Planner, SpeedController, Stage};
    use crate::test_support::move_to;

    #[test]
    fn sanitize_applies_one_rule_to_each_input() {
        let mut clock = Clock::default();
        let mut laser = LaserInput::default();
        let raw = |x: f64| LaserSample::read_at(x, 1.0);
        let i = Inputs::sanitize(&clock, &mut laser, f64::NAN, raw(2.0), 4.0);
        assert_eq!((i.now_s, i.rope_m), (0.0, Some(4.0)), "no clock yet: 0");
        clock.last_now_s = Some(5.0);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 4.0] {
            let i = Inputs::sanitize(&clock, &mut laser, bad, raw(2.0), 4.0);
            assert_eq!(i.now_s, 5.0, "{bad}: no time passes");
        }
        for bad in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
            let i = Inputs::sanitize(&clock, &mut laser, 6.0, raw(2.0), bad);
            assert_eq!(i.rope_m, None, "rope {bad}");
        }
        let i = Inputs::sanitize(&clock, &mut laser, 6.0, raw(f64::NAN), 4.0);
        assert!(i.laser.is_none());
        let i = Inputs::sanitize(&clock, &mut laser, 6.0, raw(2.5), 4.0);
        let (x, seen) = i.laser.expect("finite");
        assert_eq!(x, 2.5);
        assert!(seen.stamp_s <= 6.0);
    }

    /// `stop` follows the step's clock rule: a non-finite time stops at the last
    /// cycle's time instead of being ignored.
    #[test]
    fn a_stop_with_a_non_finite_time_still_stops() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
            p.start_move(move_to(8.0, 4.0)).unwrap();
            let (mut t, mut x) = (0.0, 0.0);
            while t < 6.0 {
                x += p.step(t, x, 4.0).speed_ref_mps * 0.01;
                t += 0.01;
            }
            p.stop(bad);
            assert_eq!(p.stage(), Stage::Stopping, "{bad}");
        }
    }
}
