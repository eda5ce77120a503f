//! Stopping after a fault and the position-limit guard, pure.
//!
//! A latched fault ramps the published reference to 0 straight away at
//! `fault_decel_mps2` ([`FaultRamp`]): not sway-free, but the shortest stop the
//! drive is asked for, and one an integrator can size pre-limit switches from:
//! the axis runs on for [`stopping_distance_m`] = |v|·τ + v²/(2·a) after the
//! fault, with τ the drive delay (`dead_time_s`) and a the fault deceleration.
//!
//! The [`LimitGuard`] keeps, every cycle and in every mode, the stop a fault
//! ramp begun now would make within `position_limits`: a reference that would
//! carry the axis past a limit is held to the speed from which that ramp stops
//! at the limit ([`LimitGuard::limit_speed`]: a ramp at the fault deceleration,
//! never a step), and a laser moving towards a limit against the reference (a
//! wrong sign, which no reference can hold back) latches fault 3 when its own
//! stop lies past it ([`LimitGuard::check`]). A move ending on a limit creeps
//! in at `v_min`: the guard allows the creep speed's own stopping distance
//! beyond the limit ([`LimitGuard::tolerance_m`]), so such a move is untouched.

use crate::planner::steepest_ramp_mps2;
pub use crate::planner::stopping_distance_m;
#[cfg(test)]
use crate::planner::sway_period_s;

/// The fault deceleration in use, m/s²: `fault_decel_mps2` when configured,
/// else the planner's own steepest ramp at this rope length (v_max / sway period,
/// or `a_max` when larger), so a fault stop is never gentler than a planned one.
pub fn fault_decel_mps2(
    configured: Option<f64>,
    v_max_mps: f64,
    a_max_mps2: Option<f64>,
    rope_length_m: f64,
) -> f64 {
    if let Some(d) = configured {
        return d;
    }
    let steepest = steepest_ramp_mps2(v_max_mps, a_max_mps2, rope_length_m);
    if steepest.is_finite() && steepest > 0.0 {
        steepest
    } else {
        // Only for a rope length that is not finite: a validated config cannot
        // give a bad v_max. 0.25 m/s² is the paper's ramp at 4 m.
        0.25
    }
}

/// The reference after a fault: from the reference published at the fault to 0
/// at a constant deceleration, then 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRamp {
    t0_s: f64,
    v0_mps: f64,
    decel_mps2: f64,
}

impl FaultRamp {
    /// A ramp from `v0_mps` (the last published reference) starting at `t0_s`.
    /// A non-finite speed ramps from 0 (nothing to hold).
    pub fn new(t0_s: f64, v0_mps: f64, decel_mps2: f64) -> Self {
        Self {
            t0_s,
            v0_mps: if v0_mps.is_finite() { v0_mps } else { 0.0 },
            decel_mps2,
        }
    }

    /// The reference at `now_s`, m/s (a clock that runs backwards holds the start).
    pub fn speed_at(&self, now_s: f64) -> f64 {
        let dt_s = if now_s.is_finite() {
            (now_s - self.t0_s).max(0.0)
        } else {
            0.0
        };
        let magnitude = (self.v0_mps.abs() - self.decel_mps2 * dt_s).max(0.0);
        magnitude.copysign(self.v0_mps)
    }

    /// True once the reference is 0.
    pub fn is_done(&self, now_s: f64) -> bool {
        self.speed_at(now_s) == 0.0
    }
}

/// Where a stop begun now would end, against `position_limits`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitGuard {
    pub min_m: f64,
    pub max_m: f64,
    /// Allowed beyond a limit, m: the creep speed's own stopping distance.
    pub tolerance_m: f64,
}

impl LimitGuard {
    /// `v_min_mps` sets the tolerance (see the module docs) with the same delay
    /// and deceleration the prediction uses.
    pub fn new(limits_m: (f64, f64), v_min_mps: f64, delay_s: f64, decel_mps2: f64) -> Self {
        Self {
            min_m: limits_m.0,
            max_m: limits_m.1,
            tolerance_m: stopping_distance_m(v_min_mps, delay_s, decel_mps2),
        }
    }

    /// `speed_mps`, or the speed (same sign) from which the fault ramp, after
    /// the delay, stops at the limit it heads for (plus the tolerance), if that
    /// is less: the reference that keeps the predicted stop within the limits.
    pub fn limit_speed(
        &self,
        position_m: f64,
        speed_mps: f64,
        delay_s: f64,
        decel_mps2: f64,
    ) -> f64 {
        if !(position_m.is_finite() && speed_mps.is_finite()) || speed_mps == 0.0 {
            return speed_mps;
        }
        let room_m = if speed_mps > 0.0 {
            self.max_m + self.tolerance_m - position_m
        } else {
            position_m - (self.min_m - self.tolerance_m)
        };
        // v·τ + v²/(2a) = room  →  v = a·(√(τ² + 2·room/a) − τ).
        let tau = delay_s.max(0.0);
        let allowed = if room_m > 0.0 {
            decel_mps2 * ((tau * tau + 2.0 * room_m / decel_mps2).sqrt() - tau)
        } else {
            0.0
        };
        if speed_mps.abs() > allowed {
            allowed.copysign(speed_mps)
        } else {
            speed_mps
        }
    }

    /// The predicted stopping point when it lies past a limit (by more than the
    /// tolerance), else `None`. `speeds_mps` are the speeds the axis may have
    /// (the reference about to be published, the laser's measured speed); each
    /// runs on for its stopping distance in its own direction.
    pub fn check(
        &self,
        position_m: f64,
        speeds_mps: &[f64],
        delay_s: f64,
        decel_mps2: f64,
    ) -> Option<f64> {
        if !position_m.is_finite() {
            return None;
        }
        speeds_mps
            .iter()
            .filter(|v| v.is_finite() && **v != 0.0)
            .map(|&v| position_m + stopping_distance_m(v, delay_s, decel_mps2).copysign(v))
            .find(|&stop_m| {
                stop_m > self.max_m + self.tolerance_m || stop_m < self.min_m - self.tolerance_m
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stopping_distance_is_delay_plus_ramp() {
        // 1 m/s, 0.15 s, 0.25 m/s²: 0.15 + 2.0 m.
        assert!((stopping_distance_m(1.0, 0.15, 0.25) - 2.15).abs() < 1e-12);
        assert!((stopping_distance_m(-0.5, 0.2, 0.5) - 0.35).abs() < 1e-12);
        assert_eq!(stopping_distance_m(0.0, 0.2, 0.5), 0.0);
    }

    #[test]
    fn the_default_fault_decel_is_the_planners_steepest_ramp() {
        let at_4m = fault_decel_mps2(None, 1.0, None, 4.0);
        assert!((at_4m - 1.0 / sway_period_s(4.0)).abs() < 1e-12, "{at_4m}");
        // Shorter rope, steeper ramp.
        assert!(fault_decel_mps2(None, 1.0, None, 1.0) > at_4m);
        assert_eq!(fault_decel_mps2(None, 1.0, Some(0.8), 4.0), 0.8);
        assert_eq!(fault_decel_mps2(Some(0.6), 1.0, Some(0.8), 4.0), 0.6);
        assert_eq!(fault_decel_mps2(None, 1.0, None, f64::NAN), 0.25);
    }

    #[test]
    fn a_fault_ramp_falls_at_its_rate_to_zero_and_stays() {
        let r = FaultRamp::new(10.0, -0.6, 0.3);
        assert_eq!(r.speed_at(9.0), -0.6);
        assert!((r.speed_at(11.0) + 0.3).abs() < 1e-12);
        assert_eq!(r.speed_at(12.0), 0.0);
        assert!(r.is_done(30.0));
        assert!(!r.is_done(11.9));
        assert_eq!(r.speed_at(f64::NAN), -0.6);
        assert_eq!(FaultRamp::new(0.0, f64::NAN, 0.3).speed_at(0.0), 0.0);
    }

    #[test]
    fn the_guard_refuses_a_stop_past_either_limit() {
        let g = LimitGuard::new((0.0, 30.0), 0.1, 0.15, 0.25);
        // Tolerance: the creep speed's stop, 0.015 + 0.02 m.
        assert!((g.tolerance_m - 0.035).abs() < 1e-12);
        // 1 m/s at 28 m runs on 2.15 m: past 30.
        assert!((g.check(28.0, &[1.0], 0.15, 0.25).unwrap() - 30.15).abs() < 1e-9);
        // The same at 27.8 m stops at 29.95: fine.
        assert_eq!(g.check(27.8, &[1.0], 0.15, 0.25), None);
        // Towards the lower limit, from the laser's speed although the reference
        // says the other way (a drive with the wrong sign).
        assert!(g.check(0.3, &[0.4, -0.4], 0.15, 0.25).is_some());
        // Creeping onto a target on the limit is not stopped.
        assert_eq!(g.check(29.98, &[0.1], 0.15, 0.25), None);
        // Non-finite inputs predict nothing.
        assert_eq!(g.limit_speed(f64::NAN, 1.0, 0.15, 0.25), 1.0);
        assert_eq!(g.check(f64::NAN, &[1.0], 0.15, 0.25), None);
        assert_eq!(g.check(29.9, &[f64::NAN, 0.0], 0.15, 0.25), None);
    }

    #[test]
    fn a_reference_heading_past_a_limit_is_held_to_the_speed_that_stops_there() {
        let g = LimitGuard::new((0.0, 30.0), 0.1, 0.15, 0.25);
        // Far from the limits: untouched, either way.
        assert_eq!(g.limit_speed(10.0, 1.0, 0.15, 0.25), 1.0);
        assert_eq!(g.limit_speed(10.0, -1.0, 0.15, 0.25), -1.0);
        // 1 m before the upper limit: the speed whose stop ends at 30.035.
        let v = g.limit_speed(29.0, 1.0, 0.15, 0.25);
        assert!(v < 1.0 && v > 0.5, "{v}");
        let stop = 29.0 + stopping_distance_m(v, 0.15, 0.25);
        assert!((stop - (30.0 + g.tolerance_m)).abs() < 1e-9, "{stop}");
        // Moving away from a limit is never held.
        assert_eq!(g.limit_speed(29.9, -1.0, 0.15, 0.25), -1.0);
        // At and past the limit (+ tolerance) nothing more towards it.
        assert_eq!(g.limit_speed(30.1, 0.2, 0.15, 0.25), 0.0);
        assert_eq!(g.limit_speed(-0.2, -0.2, 0.15, 0.25), -0.0);
        // Creeping onto a target on the limit keeps its speed.
        assert_eq!(g.limit_speed(29.99, 0.1, 0.15, 0.25), 0.1);
        // Approaching, the allowed speed falls as a ramp: no step.
        let mut last = 1.0;
        for i in 0..200 {
            let v = g.limit_speed(27.0 + f64::from(i) * 0.015, 1.0, 0.15, 0.25);
            assert!(last - v < 0.05, "{last} -> {v}");
            last = v;
        }
    }
}
