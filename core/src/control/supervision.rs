//! Plausibility of the laser position (faults 2 and 3), pure.
//!
//! A laser that drops out, sticks or jumps must never move the crane. The
//! checks compare each new value with the last *changed* value and the time it
//! was first seen, so a PLC that refreshes the register slower than the control
//! cycle does not look like a jump.

use super::fault::{Fault, FaultCode};

/// The laser may read this far outside `position_limits` before the value is
/// treated as out of range (the reflector can sit beyond the target limits).
pub const RANGE_MARGIN_M: f64 = 1.0;
/// The least sampling slack in the jump limit: a PLC's laser value reaches the
/// daemon 10–50 ms after it was read (MB_CLIENT requests take several PLC
/// cycles), and that age jitters from one write to the next. 0.1 s at 1.5·v_max
/// still catches a reflector lost to another object (decimetres to metres)
/// without tripping on network and scheduling jitter.
pub const MIN_SAMPLE_SLACK_S: f64 = 0.1;
/// A real axis can overshoot its own `v_max` a little (slip, drive overshoot);
/// anything faster than this factor is a jump.
pub const SPEED_FACTOR: f64 = 1.5;
/// `check` calls further apart than this are a stall of the daemon's cycle, s.
pub const STALL_MIN_S: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct PositionSupervisor {
    min_m: f64,
    max_m: f64,
    v_plausible_mps: f64,
    noise_m: f64,
    /// Extra time allowed in the jump limit: the PLC writes the laser value on
    /// its own cycle, so one control cycle can see two PLC updates at once.
    sample_slack_s: f64,
    frozen_timeout_s: f64,
    /// Speed reference magnitude above which the position must change.
    moving_threshold_mps: f64,
    /// Last value that differed from its predecessor, and the time of the
    /// check *before* the one that first saw it: the value was written at some
    /// instant after that, so measuring from there bounds the travel time from
    /// above even when this cycle ran late and saw the value late.
    last_change: Option<(f64, f64)>,
    /// Time of the previous `check` call.
    last_check_s: Option<f64>,
    /// After a stall of the daemon's own cycle (`check` calls further apart than
    /// [`STALL_MIN_S`]): the check before it, and until when the values seen are
    /// measured from there. A PLC write that was in flight when the daemon stopped
    /// lands after it resumes, stale by the stall, and the next write is fresh: the
    /// two look a stall's travel apart within one cycle (seen in the soak: fault 2 on
    /// both axes after a 300 ms SIGSTOP on a loaded machine).
    stall: Option<(f64, f64)>,
    /// Since when the reference has been above the moving threshold.
    commanded_since_s: Option<f64>,
}

impl PositionSupervisor {
    pub fn new(
        limits_m: (f64, f64),
        v_max_mps: f64,
        v_min_mps: f64,
        noise_m: f64,
        frozen_timeout_s: f64,
        sample_slack_s: f64,
    ) -> Self {
        Self {
            min_m: limits_m.0 - RANGE_MARGIN_M,
            max_m: limits_m.1 + RANGE_MARGIN_M,
            v_plausible_mps: SPEED_FACTOR * v_max_mps,
            noise_m,
            frozen_timeout_s,
            sample_slack_s,
            moving_threshold_mps: 0.5 * v_min_mps,
            last_change: None,
            last_check_s: None,
            stall: None,
            commanded_since_s: None,
        }
    }

    /// A value usable at all: finite and inside the widened range.
    pub fn in_range(&self, position_m: f64) -> bool {
        position_m.is_finite() && position_m >= self.min_m && position_m <= self.max_m
    }

    /// How long the position has been unchanged while the reference asked for
    /// motion (0 when not commanded or just changed), as of the last `check`.
    /// A stuck laser shows here before it is old enough for fault 3.
    pub fn frozen_s(&self, now_s: f64) -> f64 {
        match (self.commanded_since_s, self.last_change) {
            (Some(t_cmd), Some((t_prev, _))) => (now_s - t_prev.max(t_cmd)).max(0.0),
            _ => 0.0,
        }
    }

    /// Check this cycle's position. `speed_ref_mps` is the reference the axis
    /// was given last cycle; `active` is false at standstill, where only the
    /// baseline is tracked (a PLC that starts writing real positions after
    /// boot must not look like a jump).
    pub fn check(
        &mut self,
        now_s: f64,
        position_m: f64,
        speed_ref_mps: f64,
        active: bool,
    ) -> Result<(), Fault> {
        let mut window_start_s = self.last_check_s.unwrap_or(now_s);
        self.last_check_s = Some(now_s);
        // For as long again as the stall lasted, values are measured from before it.
        let gap_s = now_s - window_start_s;
        if gap_s > STALL_MIN_S {
            self.stall = Some((window_start_s, now_s + gap_s));
        }
        match self.stall {
            Some((before_s, until_s)) if now_s <= until_s => {
                window_start_s = window_start_s.min(before_s);
            }
            Some(_) => self.stall = None,
            None => {}
        }
        if !active {
            self.commanded_since_s = None;
            self.last_change = position_m
                .is_finite()
                .then_some((window_start_s, position_m));
            return Ok(());
        }
        if !self.in_range(position_m) {
            return Err(Fault {
                code: FaultCode::PositionStale,
                value: position_m,
            });
        }
        if speed_ref_mps.abs() >= self.moving_threshold_mps {
            self.commanded_since_s.get_or_insert(now_s);
        } else {
            self.commanded_since_s = None;
        }
        match self.last_change {
            None => self.last_change = Some((window_start_s, position_m)),
            Some((t_prev, p_prev)) if position_m != p_prev => {
                let dt_s = (now_s - t_prev).max(0.0);
                let limit_m = self.v_plausible_mps * (dt_s + self.sample_slack_s) + self.noise_m;
                if (position_m - p_prev).abs() > limit_m {
                    return Err(Fault {
                        code: FaultCode::PositionImplausible,
                        value: position_m,
                    });
                }
                self.last_change = Some((window_start_s, position_m));
            }
            Some((t_prev, _)) => {
                if let Some(t_cmd) = self.commanded_since_s {
                    let frozen_s = now_s - t_prev.max(t_cmd);
                    if frozen_s > self.frozen_timeout_s {
                        return Err(Fault {
                            code: FaultCode::PositionStale,
                            value: position_m,
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup() -> PositionSupervisor {
        PositionSupervisor::new((0.0, 30.0), 1.0, 0.1, 0.005, 1.0, 0.02)
    }

    #[test]
    fn moving_at_v_max_is_plausible() {
        let mut s = sup();
        for i in 0..500 {
            let t = i as f64 * 0.01;
            assert_eq!(s.check(t, 1.0 + t, 1.0, true), Ok(()));
        }
    }

    #[test]
    fn frozen_s_grows_only_while_commanded_and_unchanged() {
        let mut s = sup();
        s.check(0.0, 5.0, 1.0, true).unwrap();
        s.check(0.1, 5.1, 1.0, true).unwrap();
        assert!(s.frozen_s(0.1) < 0.11, "{}", s.frozen_s(0.1));
        for i in 2..=5 {
            s.check(f64::from(i) * 0.1, 5.1, 1.0, true).unwrap();
        }
        assert!((s.frozen_s(0.5) - 0.4).abs() < 0.11, "{}", s.frozen_s(0.5));
        // Reference below the moving threshold: not frozen, just slow.
        s.check(0.6, 5.1, 0.0, true).unwrap();
        assert_eq!(s.frozen_s(0.6), 0.0);
    }

    #[test]
    fn a_jump_is_fault_2() {
        let mut s = sup();
        s.check(0.0, 5.0, 1.0, true).unwrap();
        let f = s.check(0.01, 5.5, 1.0, true).unwrap_err();
        assert_eq!(f.code, FaultCode::PositionImplausible);
        assert_eq!(f.value, 5.5);
    }

    #[test]
    fn a_late_cycle_that_saw_the_previous_value_late_is_not_a_jump() {
        let mut s = sup();
        s.check(0.00, 5.00, 1.0, true).unwrap();
        // The daemon stalls 120 ms; the PLC kept writing at 1 m/s.
        s.check(0.12, 5.12, 1.0, true).unwrap();
        // The next cycle, 10 ms later, sees the PLC's next write.
        assert_eq!(s.check(0.13, 5.13, 1.0, true), Ok(()));
        // A real jump is still one.
        assert!(s.check(0.14, 5.43, 1.0, true).is_err());
    }

    #[test]
    fn a_write_in_flight_across_a_stall_then_a_fresh_one_is_not_a_jump() {
        let mut s = sup();
        for i in 0..=10 {
            let t = f64::from(i) * 0.01;
            s.check(t, 5.0 + t, 1.0, true).unwrap();
        }
        // The daemon stops for 300 ms at 0.10 s; the PLC's write of 5.11 was in
        // flight. Its first cycle back still sees 5.10, the next the stale 5.11,
        // the next the PLC's fresh 5.43.
        s.check(0.40, 5.10, 1.0, true).unwrap();
        s.check(0.41, 5.11, 1.0, true).unwrap();
        assert_eq!(s.check(0.42, 5.43, 1.0, true), Ok(()));
        // As long again after the stall, a real jump is a fault again.
        for i in 43..=80 {
            let t = f64::from(i) * 0.01;
            s.check(t, 5.0 + t, 1.0, true).unwrap();
        }
        assert!(s.check(0.81, 6.3, 1.0, true).is_err());
    }

    #[test]
    fn two_plc_updates_in_one_cycle_are_not_a_jump() {
        let mut s = sup();
        s.check(0.00, 5.00, 1.0, true).unwrap();
        assert_eq!(s.check(0.01, 5.02, 1.0, true), Ok(()));
        assert_eq!(s.check(0.02, 5.04, 1.0, true), Ok(()));
    }

    #[test]
    fn slow_register_refresh_is_not_a_jump() {
        let mut s = sup();
        s.check(0.00, 5.00, 1.0, true).unwrap();
        s.check(0.01, 5.00, 1.0, true).unwrap();
        s.check(0.02, 5.00, 1.0, true).unwrap();
        assert_eq!(s.check(0.03, 5.03, 1.0, true), Ok(()));
    }

    #[test]
    fn nan_and_out_of_range_are_fault_3() {
        let mut s = sup();
        assert_eq!(
            s.check(0.0, f64::NAN, 1.0, true).unwrap_err().code,
            FaultCode::PositionStale
        );
        assert_eq!(
            s.check(0.0, 31.5, 1.0, true).unwrap_err().code,
            FaultCode::PositionStale
        );
        assert_eq!(
            s.check(0.0, f64::INFINITY, 1.0, true).unwrap_err().code,
            FaultCode::PositionStale
        );
    }

    #[test]
    fn frozen_while_commanded_is_fault_3() {
        let mut s = sup();
        let mut result = Ok(());
        for i in 0..=120 {
            result = s.check(i as f64 * 0.01, 7.0, 0.5, true);
            if result.is_err() {
                break;
            }
        }
        assert_eq!(result.unwrap_err().code, FaultCode::PositionStale);
    }

    #[test]
    fn frozen_at_tiny_reference_is_fine() {
        let mut s = sup();
        for i in 0..300 {
            assert_eq!(s.check(i as f64 * 0.01, 7.0, 0.01, true), Ok(()));
        }
    }

    #[test]
    fn standstill_only_tracks_the_baseline() {
        let mut s = sup();
        assert_eq!(s.check(0.0, 0.0, 0.0, false), Ok(()));
        assert_eq!(s.check(0.01, 12.0, 0.0, false), Ok(()));
        assert_eq!(s.check(0.02, 12.0, 0.05, true), Ok(()));
    }
}
