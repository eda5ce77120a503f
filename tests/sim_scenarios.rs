//! End to end over loopback: the real `crane-planner` daemon driven by the real
//! `crane-sim` binary (the simulated PLC + crane), in real time.
//!
//! Each test starts its own daemon on a free port (`--spawn-daemon`), so the
//! tests run in parallel. Moves are real time: the paper's 8 m move takes
//! ~17 s, the fault scenarios 8–25 s.

use std::process::{Command, Stdio};

use serde_json::Value;

use crane_testkit::sim;
use crane_testkit::sim::{axis, describe, f, run_json, scenario, u};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

fn run(name: &str, extra: &[&str]) -> (i32, Value, String) {
    sim::run(BIN, name, extra, &[])
}

/// [`run`] of scenario `name` with no extra arguments, and its trolley axis's
/// report (copied out): (exit code, report, trolley, description).
fn run_trolley(name: &str) -> (i32, Value, Value, String) {
    let (code, r, text) = run(name, &[]);
    let t = axis(&r, "trolley").clone();
    (code, r, t, text)
}

/// The axis ended in `fault` with a controlled stop: stage 8, drive at rest,
/// the reference never jumped (a ramp at a0 changes it by ~0.0025 m/s per
/// 10 ms cycle; a jump to 0 from cruise would be ~1 m/s).
fn assert_fault_stop(name: &str, fault: u64) {
    let (code, _, t, text) = run_trolley(name);
    assert_eq!(u(&t, "final_fault"), fault, "{name}\n{text}");
    assert_eq!(u(&t, "final_stage"), 8, "{name}\n{text}");
    assert_eq!(t["stopped"], true, "{name}\n{text}");
    assert!(t["faults_seen"]
        .as_array()
        .is_some_and(|a| a.contains(&Value::from(fault))));
    assert!(
        f(&t, "max_ref_step_mps") < 0.05,
        "{name}: reference jumped\n{text}"
    );
    assert!(
        f(&t, "max_speed_ref_mps") > 0.5,
        "{name}: the move never got going\n{text}"
    );
    assert_eq!(code, 0, "{name}: expectations\n{text}");
}

#[test]
fn paper_8m_move_stops_within_5_mm_and_half_a_degree() {
    let (code, r, t, text) = run_trolley("paper_8m");
    assert!(f(&t, "final_error_mm") <= 5.0, "{text}");
    assert!(f(&t, "residual_sway_deg") <= 0.5, "{text}");
    assert_eq!(u(&t, "final_stage"), 6, "{text}");
    assert_eq!(u(&t, "final_fault"), 0, "{text}");
    // The paper's profile: t1 ≈ 4 s, cruise, 3.6 s decel, ~4 s creep, brake.
    let time = f(&t, "move_time_s");
    assert!((13.0..22.0).contains(&time), "move time {time}\n{text}");
    assert_eq!(r["passed"], true, "{text}");
    assert_eq!(code, 0, "{text}");
    // The bridge was never commanded and never moved.
    assert!(f(axis(&r, "bridge"), "max_speed_ref_mps") == 0.0, "{text}");
}

#[test]
fn controlled_stop_mid_move_ramps_to_standstill_without_fault() {
    let (code, _, t, text) = run_trolley("stop_mid_move");
    assert_eq!(u(&t, "final_fault"), 0, "{text}");
    assert_eq!(u(&t, "final_stage"), 0, "{text}");
    assert!(f(&t, "max_ref_step_mps") < 0.05, "{text}");
    // Stopped well short of the 9 m target, after reaching cruise.
    assert!(f(&t, "final_position_m") < 8.0, "{text}");
    assert!(f(&t, "max_speed_ref_mps") > 0.9, "{text}");
    assert_eq!(code, 0, "{text}");
}

#[test]
fn heartbeat_stop_faults_every_axis_with_code_1() {
    assert_fault_stop("heartbeat_lost", 1);
}

#[test]
fn laser_jump_is_fault_2() {
    assert_fault_stop("laser_jump", 2);
}

#[test]
fn laser_stuck_is_fault_3() {
    assert_fault_stop("laser_stuck", 3);
}

#[test]
fn laser_dropout_is_fault_3_then_reset_and_a_new_move_arrives() {
    let (code, _, t, text) = run_trolley("laser_dropout");
    assert_eq!(t["faults_seen"], serde_json::json!([3]), "{text}");
    assert_eq!(u(&t, "final_fault"), 0, "{text}");
    assert_eq!(u(&t, "final_stage"), 6, "{text}");
    assert!(f(&t, "final_error_mm") <= 5.0, "{text}");
    assert!(f(&t, "max_ref_step_mps") < 0.05, "{text}");
    assert_eq!(code, 0, "{text}");
}

#[test]
fn dropped_connection_stops_the_axis_and_nothing_moves_after_reconnect() {
    let (code, r, t, text) = run_trolley("connection_drop");
    assert_eq!(u(&t, "final_fault"), 1, "{text}");
    assert_eq!(t["stopped"], true, "{text}");
    assert!(u(&r, "connects") >= 2, "never reconnected\n{text}");
    assert_eq!(r["daemon_lost"], true, "{text}");
    // after_s / max_travel_m in the scenario: no motion on the old command.
    assert_eq!(code, 0, "{text}");
}

#[test]
fn short_connection_blip_is_ridden_through_and_the_move_arrives() {
    let (code, r, t, text) = run_trolley("connection_blip");
    assert!(u(&r, "connects") >= 2, "never reconnected\n{text}");
    assert_eq!(u(&t, "final_stage"), 6, "{text}");
    assert!(f(&t, "final_error_mm") <= 5.0, "{text}");
    assert_eq!(code, 0, "{text}");
}

#[test]
fn restarted_daemon_comes_up_idle_and_never_runs_the_old_command() {
    let (code, r, t, text) = run_trolley("daemon_restart");
    assert!(u(&r, "connects") >= 2, "never reconnected\n{text}");
    assert_eq!(
        u(&t, "final_stage"),
        0,
        "the new daemon moved on a stale command\n{text}"
    );
    assert_eq!(t["stopped"], true, "{text}");
    assert!(f(&t, "final_position_m") < 6.0, "{text}");
    assert_eq!(code, 0, "{text}");
}

#[test]
fn demo_writes_trace_and_plots_and_stops_the_daemon_with_exit_0() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = Command::new(BIN.sim())
        .args(["demo", "--out"])
        .arg(dir.path())
        .arg("--scenario")
        .arg(scenario("short_move"))
        .stdin(Stdio::null())
        .output()
        .expect("run demo");
    let text = describe(&out);
    assert!(out.status.success(), "{text}");
    // stdout: the report only; stderr: what crane-sim did.
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.starts_with("scenario short_move:"), "{text}");
    assert!(
        stdout.trim_end().ends_with("PASS: every expectation met"),
        "{text}"
    );
    assert!(stderr.contains("daemon stopped with SIGTERM"), "{text}");
    assert!(stderr.contains("wrote "), "{text}");
    let log = dir.path().join("daemon.log");
    assert!(
        stdout.contains(&format!("daemon log: {}", log.display())),
        "{text}"
    );
    let log = std::fs::read_to_string(&log).expect("daemon.log");
    assert!(log.contains("listening on"), "{log}");
    let csv = std::fs::read_to_string(dir.path().join("trace.csv")).expect("trace.csv");
    assert!(csv.starts_with("t_s,axis,speed_ref_mps,speed_mps,position_m,laser_m,sway_deg,stage"));
    assert!(csv.lines().count() > 500, "{text}");
    let svg = std::fs::read_to_string(dir.path().join("speed_sway.svg")).expect("svg");
    assert!(svg.contains("sway (deg)"));
    let png = std::fs::read(dir.path().join("speed_sway.png")).expect("png");
    assert_eq!(png.get(1..4), Some(&b"PNG"[..]));
}

#[test]
fn commissioned_config_drives_a_daemon_the_operator_started() {
    // The operator's workflow with --connect: commission, start the daemon
    // with that config, point the sim at it with the same config.
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = dir.path().join("crane.toml");
    let out = Command::new(BIN.sim())
        .args(["commission", "--scenario"])
        .arg(scenario("short_move"))
        .arg("--out")
        .arg(&cfg)
        .output()
        .expect("commission");
    assert!(out.status.success(), "{}", describe(&out));
    let check = Command::new(BIN)
        .arg("check-config")
        .arg(&cfg)
        .output()
        .expect("check");
    assert!(check.status.success(), "{}", describe(&check));

    // The log is drained to its end: a full pipe would stall the daemon's logging.
    let (mut daemon, log) = crane_testkit::log::spawn(
        Command::new(BIN)
            .args(["run", "--listen", "127.0.0.1:0", "--config"])
            .arg(&cfg),
    );
    let addr = loop {
        let line = log
            .recv_timeout(std::time::Duration::from_secs(15))
            .expect("listening on line");
        if let Some(a) = crane_testkit::log::addr_after(&line, "listening on ", &[' ']) {
            break a.to_string();
        }
    };
    let out = Command::new(BIN.sim())
        .args(["run", "--quiet", "--json", "--connect", &addr, "--config"])
        .arg(&cfg)
        .arg("--scenario")
        .arg(scenario("short_move"))
        .output()
        .expect("sim");
    let _ = daemon.kill();
    let _ = daemon.wait();
    let text = describe(&out);
    let r: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert!(f(axis(&r, "trolley"), "final_error_mm") <= 5.0, "{text}");
    assert!(out.status.success(), "{text}");
}

#[test]
fn unmet_expectations_exit_1_and_errors_exit_2() {
    // Nobody listens on this port: the run cannot start.
    let out = Command::new(BIN.sim())
        .args(["run", "--quiet", "--connect", "127.0.0.1:9", "--scenario"])
        .arg(scenario("daemon_restart"))
        .output()
        .expect("sim");
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--spawn-daemon"));

    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\nrope_length_m = 4.0\nno_such_key = 1\n").expect("write");
    let out = Command::new(BIN.sim())
        .args(["run", "--quiet", "--connect", "127.0.0.1:9", "--scenario"])
        .arg(&bad)
        .output()
        .expect("sim");
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no_such_key"),
        "{}",
        describe(&out)
    );

    // Nobody listens: the PLC never gets an answer, nothing was tested.
    let out = Command::new(BIN.sim())
        .args([
            "run",
            "--quiet",
            "--json",
            "--connect",
            "127.0.0.1:9",
            "--scenario",
        ])
        .arg(scenario("short_move"))
        .output()
        .expect("sim");
    let text = describe(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    let r: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(r["started"], false, "{text}");
    assert!(
        r["failures"][0]
            .as_str()
            .is_some_and(|m| m.contains("no answer")),
        "{text}"
    );

    // A reachable daemon but an impossible expectation: exit 1, report says why.
    let tight = dir.path().join("tight.toml");
    std::fs::write(
        &tight,
        "name = \"tight\"\nrope_length_m = 4.0\n[axes.trolley]\ninitial_position_m = 1.0\n\
         [[steps]]\nkind = \"move\"\naxis = \"trolley\"\ntarget_m = 40.0\nexpect_result = 0\n\
         [[expect]]\naxis = \"trolley\"\nfault = 0\n",
    )
    .expect("write");
    let out = run_json(BIN, &tight, &[], &[]);
    let text = describe(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let r: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{text}"));
    // Target outside the limits: rejected with 4, latched at standstill.
    assert_eq!(u(axis(&r, "trolley"), "final_fault"), 4, "{text}");
    assert_eq!(r["passed"], false);
}

/// Manual mode (issue 11): a scripted joystick through crane-sim, real time.
#[test]
fn manual_joystick_release_leaves_no_sway() {
    for name in ["manual_joystick", "manual_steps"] {
        let (code, _, t, text) = run_trolley(name);
        assert!(f(&t, "residual_sway_deg") <= 0.3, "{name}\n{text}");
        assert!(
            f(&t, "max_speed_ref_mps") > 0.5,
            "{name}: never moved\n{text}"
        );
        assert_eq!(u(&t, "final_stage"), 9, "{name}\n{text}");
        assert_eq!(code, 0, "{name}: expectations\n{text}");
    }
}

/// Manual mode: held towards the upper limit, it stops inside it; a heartbeat lost
/// while moving is fault 1 and a ramped stop.
#[test]
fn manual_soft_limit_and_heartbeat_loss() {
    let (code, _, t, text) = run_trolley("manual_soft_limit");
    let at = f(&t, "final_position_m");
    assert!((29.5..=30.0).contains(&at), "stopped at {at}\n{text}");
    assert_eq!(code, 0, "{text}");
    assert_fault_stop("manual_heartbeat_lost", 1);
}

/// Hoisting while travelling: the 8 m move with the rope 4 → 5.5 m at 0.3 m/s.
#[test]
fn hoisting_while_travelling_keeps_5_mm_and_half_a_degree() {
    for name in ["hoist_8m", "hoist_8m_decel"] {
        let (code, _, t, text) = run_trolley(name);
        assert!(f(&t, "final_error_mm") <= 5.0, "{name}\n{text}");
        assert!(f(&t, "residual_sway_deg") <= 0.5, "{name}\n{text}");
        assert_eq!(code, 0, "{name}\n{text}");
    }
}

/// Destinations and protected zones (issue 24) on the untuned crane, both axes
/// `direct`, config by the book (`--no-commission`): bridge 5 → 19 m and
/// trolley 1 → 8 m by destination id across the press; the simulated load
/// (trolley + l·sin θ) never enters it (checked by crane-sim every PLC cycle),
/// both axes within 5 mm and 0.3°, in at most 1.3 × the bridge's unobstructed
/// move.
#[test]
fn a_destination_across_the_press_is_sequenced_clear_of_it_in_time() {
    let env = [
        ("CRANE_PLANNER__AXES__BRIDGE__PROFILE", "direct"),
        ("CRANE_PLANNER__AXES__TROLLEY__PROFILE", "direct"),
    ];
    let book = ["--no-commission"];
    let (code, r, text) = sim::run(BIN, "zone_press", &book, &env);
    assert_eq!(code, 0, "{text}");
    assert!(r["zones"]["entered"].is_null(), "{text}");
    for name in ["bridge", "trolley"] {
        let a = axis(&r, name);
        assert!(f(a, "final_error_mm") <= 5.0, "{name}\n{text}");
        assert!(f(a, "residual_sway_deg") <= 0.3, "{name}\n{text}");
    }
    let sequenced_s =
        f(axis(&r, "trolley"), "move_time_s").max(f(axis(&r, "bridge"), "move_time_s"));
    let (code, free, text_free) = sim::run(BIN, "zone_press_unobstructed", &book, &env);
    assert_eq!(code, 0, "{text_free}");
    let free_s = f(axis(&free, "bridge"), "move_time_s");
    assert!(
        sequenced_s <= 1.3 * free_s,
        "sequenced {sequenced_s:.2} s vs unobstructed {free_s:.2} s\n{text}"
    );
}

/// A destination inside the press and a move with no clear path: 9; an
/// unknown id: 10; nothing moves. Manual mode with the bridge in the press's
/// span: the joystick stops the trolley before the clearance edge, sway-free.
#[test]
fn refused_moves_never_move_and_the_joystick_stops_before_the_press() {
    let (code, r, text) = sim::run(BIN, "zone_press_refused", &["--no-commission"], &[]);
    assert_eq!(code, 0, "{text}");
    for name in ["bridge", "trolley"] {
        let a = axis(&r, name);
        assert_eq!(
            f(a, "min_position_m"),
            f(a, "max_position_m"),
            "{name} moved\n{text}"
        );
    }
    let (code, r, text) = sim::run(BIN, "zone_press_manual", &["--no-commission"], &[]);
    assert_eq!(code, 0, "{text}");
    let t = axis(&r, "trolley");
    assert!(f(t, "max_position_m") <= 2.8, "{text}");
    assert!(
        f(t, "max_position_m") > 2.0,
        "stopped far too early\n{text}"
    );
    assert!(f(t, "residual_sway_deg") <= 0.3, "{text}");
    assert!(r["zones"]["entered"].is_null(), "{text}");
}
