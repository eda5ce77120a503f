//! What a user sees from `crane-sim run`: the report alone on stdout (JSON that
//! parses), progress on stderr showing only the axis that moves, and the
//! spawned daemon's whole log in a file the report names.

use std::process::{Command, Stdio};

use serde_json::Value;

use crane_testkit::sim::{describe, scenario};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

#[test]
fn report_on_stdout_progress_of_the_moving_axis_on_stderr_daemon_log_in_a_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let plots = dir.path().join("plots");
    // Not --quiet: the progress is what is under test. stderr is a pipe here,
    // so progress comes as plain lines, once a second.
    let out = Command::new(BIN.sim())
        .args([
            "run",
            "--json",
            "--spawn-daemon",
            BIN.daemon(),
            "--scenario",
        ])
        .arg(scenario("short_move"))
        .arg("--plot")
        .arg(&plots)
        .stdin(Stdio::null())
        .output()
        .expect("run crane-sim");
    let text = describe(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not the JSON report alone ({e})\n{text}"));

    // The daemon's log: named in the report, beside the plots, not empty.
    let log = report["daemon_log"]
        .as_str()
        .unwrap_or_else(|| panic!("no daemon_log in the report\n{text}"));
    assert_eq!(
        std::path::Path::new(log),
        plots.join("daemon.log"),
        "{text}"
    );
    let content = std::fs::read_to_string(log).expect("read the daemon log");
    assert!(
        content.contains("listening on") && content.lines().count() >= 3,
        "{content}"
    );

    // Progress: the trolley moves 1 → 2.5 m, the bridge stays idle all along.
    let stderr = String::from_utf8_lossy(&out.stderr);
    // A progress line starts with the scenario time: `  3.02 s trolley  cruise ...`.
    let progress: Vec<&str> = stderr
        .lines()
        .filter(|l| {
            l.trim_start()
                .split_once(" s ")
                .is_some_and(|(t, _)| t.parse::<f64>().is_ok())
        })
        .collect();
    let trolley = progress.iter().filter(|l| l.contains("trolley")).count();
    assert!(
        trolley >= 8,
        "too few trolley lines for a 12 s move\n{text}"
    );
    assert!(
        progress
            .iter()
            .any(|l| l.contains("trolley") && l.contains("arrived")),
        "no line for the trolley coming to rest\n{text}"
    );
    assert!(
        !progress.iter().any(|l| l.contains("bridge")),
        "the idle bridge appears in the progress\n{text}"
    );
    // The files written are reported on stderr, not mixed into the report.
    assert!(stderr.contains("speed_sway.png"), "{text}");
    assert!(plots.join("speed_sway.png").is_file(), "{text}");
}
