use super::*;
use crate::test_support::proptest_config;
use proptest::prelude::*;

fn press() -> Zone {
    Zone {
        id: None,
        name: "press".into(),
        ranges_m: vec![Some((10.0, 14.0)), Some((3.0, 6.0))],
        clearance_m: 0.2,
    }
}

fn path(from_m: f64, to_m: f64) -> AxisPath {
    AxisPath {
        from_m,
        to_m,
        commanded: true,
        duration_s: (to_m - from_m).abs() + 4.0,
    }
}

#[test]
fn a_clear_box_moves_both_at_once() {
    let p = plan(&[press()], &[path(5.0, 19.0), path(1.0, 2.0)], 0.25).unwrap();
    assert_eq!(p.starts, vec![Start::Now, Start::Now]);
}

#[test]
fn a_diagonal_across_the_press_is_sequenced_bridge_first() {
    // Bridge 5 → 19, trolley 1 → 8: the bridge leads, the trolley waits until
    // the bridge has passed the far edge grown by clearance and margin.
    let p = plan(&[press()], &[path(5.0, 19.0), path(1.0, 8.0)], 0.25).unwrap();
    assert_eq!(p.starts[0], Start::Now);
    let Start::After(g) = p.starts[1] else {
        panic!("{p:?}")
    };
    assert_eq!(g.leader, 0);
    assert!(g.increasing);
    assert!((g.position_m - 14.45).abs() < 1e-9, "{g:?}");
    assert!(!g.passed(14.4) && g.passed(14.45));
}

#[test]
fn a_target_or_start_inside_or_a_blocked_single_axis_is_refused() {
    let z = [press()];
    // Target inside.
    assert!(plan(&z, &[path(5.0, 12.0), path(1.0, 4.0)], 0.0).is_err());
    // Start inside.
    assert!(plan(&z, &[path(12.0, 20.0), path(4.0, 4.0)], 0.0).is_err());
    // One axis across the press with the other in its span.
    let fixed = AxisPath {
        commanded: false,
        ..path(4.0, 4.0)
    };
    let e = plan(&z, &[path(5.0, 19.0), fixed], 0.0).unwrap_err();
    assert_eq!(e.zone, "\"press\"");
    // A band across the whole bridge: the trolley cannot pass it.
    let band = Zone {
        ranges_m: vec![None, Some((3.0, 6.0))],
        ..press()
    };
    assert!(plan(&[band], &[path(5.0, 19.0), path(1.0, 8.0)], 0.0).is_err());
}

/// Where a zone may be and how the axes move in the model.
fn zone() -> impl Strategy<Value = Zone> {
    (
        0.0..20.0f64,
        0.5..6.0f64,
        0.0..10.0f64,
        0.5..4.0f64,
        0..3u8,
        0.0..0.5f64,
    )
        .prop_map(|(x, w, y, h, kind, clearance_m)| Zone {
            id: None,
            name: "z".into(),
            ranges_m: match kind {
                0 => vec![Some((x, x + w)), None],
                1 => vec![None, Some((y, y + h))],
                _ => vec![Some((x, x + w)), Some((y, y + h))],
            },
            clearance_m,
        })
}

proptest! {
    #![proptest_config(proptest_config(512, 0x5eed_2024))]

    /// Over random zones, starts and targets: either refused, or the load
    /// (each axis monotone at any speed, the gated axis started only once the
    /// gate is passed, every point grown by the sway bound) never enters a
    /// grown zone.
    #[test]
    fn a_sequenced_plan_never_enters_a_zone(
        zones in proptest::collection::vec(zone(), 1..4),
        from in (0.0..25.0f64, 0.0..12.0f64),
        to in (0.0..25.0f64, 0.0..12.0f64),
        margin_m in 0.0..0.4f64,
        steps in proptest::collection::vec((0.0..1.0f64, 0.0..1.0f64), 1..60),
    ) {
        let paths = [path(from.0, to.0), path(from.1, to.1)];
        let Ok(p) = plan(&zones, &paths, margin_m) else {
            return Ok(());
        };
        // Progress 0..1 per axis; each step advances each running axis by a
        // random share of what is left (the last step finishes both).
        let mut progress = [0.0f64; 2];
        let mut started = [false; 2];
        let at = |i: usize, s: f64| paths[i].from_m + s * (paths[i].to_m - paths[i].from_m);
        let n = steps.len();
        let mut was = [at(0, 0.0), at(1, 0.0)];
        for (k, (da, db)) in steps.into_iter().enumerate() {
            for (i, s) in started.iter_mut().enumerate() {
                if !*s {
                    *s = match p.starts[i] {
                        Start::Now => true,
                        Start::After(g) => {
                            let leader = at(g.leader, progress[g.leader]);
                            g.passed(leader) || progress[g.leader] >= 1.0
                        }
                    };
                }
            }
            for (i, d) in [(0, da), (1, db)] {
                if started[i] {
                    progress[i] += if k + 1 == n { 1.0 } else { d * (1.0 - progress[i]) };
                    progress[i] = progress[i].min(1.0);
                }
            }
            // Between two steps the load may be anywhere in the box they span.
            let load = [at(0, progress[0]), at(1, progress[1])];
            let swept = [(was[0], load[0]), (was[1], load[1])];
            for z in &zones {
                prop_assert!(!z.meets(&swept, margin_m), "{swept:?} meets {z:?} with {p:?}");
            }
            was = load;
        }
    }
}
