//! Learning the crane, end to end over loopback: the real `crane-planner`
//! daemon, driven by the real `crane-sim` (simulated PLC + crane) or by a
//! Modbus client, with a real state directory.
//!
//! - what is learned survives a restart (the state file), and the first move
//!   after the restart starts with it;
//! - a corrupt state file: the daemon starts, logs it, keeps the file aside, moves;
//! - a changed braking table discards that axis's state, the others stay;
//! - command 4 (crane-sim scenario `learn_forget`).

use std::time::{Duration, Instant};

use crane_testkit::daemon::{rt, Daemon, Plc};
use crane_testkit::sim;
use serde_json::Value;
use tokio_modbus::client::Writer as _;

use crane_testkit::sim::{f as num, scenario};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// `crane-sim run ... --json`: (exit code, report, everything for a message).
fn sim(args: &[&str]) -> (i32, Value, String) {
    sim::report_of(&sim::run_with_args(BIN, args, &[]), "crane-sim")
}

fn trolley(report: &Value) -> &Value {
    sim::axis(report, "trolley")
}

/// Wait for a daemon log line containing every one of `needles`.
fn wait_log(d: &Daemon, seen: &mut Vec<String>, needles: &[&str], secs: u64) -> String {
    let end = Instant::now() + Duration::from_secs(secs);
    loop {
        seen.extend(d.log_lines());
        if let Some(l) = seen.iter().find(|l| needles.iter().all(|n| l.contains(n))) {
            return l.clone();
        }
        assert!(
            Instant::now() < end,
            "no log line with {needles:?} in:\n{}",
            seen.join("\n")
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The axis's learning registers read (delay s, speed ratio, moves).
async fn assert_learned(plc: &mut Plc, axis: &str, (delay_s, ratio, moves): (f32, f32, u16)) {
    let f = |name: &str| format!("{axis}.{name}");
    assert_eq!(plc.read_f32(&f("learned_delay_s")).await, delay_s);
    assert_eq!(plc.read_f32(&f("learned_speed_ratio")).await, ratio);
    assert_eq!(plc.read_u16(&f("learned_moves")).await, moves);
}

#[test]
fn what_was_learned_survives_a_restart_and_the_first_move_after_it_is_within_5_mm() {
    let dir = tempfile::tempdir().unwrap();
    let state_dir = dir.path().to_str().unwrap();
    // Run 1: the embedded default config on a crane that brakes twice as far
    // as its table; it learns over two moves.
    let (_, r1, text1) = sim::run_with_state(BIN, state_dir, "learn_restart");
    let t1 = trolley(&r1);
    let learned = &t1["learned"];
    assert!(
        learned["moves"].as_u64().unwrap_or(0) >= 1,
        "nothing learned in run 1\n{text1}"
    );
    let file = std::fs::read_to_string(dir.path().join("learned.json"))
        .unwrap_or_else(|e| panic!("no state file after run 1 ({e})\n{text1}"));
    let json: Value = serde_json::from_str(&file).expect("the state file is JSON");
    assert_eq!(json["format"], "crane-planner learned state");
    assert_eq!(json["version"], 3);
    let saved = &json["axes"]["trolley"];
    assert_eq!(
        saved["state"]["moves"].as_u64(),
        learned["moves"].as_u64(),
        "the file holds what the registers showed\n{file}"
    );
    assert_eq!(saved["learned_against"]["dead_time_s"], 0.15);
    assert!(
        json["axes"].get("bridge").is_none(),
        "the bridge learned nothing"
    );

    // Run 2: a fresh daemon on the same state dir; its first move starts with
    // what run 1 learned and stops within 5 mm.
    let (_, r2, text2) = sim::run_with_state(BIN, state_dir, "learn_after_restart");
    let t2 = trolley(&r2);
    let first = &t2["moves"][0];
    assert_eq!(
        first["learned_before"]["moves"], learned["moves"],
        "the restarted daemon did not load the state\n{text2}"
    );
    assert!(
        (num(&first["learned_before"], "delay_s") - num(learned, "delay_s")).abs() < 1e-6,
        "{text2}"
    );
    assert!(
        num(first, "error_mm") <= 5.0,
        "first move after the restart: {} mm\n{text2}",
        num(first, "error_mm")
    );
    assert_eq!(t2["final_fault"], 0, "{text2}");
}

#[test]
fn a_corrupt_state_file_is_logged_set_aside_and_the_daemon_moves() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("learned.json"), "{\"format\": \"crane-pl").unwrap();
    let d = Daemon::start(BIN, &["--state-dir", dir.path().to_str().unwrap()]);
    let mut seen = Vec::new();
    let line = wait_log(&d, &mut seen, &["learned state unusable"], 10);
    assert!(line.contains("WARN"), "a warning: {line}");
    wait_log(&d, &mut seen, &["ready"], 10);
    assert!(
        dir.path().join("learned.json.rejected").exists(),
        "the bad file is kept for diagnosis"
    );
    assert!(!dir.path().join("learned.json").exists());
    // It moves: crane-sim as the PLC on this daemon.
    let addr = d.addr.to_string();
    let (_, r, text) = sim(&[
        "--connect",
        &addr,
        "--scenario",
        scenario("short_move").to_str().unwrap(),
    ]);
    let t = trolley(&r);
    assert_eq!(t["final_stage"], 6, "{text}");
    assert_eq!(t["final_fault"], 0, "{text}");
    assert!(num(t, "final_error_mm") < 50.0, "{text}");
    assert_eq!(t["moves"].as_array().map(Vec::len), Some(1), "{text}");
    d.terminate();
}

#[test]
fn a_changed_braking_table_discards_only_that_axis_and_the_registers_show_it() {
    let dir = tempfile::tempdir().unwrap();
    let entry = |table: &str| {
        format!(
            "{{\"learned_against\": {{\"dead_time_s\": 0.15, \"braking_table_rope_length_m\": 4.0, \
             \"braking_table\": {table}}}, \"state\": {{\"delay_s\": 0.2, \"speed_ratio\": 0.985, \
             \"braking\": null, \"moves\": 3}}}}"
        )
    };
    let paper = "[[0.08, 0.017], [0.10, 0.020], [0.12, 0.024], [0.15, 0.030]]";
    let other = "[[0.08, 0.034], [0.10, 0.040], [0.12, 0.048], [0.15, 0.060]]";
    std::fs::write(
        dir.path().join("learned.json"),
        format!(
            "{{\"format\": \"crane-planner learned state\", \"version\": 2, \"axes\": {{\
             \"bridge\": {}, \"trolley\": {}}}}}",
            entry(other),
            entry(paper)
        ),
    )
    .unwrap();
    // $STATE_DIRECTORY, as systemd's StateDirectory= sets it.
    let d = Daemon::start_with_env(
        BIN,
        &[],
        &[("STATE_DIRECTORY", dir.path().to_str().unwrap())],
    );
    let mut seen = Vec::new();
    let line = wait_log(&d, &mut seen, &["learned state discarded", "bridge"], 10);
    assert!(line.contains("braking_table"), "names the key: {line}");
    wait_log(&d, &mut seen, &["learned state loaded", "trolley"], 10);
    rt().block_on(async {
        let mut plc = Plc::new(BIN, d.addr).await;
        // The log line comes as the state is loaded; the registers show it
        // from the next control cycle on (it may not have run yet on a busy machine).
        plc.next_cycle().await;
        assert_learned(&mut plc, "trolley", (0.2, 0.985, 3)).await;
        assert_learned(&mut plc, "bridge", (0.15, 1.0, 0)).await;
        // Read-only to the PLC, like every controller field.
        let a = plc.map.addr("trolley.learned_moves");
        let w = plc.ctx.write_single_register(a, 0).await.unwrap();
        assert!(w.is_err(), "a write to a controller field must be refused");
    });
    d.terminate();
}

/// A file of format version 1 (a braking model without the ramp term): the daemon
/// starts, keeps the delay, speed ratio and moves, logs that the braking model was
/// discarded, and does not set the file aside.
#[test]
fn a_version_1_state_file_keeps_the_delay_and_drops_its_braking_model() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("learned.json"),
        r#"{"format": "crane-planner learned state", "version": 1, "axes": {"trolley": {
          "learned_against": {"dead_time_s": 0.15, "braking_table_rope_length_m": 4.0,
            "braking_table": [[0.08, 0.017], [0.10, 0.020], [0.12, 0.024], [0.15, 0.030]]},
          "state": {"delay_s": 0.2, "speed_ratio": 0.985, "moves": 3, "braking": {
            "delay_s": 0.21, "slide_m": 0.001, "prior_delay_s": 0.2, "table_coast": [0.1, 0.0],
            "sums": [1.0, 0.1, 0.01, 0.02, 0.002], "measurements": 3}}}}}"#,
    )
    .unwrap();
    let d = Daemon::start(BIN, &["--state-dir", dir.path().to_str().unwrap()]);
    let mut seen = Vec::new();
    let line = wait_log(
        &d,
        &mut seen,
        &["learned braking model discarded", "trolley"],
        10,
    );
    assert!(
        line.contains("WARN") && line.contains("version 1"),
        "{line}"
    );
    // One sentence, not the source's indentation inside it.
    assert!(
        line.contains("version 1, whose braking model has no ramp term; braking starts"),
        "{line}"
    );
    let loaded = wait_log(&d, &mut seen, &["learned state loaded", "trolley"], 10);
    assert!(loaded.contains("braking_learned=false"), "{loaded}");
    wait_log(&d, &mut seen, &["ready"], 10);
    assert!(!dir.path().join("learned.json.rejected").exists());
    rt().block_on(async {
        let mut plc = Plc::new(BIN, d.addr).await;
        plc.next_cycle().await;
        assert_learned(&mut plc, "trolley", (0.2, 0.985, 3)).await;
    });
    d.terminate();
}

#[test]
fn command_4_is_refused_while_moving_and_forgets_at_standstill() {
    let (code, r, text) = sim(&[
        "--spawn-daemon",
        BIN.daemon(),
        "--no-commission",
        "--scenario",
        scenario("learn_forget").to_str().unwrap(),
    ]);
    let t = trolley(&r);
    let results: Vec<(u64, Option<u64>)> = t["commands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["command"].as_u64().unwrap(), c["result"].as_u64()))
        .collect();
    assert_eq!(
        results,
        vec![(1, Some(0)), (1, Some(0)), (4, Some(6)), (4, Some(0))],
        "{text}"
    );
    assert_eq!(t["learned"]["moves"], 0, "{text}");
    assert_eq!(code, 0, "{text}");
}
