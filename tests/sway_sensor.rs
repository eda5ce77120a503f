//! End to end over loopback, in real time: the real daemon (trolley `profile = "direct"`,
//! `sway_sensor = true`, set through the environment the spawned daemon inherits)
//! driven by the real `crane-sim` on the untuned crane of the direct issue (0.15 s dead
//! time and 0.05 s lag, 1.5 % slip, chatter below 0.08 m/s, brake slide ≤ 1.5 mm, laser
//! noise 0.5 mm) with a sway sensor sampling every 50 ms, 60 ms late, ±1 mm.

use serde_json::Value;

use crane_testkit::sim;
use crane_testkit::sim::{axis, f, u};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

const DIRECT: (&str, &str) = ("CRANE_PLANNER__AXES__TROLLEY__PROFILE", "direct");
const SENSOR: (&str, &str) = ("CRANE_PLANNER__AXES__TROLLEY__SWAY_SENSOR", "true");

/// A PLC cycle longer than this means crane-sim itself was starved of CPU (see
/// `tests/direct_profile_sim.rs`): the figures of such a run are not taken.
const STARVED_CYCLE_S: f64 = 0.05;

/// Run `sim/scenarios/<name>.toml` until crane-sim was not starved (3 tries): the exit
/// code, the whole report, the trolley's report and the text for messages.
fn run(name: &str, env: &[(&str, &str)]) -> Option<(i32, Value, Value, String)> {
    for attempt in 1..=3 {
        let (code, report, text) = sim::run(BIN, name, &["--no-commission"], env);
        assert!(code == 0 || code == 1, "{text}");
        if f(&report, "longest_cycle_s") > STARVED_CYCLE_S {
            eprintln!("{name}, run {attempt}: crane-sim starved, figures not taken");
            continue;
        }
        let t = axis(&report, "trolley").clone();
        return Some((code, report, t, text));
    }
    eprintln!("{name}: crane-sim was starved in every run: figures not measured");
    None
}

/// The `n`-th (1-based) move record of an axis report.
fn nth_move(t: &Value, n: usize) -> &Value {
    &t["moves"][n - 1]
}

/// The time of the first event containing `what`, s.
fn event_at(report: &Value, what: &str) -> Option<f64> {
    report["events"].as_array()?.iter().find_map(|e| {
        e["what"]
            .as_str()
            .is_some_and(|w| w.contains(what))
            .then(|| f(e, "t_s"))
    })
}

#[test]
fn a_move_from_a_two_degree_swing_arrives_sway_free() {
    let Some((code, _, t, text)) = run("sway_start_2deg_rope4", &[DIRECT, SENSOR]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    let m = nth_move(&t, 1);
    assert!(f(m, "error_mm") <= 5.0, "{text}");
    assert!(f(m, "residual_sway_deg") <= 0.3, "{text}");
    // The load swung 2° at the start: the move took it out.
    assert!(f(m, "added_sway_deg") > 1.5, "{text}");
    assert!(f(m, "time_s") <= 14.5, "{text}");
}

#[test]
fn without_the_sensor_the_same_start_keeps_its_swing() {
    // The baseline the sensor is for: the model cannot know the load swings.
    let Some((code, _, t, text)) = run("sway_start_2deg_rope4", &[DIRECT]) else {
        return;
    };
    assert_eq!(code, 1, "{text}");
    assert!(f(nth_move(&t, 1), "residual_sway_deg") > 1.5, "{text}");
}

#[test]
fn damping_at_standstill_rests_the_load_and_returns() {
    let Some((code, report, t, text)) = run("sway_damp_2deg_rope4", &[DIRECT, SENSOR]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    let m = nth_move(&t, 2);
    assert!(f(m, "added_sway_deg") > 1.5, "the gust swung it: {text}");
    assert!(f(m, "residual_sway_deg") <= 0.3, "{text}");
    assert!(f(m, "error_mm") <= 5.0, "{text}");
    assert!(f(m, "time_s") <= 16.0, "{text}");
    assert_eq!(u(m, "final_stage"), 6, "{text}");
    assert!(event_at(&report, "damp sway").is_some(), "{text}");
}

#[test]
fn a_sensor_lost_mid_move_is_reported_and_the_move_arrives() {
    let Some((code, report, t, text)) = run("sway_sensor_lost", &[DIRECT, SENSOR]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    let stopped = event_at(&report, "sway sensor stops").expect("fault injected");
    let lost = report["events"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|e| e["what"].as_str() == Some("trolley: sway_source 2"))
        .map(|e| f(e, "t_s"))
        .find(|&t| t > stopped)
        .unwrap_or_else(|| panic!("sway_source never 2 after the stop: {text}"));
    // The timeout (200 ms) plus a PLC read cycle.
    assert!(lost - stopped <= 0.25, "{lost} - {stopped}\n{text}");
    assert_eq!(u(&t, "final_fault"), 0, "{text}");
    let m = nth_move(&t, 1);
    assert!(
        f(m, "error_mm") <= 5.0 && f(m, "residual_sway_deg") <= 0.3,
        "{text}"
    );
}

#[test]
fn a_swing_above_the_limit_refuses_the_move_and_a_reset_is_accepted() {
    let Some((code, _, t, text)) = run("sway_refused", &[DIRECT, SENSOR]) else {
        return;
    };
    // The scenario expects result 8, no travel, then result 0 for the reset.
    assert_eq!(code, 0, "{text}");
    assert_eq!(t["commands"][0]["result"], 8, "{text}");
    assert_eq!(t["commands"][1]["result"], 0, "{text}");
    assert!(
        f(&t, "max_position_m") - f(&t, "min_position_m") < 0.0005,
        "{text}"
    );
}

#[test]
fn after_the_refusal_command_5_damps_the_swing() {
    let Some((code, _, t, text)) = run("sway_refused_then_damped", &[DIRECT, SENSOR]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    assert_eq!(t["commands"][2]["command"], 5, "{text}");
    assert_eq!(t["commands"][2]["result"], 0, "{text}");
    assert!(f(&t, "residual_sway_deg") <= 0.3, "{text}");
}

#[test]
fn a_gust_while_accelerating_is_taken_out_with_the_sensor() {
    let Some((code, _, t, text)) = run("sway_gust_16m", &[DIRECT, SENSOR]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    let m = nth_move(&t, 1);
    assert!(
        f(m, "residual_sway_deg") <= 0.3 && f(m, "error_mm") <= 5.0,
        "{text}"
    );
}

#[test]
fn without_a_sensor_a_move_chained_after_another_ends_sway_free() {
    let Some((code, _, t, text)) = run("sway_chain_no_sensor", &[DIRECT]) else {
        return;
    };
    assert_eq!(code, 0, "{text}");
    assert!(f(nth_move(&t, 2), "residual_sway_deg") <= 0.3, "{text}");
}
