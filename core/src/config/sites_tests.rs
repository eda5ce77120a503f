use crate::config::from_toml_str;

const PRESS: &str = r#"
[[destinations]]
id = 1
name = "press 2 infeed"
bridge = 12.5
trolley = 2.5

[[destinations]]
id = 2
name = "truck lane"
trolley = 8

[[zones]]
name = "press 2"
id = 7
bridge = [10.0, 14.0]
trolley = [3.0, 6.0]
clearance_m = 0.2
"#;

#[test]
fn destinations_and_zones_are_read_per_axis_in_config_order() {
    let c = from_toml_str(PRESS).unwrap();
    assert_eq!(c.destinations.len(), 2);
    let d = c.destination(1).unwrap();
    assert_eq!(d.name, "press 2 infeed");
    // Axes in config order: bridge, trolley.
    assert_eq!(d.coordinates_m, vec![Some(12.5), Some(2.5)]);
    assert_eq!(
        c.destination(2).unwrap().coordinates_m,
        vec![None, Some(8.0)]
    );
    assert!(c.destination(3).is_none());
    let z = &c.zones[0];
    assert_eq!(
        (z.id, z.name.as_str(), z.clearance_m),
        (Some(7), "press 2", 0.2)
    );
    assert_eq!(z.ranges_m, vec![Some((10.0, 14.0)), Some((3.0, 6.0))]);
    // None by default.
    let c = from_toml_str("").unwrap();
    assert!(c.destinations.is_empty() && c.zones.is_empty());
}

#[test]
fn every_problem_is_reported_in_one_run() {
    let text = r#"
[[destinations]]
id = 1
name = "inside"
bridge = 12.0
trolley = 4.0

[[destinations]]
id = 1
name = "inside"
bridgee = 3.0
trolley = 40.0

[[destinations]]
name = "no id"

[[zones]]
name = "press"
id = 5
bridge = [10.0, 14.0]
trolley = [3.0, 6.0]
clearance_m = 0.2

[[zones]]
name = "wall"
id = 5
trolley = [31.0, 40.0]
clearance_m = -1

[[zones]]
name = "bad"
bridge = [4.0, 2.0]
trolley = "x"
"#;
    let e = from_toml_str(text).unwrap_err();
    let lines: Vec<String> = e.problems.iter().map(|p| p.to_string()).collect();
    let all = lines.join("\n");
    for (key, needle) in [
        (
            "destinations[1]",
            "inside zone \"press\" (id 5) grown by its clearance 0.2 m",
        ),
        (
            "destinations[2].bridgee",
            "is neither id, name nor an axis (axes: bridge, trolley)",
        ),
        (
            "destinations[2].trolley",
            "40 m is outside axes.trolley.position_limits [0, 30]",
        ),
        ("destinations[3].id", "is missing"),
        ("destinations[3]", "has no coordinate"),
        ("zones[2].clearance_m", "must be a finite number >= 0"),
        (
            "zones[2].trolley",
            "lies outside axes.trolley.position_limits",
        ),
        ("zones[3].bridge", "min must be below max"),
        ("zones[3].trolley", "must be [min, max] in m, got \"x\""),
    ] {
        assert!(e.mentions(key, needle), "{key}: {needle}\n{all}");
    }
    // Invalid entries are left out of the duplicate checks (their own problem
    // is reported); the two valid zones with one id are not both valid here,
    // so check duplicates apart.
    assert_eq!(lines.len(), 9, "{all}");
}

#[test]
fn ids_and_names_used_twice_are_reported_with_the_first() {
    let text = r#"
[[destinations]]
id = 1
name = "a"
bridge = 1.0
[[destinations]]
id = 1
name = "a"
bridge = 2.0
[[zones]]
name = "z"
id = 3
bridge = [10.0, 14.0]
[[zones]]
name = "z"
id = 3
trolley = [10.0, 14.0]
[[zones]]
name = "press"
bridge = [0.5, 1.5]
"#;
    let e = from_toml_str(text).unwrap_err();
    let all = e.to_string();
    assert!(
        e.mentions("destinations[2].id", "1 is destinations[1]'s id already"),
        "{all}"
    );
    assert!(
        e.mentions(
            "destinations[2].name",
            "\"a\" is destinations[1]'s name already"
        ),
        "{all}"
    );
    assert!(
        e.mentions("zones[2].id", "3 is zones[1]'s id already"),
        "{all}"
    );
    assert!(
        e.mentions("zones[2].name", "\"z\" is zones[1]'s name already"),
        "{all}"
    );
    // Destination 1 at bridge 1.0 is inside "press" (a band across every
    // trolley position) and destination 2 at 2.0 is past its clearance of 0.
    assert!(
        e.mentions("destinations[1]", "inside zone \"press\""),
        "{all}"
    );
    assert!(!e.mentions("destinations[2]", "inside zone"), "{all}");
    assert_eq!(e.problems.len(), 5, "{all}");
}

#[test]
fn a_quoted_number_in_the_file_is_refused() {
    let (_dir, path) = crate::config::load::tests::config_file(
        "[[destinations]]\nid = 1\nname = \"a\"\nbridge = \"12.5\"\n\n[[zones]]\nname = \"z\"\nbridge = [\"1\", 2.0]\n",
    );
    let e = crate::config::load_with_env(Some(&path), Default::default()).unwrap_err();
    assert!(
        e.mentions("destinations[1].bridge", "without the quotes"),
        "{e}"
    );
    assert!(e.mentions("zones[1].bridge", "without the quotes"), "{e}");
}
