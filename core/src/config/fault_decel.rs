//! `[axes.<name>] fault_decel_mps2`: the ramp to 0 after a motion fault
//! (docs/PLC.md, "Stopping after a fault").

use super::error::Problems;
use crate::planner::PlannerSettings;

/// `fault_decel_mps2`: finite, at most [`FAULT_DECEL_MAX_MPS2`], and at least the
/// planner's own steepest ramp (v_max/T at the shortest rope, `a_max`): a fault
/// ramp gentler than the planned ones would make the limit guard, which predicts
/// stops at this rate, stop normal moves that end near a position limit.
pub(super) fn validate(
    p: &mut Problems,
    key: &str,
    d: f64,
    s: &PlannerSettings,
    shortest_rope_m: Option<f64>,
) {
    if !(d.is_finite() && d > 0.0 && d <= FAULT_DECEL_MAX_MPS2) {
        p.push(
            key,
            format!("must be finite, > 0 and <= {FAULT_DECEL_MAX_MPS2} m/s², got {d:?}"),
        );
        return;
    }
    let Some(rope_m) = shortest_rope_m else {
        return;
    };
    if !(s.v_max_mps.is_finite() && s.v_max_mps > 0.0) {
        return;
    }
    let steepest = crate::planner::steepest_ramp_mps2(s.v_max_mps, s.a_max_mps2, rope_m);
    if d < steepest {
        p.push(
            key,
            format!(
                "must be at least the planner's steepest ramp, {steepest:.3} m/s² (v_max / sway period at the shortest rope {rope_m} m{}), got {d:?}; remove the key to use the planner's ramp",
                if s.a_max_mps2.is_some() { ", or a_max" } else { "" }
            ),
        );
    }
}

/// The steepest `fault_decel_mps2` accepted, m/s² (a crane drive's quick stop is
/// well below it; above it the value is surely a typo).
pub const FAULT_DECEL_MAX_MPS2: f64 = 10.0;
