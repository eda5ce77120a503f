//! End to end over loopback, in real time: the real daemon with `profile = "direct"`
//! (set through the environment, which the spawned daemon inherits) driven by the real
//! `crane-sim` on issue 10's crane (0.15 s dead + 0.05 s lag, 1.5 % slip, chatter
//! below 0.08 m/s, brake slide ≤ 1.5 mm, laser noise 0.5 mm).

use serde_json::Value;

#[path = "common/sim.rs"]
mod sim;
use sim::{axis, f, run_json, scenario};

const PROFILE_ENV: &str = "CRANE_PLANNER__AXES__TROLLEY__PROFILE";

/// Run `sim/scenarios/<name>.toml` with the trolley on `profile`; the trolley's report.
fn run(name: &str, profile: &str) -> (i32, Value, String) {
    let (code, report, text) = sim::run(name, &[], &[(PROFILE_ENV, profile)]);
    (code, axis(&report, "trolley").clone(), text)
}

/// Checks accuracy (issue 10's 5 mm), sway, final stage and the move time. The direct
/// profile has no creep to absorb a delay error: crane-sim commissions the delay and
/// the braking table as the daemon sees them through the PLC link (one PLC cycle more
/// than at the drive, `sim/commission.rs`); without that it overshot by up to 7.7 mm.
fn assert_direct(name: &str, max_time_s: f64) {
    let max_error_mm = 5.0;
    let (code, t, text) = run(name, "direct");
    // crane-sim's own expectation (5 mm) may miss; a fault or a wrong stage may not.
    assert!(code == 0 || code == 1, "{text}");
    assert!(f(&t, "final_error_mm").abs() <= max_error_mm, "{text}");
    assert!(f(&t, "residual_sway_deg") <= 0.3, "{text}");
    assert_eq!(t["final_stage"], 6, "{text}");
    // Real time under load: the bound plus a margin for a loaded machine.
    let time = f(&t, "move_time_s");
    assert!(time <= max_time_s, "{name}: {time} s\n{text}");
}

#[test]
fn direct_8m_at_rope_4m_over_modbus() {
    // Goal 12.8 s (1.05 × the 12.2 s bound), 5 mm; measured 12.3–12.7 s, 0.0–3.6 mm.
    assert_direct("direct_8m_rope4", 13.3);
}

#[test]
fn direct_short_move_over_modbus() {
    // Goal 5.5 s, 5 mm; measured 4.31 s.
    assert_direct("direct_short_0p5m", 5.5);
}

#[test]
fn unknown_profile_is_refused_before_anything_moves() {
    let out = run_json(
        &scenario("direct_short_0p2m"),
        &[],
        &[(PROFILE_ENV, "fastest")],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("axes.trolley.profile"), "{err}");
}
