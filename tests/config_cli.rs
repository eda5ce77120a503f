//! The configuration tools as a user runs them: the real `crane-planner`
//! binary's `check-config` and `map`, and what `run` accepts on its command
//! line (no Modbus traffic here; see `daemon_contract.rs` for that).

mod common;

use std::process::{Command, Output};

use common::BIN;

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
    let p = dir.path().join("crane.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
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
