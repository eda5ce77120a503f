//! Guided commissioning rehearsed against crane-sim, over Modbus/TCP in real time:
//! the daemon with the embedded default config (dead time 0.15 s, the paper's
//! braking table) drives crane-sim's default plant (dead time 0.15 s and a 0.12 s
//! lag: the default is wrong for it), the PLC (crane-sim) sends command 7 on the
//! trolley, the daemon runs the direction check, the delay runs and the brake runs,
//! and the snippet it writes must match what `crane-sim commission` measures
//! in-process on the same plant as the daemon sees it, within 10 %.
//! `crane-planner commission` follows the run over the console meanwhile. The
//! scenario is `sim/scenarios/guided_commissioning.toml`.

use std::process::{Command, Stdio};

use crane_testkit::console::Daemon;
use crane_testkit::sim::{axis, describe, f, run_with_args, scenario, u};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// `[axes.trolley]`'s dead time and braking table of a config or snippet.
fn trolley(text: &str) -> (f64, Vec<(f64, f64)>) {
    let t: toml::Table = text.parse().unwrap_or_else(|e| panic!("{e}\n{text}"));
    let a = &t["axes"]["trolley"];
    let dead = a["dead_time_s"].as_float().expect("dead_time_s");
    let table = a["braking_table"]
        .as_array()
        .expect("braking_table")
        .iter()
        .map(|r| {
            let r = r.as_array().expect("row");
            (r[0].as_float().expect("v"), r[1].as_float().expect("d"))
        })
        .collect();
    (dead, table)
}

#[test]
fn guided_commissioning_against_crane_sim_matches_the_plant_within_10_percent() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = scenario("guided_commissioning");
    let state = dir.path().join("state");
    std::fs::create_dir(&state).expect("state dir");
    let config = dir.path().join("crane.toml");
    std::fs::write(
        &config,
        format!(
            "[learning]\nstate_dir = {:?}\n",
            state.display().to_string()
        ),
    )
    .expect("config");

    // The plant's truth, as the daemon sees it through a 10 ms PLC.
    let truth_path = dir.path().join("truth.toml");
    let truth = Command::new(BIN.sim())
        .args(["commission", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&truth_path)
        .stdout(Stdio::null())
        .output()
        .expect("crane-sim commission");
    assert!(truth.status.success(), "{}", describe(&truth));
    let (true_dead, true_table) =
        trolley(&std::fs::read_to_string(&truth_path).expect("truth config"));

    let d = Daemon::start(BIN, Some(&config));
    let console = format!("http://{}", d.http);
    let followed = dir.path().join("followed.toml");
    let follower = Command::new(BIN)
        .args([
            "commission",
            "--axis",
            "trolley",
            "--wait-s",
            "60",
            "--console",
        ])
        .arg(&console)
        .arg("--out")
        .arg(&followed)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("crane-planner commission");
    // The follower registers the run it waits for before the PLC starts it.
    std::thread::sleep(std::time::Duration::from_millis(500));

    let addr = d.modbus.to_string();
    let run = run_with_args(
        BIN,
        &[
            "--connect",
            &addr,
            "--scenario",
            &scenario.display().to_string(),
        ],
        &[],
    );
    let follower = follower.wait_with_output().expect("follower");
    let report: serde_json::Value = serde_json::from_slice(&run.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}\n{}", describe(&run), d.log()));
    let t = axis(&report, "trolley");
    let text = format!("{}\n--- daemon\n{}", describe(&run), d.log());
    assert_eq!(report["passed"], true, "{text}");
    assert_eq!(u(t, "final_fault"), 0, "{text}");
    assert!(f(t, "max_ref_step_mps") < 0.02, "{text}");
    eprintln!(
        "crane-sim: max sway {:.2}°, residual {:.2}°",
        f(t, "max_sway_deg"),
        f(t, "residual_sway_deg")
    );
    assert!(follower.status.success(), "{}", describe(&follower));
    // It followed the run step by step (progress on stderr).
    let followed_log = String::from_utf8_lossy(&follower.stderr);
    for step in [
        "step 1 of 13: direction check",
        "step 2 of 13: delay run",
        "step 13 of 13: brake run",
    ] {
        assert!(
            followed_log.contains(step),
            "{step:?} missing\n{followed_log}"
        );
    }
    let (_, status) = d.get("/api/status");
    let status: serde_json::Value = serde_json::from_str(&status).expect("status json");
    assert_eq!(
        status["commission"]["trolley"]["state"], "finished",
        "{status}"
    );
    assert_eq!(d.get("/api/commission/hoist").0, 404);
    assert_eq!(
        d.get("/api/commission/bridge.toml").0,
        404,
        "no run on the bridge"
    );

    let (code, json) = d.get("/api/commission/trolley");
    assert_eq!(code, 200);
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v["state"], "finished", "{json}");
    let (code, snippet) = d.get("/api/commission/trolley.toml");
    assert_eq!(code, 200, "{snippet}");
    let file = state.join("commission-trolley.toml");
    let mut written = None;
    for _ in 0..50 {
        if let Ok(s) = std::fs::read_to_string(&file) {
            written = Some(s);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert_eq!(written.as_deref(), Some(snippet.as_str()), "{text}");
    assert_eq!(
        std::fs::read_to_string(&followed).ok().as_deref(),
        Some(snippet.as_str())
    );

    let (dead, table) = trolley(&snippet);
    eprintln!("daemon: dead_time_s {dead:.4}, table {table:?}");
    eprintln!("crane-sim commission: dead_time_s {true_dead:.4}, table {true_table:?}");
    eprintln!("{snippet}");
    assert!(
        (dead - true_dead).abs() <= 0.1 * true_dead,
        "dead time {dead} vs the plant's {true_dead}\n{snippet}"
    );
    assert_eq!(table.len(), true_table.len(), "{snippet}");
    for (&(v, d_b), &(tv, td)) in table.iter().zip(&true_table) {
        assert!((v - tv).abs() < 1e-6, "speeds {v} vs {tv}");
        assert!(
            (d_b - td).abs() <= 0.1 * td,
            "d_b({v}) = {d_b} vs the plant's {td}\n{snippet}"
        );
    }
    let rope = snippet
        .lines()
        .find_map(|l| l.strip_prefix("braking_table_rope_length = "))
        .and_then(|r| r.trim().parse::<f64>().ok());
    assert_eq!(rope, Some(4.0), "{snippet}");
}
