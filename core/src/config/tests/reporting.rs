//! How problems are reported: every problem of a file at once, one line each,
//! in a stable order, and none made up by the stand-ins for missing keys.

use super::{axes_with, axis_with, err, AXIS};

#[test]
fn typos_in_several_sections_are_all_reported() {
    let e = err(&format!(
        "[server]\nlistn = \"1.2.3.4:5\"\n[control]\ncycle_ms = \"x\"\n{}",
        axes_with("v_maxx = 1.0\nposition_noise_m = \"far\"")
            .replace("[axes.bridge]\n", "[axes.bridge]\nv_mx = 2\n")
    ));
    assert!(e.mentions("server", "unknown field `listn`"), "{e}");
    assert!(e.mentions("control.cycle_ms", "must be an integer"), "{e}");
    assert!(e.mentions("axes.bridge", "unknown field `v_mx`"), "{e}");
    assert!(
        e.problems.iter().any(|p| p.key.starts_with("axes.trolley")),
        "{e}"
    );
}

#[test]
fn all_problems_are_reported_one_line_each() {
    let e = err(&format!(
        "[control]\ncycle_ms = 0\n[log]\nlevel = \"\"\n{}",
        axis_with("trolley", "dead_time_s", "3.0").replace("v_min = 0.1", "v_min = 1.5")
    ));
    assert!(e.problems.len() >= 4, "{e}");
    assert_eq!(e.to_string().lines().count(), e.problems.len());
    for line in e.to_string().lines() {
        assert!(line.contains(": "), "{line}");
    }
}

#[test]
fn a_partial_axis_reports_its_relation_and_every_missing_key_at_once() {
    let e = err("[axes.trolley]\nv_max = 0.5\nv_min = 0.8\n");
    let lines: Vec<String> = e.to_string().lines().map(String::from).collect();
    assert!(
        e.mentions("axes.trolley.v_min", "must be below v_max (0.5), got 0.8"),
        "{e}"
    );
    for key in [
        "dead_time_s",
        "braking_table",
        "braking_table_rope_length",
        "position_limits",
    ] {
        assert!(
            e.mentions(&format!("axes.trolley.{key}"), "required key missing"),
            "{key}:\n{e}"
        );
    }
    assert_eq!(lines.len(), 5, "{e}");
}

/// Five problems of five kinds (unknown key, type, range, missing key,
/// overlapping addresses): five lines, one each, in a stable order.
#[test]
fn five_different_problems_give_five_lines() {
    let toml = format!(
        "[server]\nlisten = \"127.0.0.1:502\"\nmax_conections = 4\n\
         [control]\ncycle_ms = \"fast\"\n\
         [hoist]\nrope_length_limits = [30.0, 0.5]\n\
         [registers.addresses]\n\"trolley.position\" = 100\n\"trolley.target\" = 101\n\
         [axes.bridge]\n{AXIS}\n[axes.trolley]\n{}",
        AXIS.replace("dead_time_s = 0.15\n", "")
    );
    let e = err(&toml);
    assert!(
        e.mentions("server", "unknown field `max_conections`"),
        "{e}"
    );
    assert!(e.mentions("control.cycle_ms", "must be an integer"), "{e}");
    assert!(e.mentions("hoist.rope_length_limits", "below max"), "{e}");
    assert!(
        e.mentions("axes.trolley.dead_time_s", "required key missing"),
        "{e}"
    );
    assert!(
        e.mentions("registers.addresses.\"trolley.target\"", "overlaps"),
        "{e}"
    );
    assert_eq!(e.to_string().lines().count(), 5, "{e}");
    assert_eq!(err(&toml), e, "same order every run");
}

/// A stand-in (the default's value put in for a missing or mistyped key so the
/// rest can be checked) never produces a problem of its own.
#[test]
fn stand_ins_raise_no_problems_of_their_own() {
    // cycle_ms mistyped: its stand-in (10) must not make the frozen timeout
    // of 5 ms look wrong; v_max missing: its stand-in (1.0) must not be
    // compared with v_min.
    let e = err(&format!(
        "[control]\ncycle_ms = \"x\"\nheartbeat_timeout_ms = 5\n{}",
        axis_with("trolley", "v_min", "2.0")
            .replace("v_max = 1.0\n", "")
            .replace("[[0.08, 0.017], [0.15, 0.03]]", "[[1.5, 0.5], [2.5, 0.9]]")
    ));
    assert!(e.mentions("control.cycle_ms", "must be an integer"), "{e}");
    assert!(
        e.mentions("axes.trolley.v_max", "required key missing"),
        "{e}"
    );
    assert_eq!(e.problems.len(), 2, "{e}");
}
