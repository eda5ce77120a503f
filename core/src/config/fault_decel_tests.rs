//! `fault_decel_mps2`: the default, the accepted range and the planner's ramp as its floor.

use super::*;

fn with(line: &str) -> String {
    format!(
        "[hoist]\nrope_length_limits = [1.0, 20.0]\n[axes.trolley]\nv_max = 1.0\nv_min = 0.1\n\
         dead_time_s = 0.15\nbraking_table = [[0.08, 0.017], [0.10, 0.020]]\n\
         braking_table_rope_length = 4.0\nposition_limits = [0.0, 30.0]\n{line}\n"
    )
}

fn problem(line: &str) -> String {
    from_toml_str(&with(line)).expect_err("refused").to_string()
}

#[test]
fn absent_means_the_planners_ramp() {
    let c = from_toml_str(&with("")).unwrap();
    assert_eq!(c.axes[0].fault_decel_mps2, None);
    assert_eq!(Config::default().axes[0].fault_decel_mps2, None);
}

#[test]
fn a_steep_enough_value_is_kept() {
    let c = from_toml_str(&with("fault_decel_mps2 = 0.8")).unwrap();
    assert_eq!(c.axes[0].fault_decel_mps2, Some(0.8));
}

#[test]
fn gentler_than_the_planners_ramp_at_the_shortest_rope_is_refused() {
    // v_max / T(1 m) = 0.498 m/s².
    let e = problem("fault_decel_mps2 = 0.3");
    assert!(
        e.contains("axes.trolley.fault_decel_mps2") && e.contains("0.498"),
        "{e}"
    );
}

#[test]
fn a_max_raises_the_floor() {
    let e = problem("profile = \"direct\"\na_max = 1.5\nfault_decel_mps2 = 1.0");
    assert!(e.contains("fault_decel_mps2") && e.contains("a_max"), "{e}");
    assert!(from_toml_str(&with(
        "profile = \"direct\"\na_max = 1.5\nfault_decel_mps2 = 2.0"
    ))
    .is_ok());
}

#[test]
fn non_finite_zero_negative_and_absurd_values_are_refused() {
    for v in ["0.0", "-1.0", "nan", "inf", "11.0"] {
        let e = problem(&format!("fault_decel_mps2 = {v}"));
        assert!(e.contains("axes.trolley.fault_decel_mps2"), "{v}: {e}");
    }
}
