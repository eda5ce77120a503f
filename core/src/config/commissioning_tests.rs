//! The checks that catch bad commissioning numbers: the braking table as a
//! person measures it (rows counted from 1), typed values, "did you mean",
//! and problems from environment variables named as such.

use super::load::tests::env;
use super::*;

fn err(toml: &str) -> ConfigError {
    match from_toml_str(toml) {
        Ok(c) => panic!("accepted {toml:?}: {c:?}"),
        Err(e) => e,
    }
}

/// A trolley axis with `table` and `v_min` (the rest sound).
fn trolley(table: &str, v_min: f64) -> String {
    format!(
        "[axes.trolley]\nv_max = 1.0\nv_min = {v_min:?}\ndead_time_s = 0.15\n\
         braking_table = {table}\nbraking_table_rope_length = 4.0\nposition_limits = [0.0, 30.0]\n"
    )
}

const KEY: &str = "axes.trolley.braking_table";

#[track_caller]
fn one_table_problem(toml: &str, needle: &str) {
    let e = err(toml);
    assert_eq!(e.problems.len(), 1, "{e}");
    assert!(
        e.mentions(KEY, needle),
        "expected `{KEY}: ..{needle}..` in:\n{e}"
    );
}

/// Braking tables the config refuses (`table`, `v_min`), each with the one problem
/// it names: rows counted from 1, speeds rising, distances never falling, two
/// values a row, both finite and > 0, and v_min inside the table.
#[rustfmt::skip]
const REFUSED_TABLES: &[(&str, f64, &str)] = &[
    ("[[0.1, 0.02]]", 0.1, "has 1 row, at least 2"),
    ("[]", 0.1, "has 0 rows, at least 2"),
    ("[[0.08, 0.017], [0.10, 0.020], [0.12, 0.015]]", 0.1, "row 3: d_b 0.015 m at 0.12 m/s is below row 2's 0.02 m"),
    ("[[0.10, 0.020], [0.08, 0.017]]", 0.1, "row 2: v_b 0.08 m/s must be above row 1's 0.1 m/s"),
    ("[[0.10, 0.020], [0.10, 0.021]]", 0.1, "row 2: v_b 0.1 m/s must be above row 1's"),
    ("[[0.08, 0.017], [0.12, 0.024, 1.0]]", 0.1, "row 2 must be [v_b, d_b], got 3 values"),
    ("[[0.08, -0.017], [0.12, 0.024]]", 0.1, "row 1: v_b and d_b must be finite and > 0"),
    ("[[0.08, 0.017], [0.10, 0.020]]", 0.3, "covers v_b 0.08 to 0.1 m/s but not v_min = 0.3 m/s"),
    ("[[0.12, 0.024], [0.15, 0.030]]", 0.1, "not v_min = 0.1 m/s"),
];

#[test]
fn bad_tables_are_refused_naming_the_row_and_the_rule() {
    for &(table, v_min, needle) in REFUSED_TABLES {
        one_table_problem(&trolley(table, v_min), needle);
    }
}

#[test]
fn equal_distances_and_v_min_at_either_end_are_accepted() {
    assert!(from_toml_str(&trolley("[[0.08, 0.02], [0.12, 0.02]]", 0.1)).is_ok());
    for v_min in [0.08, 0.15] {
        assert!(from_toml_str(&trolley("[[0.08, 0.017], [0.15, 0.030]]", v_min)).is_ok());
    }
}

#[test]
fn a_v_min_the_user_did_not_write_raises_no_coverage_problem() {
    // The stand-in v_min is not checked against the table: only its absence is named.
    let e = err(&trolley("[[0.5, 0.1], [0.6, 0.12]]", 0.1).replace("v_min = 0.1\n", ""));
    assert!(e.mentions("axes.trolley.v_min", "missing"), "{e}");
    assert_eq!(e.problems.len(), 1, "{e}");
}

#[test]
fn the_embedded_table_passes_every_rule() {
    let c = Config::default();
    for a in &c.axes {
        assert_eq!(a.planner.braking_table().points().len(), 4);
    }
}

#[test]
fn unknown_keys_get_a_did_you_mean() {
    let e = err("[control]\ncycle_mss = 10\n");
    assert_eq!(
        e.to_string(),
        "control: unknown field `cycle_mss` (did you mean `cycle_ms`?)"
    );
    let e = err("[contrl]\ncycle_ms = 10\n");
    assert_eq!(
        e.to_string(),
        "contrl: unknown section (did you mean [control]?)"
    );
    let e = err(&format!(
        "{}v_mx = 1.0\n",
        trolley("[[0.08, 0.017], [0.12, 0.024]]", 0.1)
    ));
    assert!(
        e.mentions(
            "axes.trolley",
            "unknown field `v_mx` (did you mean `v_max`?)"
        ),
        "{e}"
    );
    // Nothing close: the keys that exist are listed instead.
    let e = err("[control]\nspeed = 10\n");
    assert!(e.mentions("control", "expected one of `cycle_ms`"), "{e}");
}

#[test]
fn a_quoted_number_in_the_file_is_refused_but_not_in_the_environment() {
    let e = err("[control]\ncycle_ms = \"10\"\n");
    assert_eq!(
        e.to_string(),
        "control.cycle_ms: must be an integer, got the string \"10\" \
         (a number in quotes is text in TOML: write 10 without the quotes)"
    );
    let c = load_with_env(None, env(&[("CRANE_PLANNER__CONTROL__CYCLE_MS", "20")])).unwrap();
    assert_eq!(c.control.cycle, std::time::Duration::from_millis(20));
}
