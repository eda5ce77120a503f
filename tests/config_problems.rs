//! Every configuration problem in one run, as a user sees it: `check-config`
//! and `run` of the real binary print one line per problem after a count.

use std::process::Command;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// The problem lines of a refused config (those after the count line).
fn problem_lines(args: &[&str], file: &std::path::Path) -> Vec<String> {
    let out = Command::new(BIN)
        .args(args)
        .arg(file)
        .output()
        .expect("run crane-planner");
    assert!(!out.status.success(), "accepted {}", file.display());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("listening on"), "{err}");
    let mut lines = err.lines();
    let head = lines.next().unwrap_or_default();
    assert!(head.contains("configuration refused"), "{err}");
    let rest: Vec<String> = lines.map(String::from).collect();
    let n: usize = head
        .split("refused, ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count in {head:?}"));
    assert_eq!(n, rest.len(), "{err}");
    rest
}

fn both(file: &std::path::Path) -> Vec<String> {
    let check = problem_lines(&["check-config"], file);
    let run = problem_lines(&["run", "--listen", "127.0.0.1:0", "--config"], file);
    assert_eq!(check, run, "check-config and run disagree");
    check
}

#[test]
fn a_partial_trolley_axis_names_the_relation_and_every_missing_key() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("c.toml");
    std::fs::write(&f, "[axes.trolley]\nv_max = 0.5\nv_min = 0.8\n").unwrap();
    let lines = both(&f);
    assert_eq!(
        lines,
        [
            "axes.trolley.braking_table: required key missing",
            "axes.trolley.braking_table_rope_length: required key missing",
            "axes.trolley.dead_time_s: required key missing",
            "axes.trolley.position_limits: required key missing",
            "axes.trolley.v_min: must be below v_max (0.5), got 0.8",
        ]
    );
}

#[test]
fn five_problems_of_five_kinds_print_five_lines() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("c.toml");
    std::fs::write(
        &f,
        r#"
[server]
listen = "127.0.0.1:0"
max_conections = 4          # unknown key (typo)
writers = ["127.0.0.2"]
reserved_for_writers = 8    # relation: not below max_connections (8)

[control]
cycle_ms = "fast"           # type

[hoist]
rope_length_limits = [0.5, 300.0, 2.0]   # shape

[registers.addresses]
"trolley.position" = 100
"trolley.target" = 101      # overlaps trolley.position
"#,
    )
    .unwrap();
    let lines = both(&f);
    assert_eq!(lines.len(), 5, "{lines:#?}");
    for (key, needle) in [
        ("server:", "unknown field `max_conections`"),
        (
            "server.reserved_for_writers:",
            "below server.max_connections (8)",
        ),
        ("control.cycle_ms:", "must be an integer"),
        ("hoist.rope_length_limits:", "[min, max]"),
        ("registers.addresses.\"trolley.target\":", "overlaps"),
    ] {
        assert!(
            lines
                .iter()
                .any(|l| l.starts_with(key) && l.contains(needle)),
            "{key} {needle}: {lines:#?}"
        );
    }
}
