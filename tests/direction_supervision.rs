//! A drive wired with the wrong sign, and how far an axis runs after a fault:
//! the real daemon driven by the real crane-sim over Modbus/TCP in real time,
//! with the embedded default config (no commissioning of the simulated plant:
//! the daemon knows nothing of the sign).
//!
//! Every mode and profile: positioning with `paper` and `direct`, and manual.
//! A move 1 → 5 m whose drive runs the other way latches fault 11 before 0.3 m
//! of travel against the reference, and the trolley stops well before the 0 m
//! position limit.

use serde_json::Value;

use crane_testkit::sim;
use crane_testkit::sim::{axis, f, u};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// The limit the wrong-sign trolley runs towards, m (`position_limits` of the default).
const LOWER_LIMIT_M: f64 = 0.0;
/// docs/PLC.md's promise: fault 11 before this much travel against the reference, m.
const AGAINST_MAX_M: f64 = 0.3;

fn wrong_sign(scenario: &str, env: &[(&str, &str)]) -> (Value, String) {
    let (code, r, text) = sim::run(BIN, scenario, &["--no-commission"], env);
    let t = axis(&r, "trolley").clone();
    assert_eq!(code, 0, "{scenario}: expectations\n{text}");
    assert_eq!(u(&t, "final_fault"), 11, "{text}");
    assert_eq!(t["faults_seen"], serde_json::json!([11]), "{text}");
    assert_eq!(t["stopped"], true, "{text}");
    let start = f(&t, "initial_position_m");
    let at_fault = f(&t, "position_at_first_fault_m");
    assert!(
        start - at_fault < AGAINST_MAX_M,
        "{scenario}: {:.3} m against the reference before the fault\n{text}",
        start - at_fault
    );
    assert!(
        at_fault < start - 0.02,
        "{scenario}: the drive did run the wrong way\n{text}"
    );
    assert!(
        f(&t, "min_position_m") > LOWER_LIMIT_M + 0.2,
        "{scenario}: came within 0.2 m of the limit\n{text}"
    );
    assert!(
        f(&t, "max_position_m") <= start + 1e-3,
        "{scenario}: moved the right way?\n{text}"
    );
    assert!(
        f(&t, "max_ref_step_mps") < 0.05,
        "{scenario}: the reference jumped\n{text}"
    );
    (t, text)
}

#[test]
fn a_wrong_sign_drive_faults_before_0p3_m_with_the_paper_profile() {
    wrong_sign("wrong_sign", &[]);
}

#[test]
fn a_wrong_sign_drive_faults_before_0p3_m_with_the_direct_profile() {
    wrong_sign(
        "wrong_sign",
        &[("CRANE_PLANNER__AXES__TROLLEY__PROFILE", "direct")],
    );
}

#[test]
fn a_wrong_sign_drive_faults_before_0p3_m_in_manual_mode() {
    wrong_sign("wrong_sign_manual", &[]);
}

/// A fault about an input at cruise (heartbeat lost at 1 m/s) starts the
/// sway-free stop: one period down from cruise, so the run-on stays within
/// docs/PLC.md's bound |v|·τ + v·T/2 (τ = 0.15 s, T = 4.01 s at rope 4 m:
/// 2.16 m from 1 m/s) plus the drive's own lag.
#[test]
fn after_a_fault_at_cruise_the_axis_stops_within_the_documented_distance() {
    let (code, r, text) = sim::run(BIN, "heartbeat_lost_cruise", &["--no-commission"], &[]);
    assert_eq!(code, 0, "{text}");
    let t = axis(&r, "trolley");
    assert_eq!(u(t, "final_fault"), 1, "{text}");
    let v = f(t, "speed_at_first_fault_mps").abs();
    assert!(v > 0.9, "the fault came at {v} m/s, not at cruise\n{text}");
    let run_on = f(t, "final_position_m") - f(t, "position_at_first_fault_m");
    let documented = v * 0.15 + v * crane_core::planner::sway_period_s(4.0) / 2.0;
    // The plant's 0.12 s motor lag comes on top of the dead time; the fault is
    // read by crane-sim up to a PLC cycle late.
    assert!(
        run_on < documented + v * 0.12 + 0.05,
        "ran on {run_on:.3} m from {v:.2} m/s, documented {documented:.3}\n{text}"
    );
    assert!(
        run_on > 0.5 * documented,
        "{run_on} vs {documented}\n{text}"
    );
}

/// Guided commissioning (command 7) on the same wrong-sign drive: its direction
/// check, the first run, ends it with fault 12 (fault_value 1, "sign wrong")
/// within centimetres, before any delay or brake run.
#[test]
fn guided_commissioning_on_a_wrong_sign_drive_stops_with_fault_12_within_centimetres() {
    let (code, r, text) = sim::run(
        BIN,
        "guided_commissioning_wrong_sign",
        &["--no-commission"],
        &[],
    );
    assert_eq!(code, 0, "expectations\n{text}");
    let t = axis(&r, "trolley");
    assert_eq!(t["faults_seen"], serde_json::json!([12]), "{text}");
    let travel = f(t, "initial_position_m") - f(t, "min_position_m");
    assert!(travel < 0.1, "{travel} m the wrong way\n{text}");
    assert!(
        f(t, "max_position_m") <= f(t, "initial_position_m") + 1e-3,
        "{text}"
    );
}
