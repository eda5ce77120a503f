use super::*;

fn press() -> Zone {
    Zone {
        id: Some(2),
        name: "press 2".into(),
        ranges_m: vec![Some((10.0, 14.0)), Some((3.0, 6.0))],
        clearance_m: 0.2,
    }
}

#[test]
fn a_box_is_met_strictly_inside_its_grown_ranges() {
    let z = press();
    assert!(z.contains(&[12.0, 4.0], 0.0));
    assert!(z.contains(&[9.85, 2.85], 0.0));
    // On the grown edge: clear.
    assert!(!z.contains(&[9.8, 4.0], 0.0));
    assert!(!z.contains(&[12.0, 6.2], 0.0));
    // The margin grows it further.
    assert!(z.contains(&[9.8, 4.0], 0.1));
    // An extent crossing it meets it though neither end is inside.
    assert!(z.meets(&[(5.0, 19.0), (4.0, 4.0)], 0.0));
    assert!(!z.meets(&[(5.0, 19.0), (1.0, 2.7)], 0.0));
}

#[test]
fn a_band_spans_the_axes_it_does_not_constrain() {
    let wall = Zone {
        id: None,
        name: "wall".into(),
        ranges_m: vec![None, Some((3.0, 6.0))],
        clearance_m: 0.0,
    };
    assert!(wall.contains(&[-1000.0, 4.0], 0.0));
    assert!(!wall.contains(&[12.0, 7.0], 0.0));
    assert_eq!(wall.grown_range(0, 0.0), None);
    assert_eq!(wall.label(), "\"wall\"");
    assert_eq!(press().label(), "\"press 2\" (id 2)");
}

#[test]
fn the_sway_bound_is_the_pendulum_peak_with_its_factor() {
    // v_max 1 m/s over one period at 4 m: a = 0.249 m/s², bound 2.5·a·l/g.
    let a = 1.0 / crate::planner::sway_period_s(4.0);
    let b = sway_offset_bound_m(a, 4.0);
    assert!((b - 2.5 * a * 4.0 / 9.81).abs() < 1e-12);
    assert!((0.2..0.3).contains(&b), "{b}");
    assert_eq!(sway_offset_bound_m(f64::NAN, 4.0), 0.0);
}
