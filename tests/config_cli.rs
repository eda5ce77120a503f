//! The configuration tools as a user runs them: the real `crane-planner`
//! binary's `check-config` and `map`, and what `run` accepts on its command
//! line (no Modbus traffic here; see `daemon_contract.rs` for that).

use crane_testkit::daemon;

use std::process::{Command, Output};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run crane-planner")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// `text` as a config file in a fresh directory (gone with the `TempDir`).
fn config(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = daemon::config_file(&dir, text);
    (dir, path)
}

/// Moving one field with `[registers.addresses]` changes that field's row of
/// `map --format csv` and no other; `check-config` names it.
#[test]
fn moving_one_field_changes_that_row_of_the_map_only() {
    let default = run(&["map", "--format", "csv"]);
    assert!(default.status.success(), "{}", stderr(&default));
    let (_dir, file) = config("[registers.addresses]\n\"trolley.position\" = 100\n");
    let f = file.to_str().unwrap();
    let moved = run(&["map", "--format", "csv", "--config", f]);
    assert!(moved.status.success(), "{}", stderr(&moved));
    let rows = |o: &Output| -> std::collections::BTreeMap<String, String> {
        stdout(o)
            .lines()
            .skip(1)
            .map(|l| (l.split(',').next().unwrap().to_string(), l.to_string()))
            .collect()
    };
    let (d, m) = (rows(&default), rows(&moved));
    assert_eq!(d.len(), m.len());
    let differ: Vec<&String> = d.keys().filter(|k| d[*k] != m[*k]).collect();
    assert_eq!(differ, ["trolley.position"], "rows that changed");
    assert!(m["trolley.position"].starts_with("trolley.position,100,f32,"));
    assert!(d["controller.heartbeat"].starts_with("controller.heartbeat,15,"));

    let check = run(&["check-config", f]);
    assert!(check.status.success(), "{}", stderr(&check));
    let out = stdout(&check);
    assert!(out.contains(": valid (2 axes,"), "{out}");
    assert!(
        out.contains("1 field moved by [registers.addresses]"),
        "{out}"
    );
    assert!(out.contains("  trolley.position: 9 -> 100\n"), "{out}");
    assert_eq!(out.lines().count(), 3, "{out}");
}

/// A field moved onto another is refused, both named with their addresses.
#[test]
fn a_field_moved_onto_another_is_refused_naming_both() {
    let (_dir, file) = config("[registers.addresses]\n\"bridge.mode\" = 15\n");
    let o = run(&["check-config", file.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(
            "registers.addresses.\"bridge.mode\": 15..=15 overlaps \"controller.heartbeat\" at 15..=15"
        ),
        "{err}"
    );
}

/// The problem lines `check-config` prints for `text` (it must refuse it).
fn refused(text: &str, env: &[(&str, &str)]) -> Vec<String> {
    let (_dir, file) = config(text);
    let o = Command::new(BIN)
        .arg("check-config")
        .arg(&file)
        .envs(env.iter().copied())
        .output()
        .expect("run crane-planner");
    assert!(!o.status.success(), "accepted:\n{text}");
    stderr(&o).lines().skip(1).map(String::from).collect()
}

fn trolley(table: &str, v_min: &str) -> String {
    format!(
        "[axes.trolley]\nv_max = 1.0\nv_min = {v_min}\ndead_time_s = 0.15\n\
         braking_table = {table}\nbraking_table_rope_length = 4.0\nposition_limits = [0.0, 30.0]\n"
    )
}

/// The braking tables of a bad commissioning day, each refused under its key
/// with the row (counted from 1) and the fix.
#[test]
fn bad_braking_tables_are_refused_with_the_key() {
    let key = "axes.trolley.braking_table: ";
    for (table, v_min, needle) in [
        ("[[0.1, 0.02]]", "0.1", "has 1 row, at least 2 are needed"),
        (
            "[[0.08, 0.017], [0.10, 0.015]]",
            "0.1",
            "row 2: d_b 0.015 m at 0.1 m/s is below row 1's 0.017 m",
        ),
        (
            "[[0.08, 0.017], [0.10, 0.020]]",
            "0.3",
            "covers v_b 0.08 to 0.1 m/s but not v_min = 0.3 m/s",
        ),
    ] {
        let lines = refused(&trolley(table, v_min), &[]);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(
            lines[0].starts_with(key) && lines[0].contains(needle),
            "{table}: {lines:?}"
        );
    }
}

#[test]
fn a_quoted_number_is_refused_and_a_typo_gets_a_suggestion() {
    assert_eq!(
        refused("[control]\ncycle_ms = \"10\"\n", &[]),
        ["control.cycle_ms: must be an integer, got the string \"10\" (a number in quotes is text in TOML: write 10 without the quotes)"]
    );
    assert_eq!(
        refused("[control]\nheartbeat_timeot_ms = 400\n", &[]),
        ["control: unknown field `heartbeat_timeot_ms` (did you mean `heartbeat_timeout_ms`?)"]
    );
}

/// A bad environment variable is named as one, not as a key of the file.
#[test]
fn environment_problems_name_the_variable() {
    assert_eq!(
        refused(
            "[control]\ncycle_ms = 10\n",
            &[("CRANE_PLANNER__CONTROL__CYCLE_MS", "0")]
        ),
        ["CRANE_PLANNER__CONTROL__CYCLE_MS (environment variable): must be in 1..=1000, got 0"]
    );
}

#[test]
fn one_axis_is_one_axis() {
    let (_dir, file) = config(&trolley("[[0.08, 0.017], [0.12, 0.024]]", "0.1"));
    let o = run(&["check-config", file.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains(": valid (1 axis, "), "{}", stdout(&o));
}

/// `--listen` and `--http` take a host name; `--state-dir ""` means what
/// `state_dir = ""` means (in memory only); the daemon serves Modbus there.
#[test]
fn run_takes_host_names_and_an_empty_state_dir() {
    let d = daemon::Daemon::start(
        BIN,
        &[
            "--listen",
            "localhost:0",
            "--http",
            "localhost:0",
            "--state-dir",
            "",
        ],
    );
    assert!(d.addr.ip().is_loopback(), "{}", d.addr);
    // IPv4 first, where localhost has an IPv4 address: PLCs speak IPv4.
    let v4 = std::net::ToSocketAddrs::to_socket_addrs("localhost:0")
        .unwrap()
        .any(|a| a.is_ipv4());
    assert_eq!(d.addr.is_ipv4(), v4, "{}", d.addr);
    daemon::assert_control_cycles_run(BIN, d.addr);
    let log = d.log_lines().join("\n");
    assert!(log.contains("console at http://"), "{log}");
    assert!(log.contains("kept in memory only"), "{log}");
    let st = d.terminate();
    assert!(st.success(), "{st:?}");
}

/// An address in use is one line, its OS error once.
#[test]
fn an_address_in_use_is_reported_once() {
    let d = daemon::Daemon::start(BIN, &["--http", ""]);
    let addr = d.addr.to_string();
    let o = run(&["run", "--listen", &addr, "--http", ""]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.matches("Address already in use").count(), 1, "{err}");
    assert!(err.contains(&format!("cannot listen on {addr}")), "{err}");
}

/// `server.unit_ids` as docs/PLC.md states it, against the real daemon: a
/// listed unit id is served; any other is answered with exception 0B
/// (gateway target device failed to respond), and nothing is written.
#[test]
fn unit_ids_outside_the_list_answer_exception_0b() {
    use tokio_modbus::prelude::{ExceptionCode, Reader, Writer};
    let dir = tempfile::tempdir().unwrap();
    let file = daemon::config_file(&dir, "[server]\nunit_ids = [7]\n");
    let d = daemon::Daemon::start(BIN, &["--config", file.to_str().unwrap(), "--http", ""]);
    let map = daemon::Map::from_binary(BIN, None);
    let (hb, target) = (map.addr("controller.heartbeat"), map.addr("trolley.target"));
    daemon::rt().block_on(async {
        let mut ok = daemon::connect(d.addr, 7).await;
        assert!(matches!(ok.read_holding_registers(hb, 1).await, Ok(Ok(_))));
        for unit in [0u8, 1, 255] {
            let mut ctx = daemon::connect(d.addr, unit).await;
            assert_eq!(
                ctx.read_holding_registers(hb, 1).await.unwrap(),
                Err(ExceptionCode::GatewayTargetDevice),
                "unit {unit}"
            );
            assert_eq!(
                ctx.write_multiple_registers(target, &[0x4120, 0])
                    .await
                    .unwrap(),
                Err(ExceptionCode::GatewayTargetDevice),
                "unit {unit}"
            );
        }
        let words = ok.read_holding_registers(target, 2).await.unwrap().unwrap();
        assert_eq!(words, [0, 0], "nothing written through an unserved unit id");
    });
}
