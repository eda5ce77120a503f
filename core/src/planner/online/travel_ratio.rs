//! The speed ratio of a short move from its whole travel, for its brake decision.
//!
//! The ratio `k` (measured / commanded speed) is fitted on a cruise or creep of at
//! least 1.5 s ([`crate::planner::slip`]). A creep-only or short move has none, and
//! until a move has measured one the brake decision used `k` = 1: on a drive 2 % slow
//! that is 2 % of the brake's ramp part `v²/(2a)`, which at a period-long brake
//! (a = v_min/t1) is 4 mm at rope 4 m — the 2–5 mm such moves stopped short.
//!
//! Such a move can still tell its ratio from how far it has come: after the start
//! from rest, the trolley follows the reference delayed by the effective delay `τ`
//! (a first-order lag on a ramp is a delay of its time constant), so the laser's
//! travel is `k·R(t − τ)`, R the reference's own travel. At the decision (the end of
//! stage 1, or every cycle of the creep) `k ≈ travelled / R(now − τ)`. Its errors: a
//! 10 ms delay error, or ±1 mm of chatter-band fluctuation, is ≤ 0.5 % of the
//! ≥ 0.2 m travelled by then, against the 1.5–3 % of slip it replaces.

use crate::planner::profile::Plan;
use crate::planner::slip::SpeedRatio;

/// Least reference travel for a usable ratio, m.
const MIN_TRAVEL_M: f64 = 0.05;

/// The reference's travel `t_s` after the start of a move whose stage 1 (a ramp at
/// `plan.accel_mps2` for `t1` up to `plan.cruise_mps`) ends at `ramp_end_s`, and
/// which holds that speed afterwards (the creep of the creep-only profile), m.
fn reference_travel_m(plan: &Plan, ramp_end_s: f64, t_s: f64) -> f64 {
    let ramp_start_s = ramp_end_s - plan.t1_s;
    let on_ramp_s = (t_s - ramp_start_s).clamp(0.0, plan.t1_s);
    let after_s = (t_s - ramp_end_s).max(0.0);
    0.5 * plan.accel_mps2 * on_ramp_s * on_ramp_s + plan.cruise_mps * after_s
}

/// `travelled / R(now − delay)` when that is a plausible ratio on enough travel.
pub(super) fn travel_ratio(
    plan: &Plan,
    ramp_end_s: f64,
    now_s: f64,
    delay_s: f64,
    travelled_m: f64,
) -> Option<f64> {
    let r = reference_travel_m(plan, ramp_end_s, now_s - delay_s);
    let k = travelled_m / r;
    (r >= MIN_TRAVEL_M && SpeedRatio::plausible(k)).then_some(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::profile::ProfileKind;

    /// A creep-only plan at rope 4 m: 0.1 m/s reached over t1 = 4 s.
    fn creep_only() -> Plan {
        Plan {
            kind: ProfileKind::CreepOnly,
            direction: 1.0,
            start_position_m: 0.0,
            target_m: 0.54,
            distance_m: 0.54,
            rope_length_m: 4.0,
            t1_s: 4.0,
            accel_mps2: 0.025,
            cruise_mps: 0.1,
            v_min_mps: 0.1,
            t3_s: 0.0,
            switch_distance_m: 0.0,
            brake_distance_m: 0.0,
        }
    }

    #[test]
    fn a_delayed_slow_drive_reads_its_ratio() {
        let p = creep_only();
        let (k, tau) = (0.98, 0.27);
        // Start at t = 10 s; 1 s into the creep.
        let (end, now) = (14.0, 15.0);
        let travelled = k * reference_travel_m(&p, end, now - tau);
        let got = travel_ratio(&p, end, now, tau, travelled).unwrap();
        assert!((got - k).abs() < 1e-12, "{got}");
        // 10 ms of delay error: 0.5 % at the end of stage 1, less in the creep.
        let at_end = k * reference_travel_m(&p, end, end - tau);
        let off = travel_ratio(&p, end, end, tau - 0.01, at_end).unwrap();
        assert!((off - k).abs() < 0.006, "{off}");
    }

    #[test]
    fn too_little_travel_or_an_implausible_ratio_is_none() {
        let p = creep_only();
        // 1 s into stage 1: 12.5 mm of reference travel.
        assert_eq!(travel_ratio(&p, 14.0, 11.0, 0.0, 0.0125), None);
        assert_eq!(travel_ratio(&p, 14.0, 15.0, 0.2, 0.0), None);
        assert_eq!(travel_ratio(&p, 14.0, 15.0, 0.2, f64::NAN), None);
    }
}
