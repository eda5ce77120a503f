use super::*;
use crane_core::config::Config;

fn state(delay_s: f64, moves: u16) -> LearnedState {
    LearnedState {
        delay_s: Some(delay_s),
        speed_ratio: Some(0.985),
        braking: None,
        moves,
    }
}

fn file_for(cfg: &Config) -> StateFile {
    StateFile::new(cfg.axes.iter().enumerate().map(|(i, a)| {
        (
            a.name.clone(),
            Fingerprint::of(&a.planner),
            state(0.2, i as u16 + 1),
        )
    }))
}

#[test]
fn roundtrip_restores_every_axis_exactly() {
    let cfg = Config::default();
    let f = file_for(&cfg);
    let text = f.render().unwrap();
    let back = StateFile::parse(&text).unwrap();
    assert_eq!(back, f);
    let d = back.decide(&cfg.axes);
    assert_eq!(
        d,
        vec![
            AxisRestore::Restore(state(0.2, 1)),
            AxisRestore::Restore(state(0.2, 2))
        ]
    );
}

#[test]
fn a_changed_table_rope_or_dead_time_discards_only_that_axis() {
    let cfg = Config::default();
    let text = file_for(&cfg).render().unwrap();
    let f = StateFile::parse(&text).unwrap();

    let mut changed = cfg.clone();
    changed.axes[1].planner = changed.axes[1].planner.clone().with_braking_table(
        crane_core::planner::BrakingTable::new(vec![(0.08, 0.034), (0.15, 0.06)]).unwrap(),
    );
    let d = f.decide(&changed.axes);
    assert_eq!(d[0], AxisRestore::Restore(state(0.2, 1)));
    assert_eq!(
        d[1],
        AxisRestore::Discard {
            changed: vec!["braking_table"]
        }
    );

    // `cfg` with axis 0's planner settings changed by `change`.
    let with_axis_0 = |change: &dyn Fn(&mut crane_core::planner::PlannerSettings)| {
        let mut changed = cfg.clone();
        let mut settings = changed.axes[0].planner.settings();
        change(&mut settings);
        changed.axes[0].planner = changed.axes[0]
            .planner
            .clone()
            .with_settings(settings)
            .unwrap();
        changed
    };
    let changed = with_axis_0(&|s| {
        s.braking_table_rope_length_m = 5.0;
        s.dead_time_s = 0.2;
    });
    assert_eq!(
        f.decide(&changed.axes)[0],
        AxisRestore::Discard {
            changed: vec!["dead_time_s", "braking_table_rope_length"]
        }
    );
    // v_max is not part of what was learned against.
    let changed = with_axis_0(&|s| s.v_max_mps = 0.8);
    assert_eq!(
        f.decide(&changed.axes)[0],
        AxisRestore::Restore(state(0.2, 1))
    );
}

#[test]
fn a_renamed_axis_is_missing_and_the_old_name_unknown() {
    let cfg = Config::default();
    let f = file_for(&cfg);
    let mut renamed = cfg.clone();
    renamed.axes[1].name = "hook".into();
    assert_eq!(f.decide(&renamed.axes)[1], AxisRestore::Missing);
    assert_eq!(
        f.unknown_axes(&renamed.axes).collect::<Vec<_>>(),
        vec!["trolley"]
    );
}

#[test]
fn broken_files_are_typed_errors() {
    assert!(matches!(StateFile::parse(""), Err(StoreError::Json(_))));
    assert!(matches!(
        StateFile::parse("{\"axes\":"),
        Err(StoreError::Json(_))
    ));
    assert!(matches!(
        StateFile::parse("[1,2]"),
        Err(StoreError::Format(_))
    ));
    assert!(matches!(
        StateFile::parse("{\"format\":\"something else\",\"version\":1,\"axes\":{}}"),
        Err(StoreError::Format(_))
    ));
    assert!(matches!(
        StateFile::parse(&format!(
            "{{\"format\":\"{FORMAT}\",\"version\":4,\"axes\":{{}}}}"
        )),
        Err(StoreError::Version { found: 4 })
    ));
    assert!(matches!(
        StateFile::parse(&format!("{{\"format\":\"{FORMAT}\",\"axes\":{{}}}}")),
        Err(StoreError::Content(_))
    ));
    let cfg = Config::default();
    // The file for `cfg` with `from` replaced by `to`.
    let edited = |from: &str, to: &str| file_for(&cfg).render().unwrap().replace(from, to);
    // `null` for an optional value reads as "not learned" (a NaN would render so).
    assert_eq!(
        StateFile::parse(&edited("0.985", "null")).unwrap().axes["bridge"]
            .state
            .speed_ratio,
        None
    );
    // A negative count and a misspelt key are content errors.
    for (from, to) in [
        ("\"moves\": 1", "\"moves\": -1"),
        ("\"moves\"", "\"mooves\""),
    ] {
        assert!(
            matches!(
                StateFile::parse(&edited(from, to)),
                Err(StoreError::Content(_))
            ),
            "{from} -> {to}"
        );
    }
}

#[test]
fn an_empty_file_of_the_right_format_restores_nothing() {
    let cfg = Config::default();
    let f = StateFile::new(std::iter::empty());
    let back = StateFile::parse(&f.render().unwrap()).unwrap();
    assert!(back
        .decide(&cfg.axes)
        .iter()
        .all(|d| *d == AxisRestore::Missing));
}

/// A version-1 file (braking model without the ramp term): delay, ratio and moves
/// are kept, the braking fit is dropped and marked so the start-up log says so; a
/// malformed version-1 braking entry is a content error.
#[test]
fn a_version_1_file_keeps_delay_and_ratio_and_drops_its_braking_fit() {
    let fp = r#"{"dead_time_s": 0.15, "braking_table_rope_length_m": 4.0,
        "braking_table": [[0.08, 0.017], [0.10, 0.020], [0.12, 0.024], [0.15, 0.030]]}"#;
    let v1_fit = r#"{"delay_s": 0.21, "slide_m": 0.001, "prior_delay_s": 0.2,
        "table_coast": [0.1, 0.0], "sums": [1.0, 0.1, 0.01, 0.02, 0.002], "measurements": 3}"#;
    let file = |braking: &str| {
        format!(
            r#"{{"format": "{FORMAT}", "version": 1, "axes": {{
              "trolley": {{"learned_against": {fp}, "state": {{"delay_s": 0.2,
                 "speed_ratio": 0.985, "braking": {braking}, "moves": 3}}}},
              "bridge": {{"learned_against": {fp}, "state": {{"delay_s": 0.18,
                 "speed_ratio": null, "braking": null, "moves": 1}}}}}}}}"#
        )
    };
    let f = StateFile::parse(&file(v1_fit)).unwrap();
    assert_eq!(f.version, VERSION);
    let t = &f.axes["trolley"];
    assert_eq!(t.braking_dropped_from_version, Some(1));
    assert_eq!(
        t.state,
        LearnedState {
            delay_s: Some(0.2),
            speed_ratio: Some(0.985),
            braking: None,
            moves: 3
        }
    );
    assert_eq!(f.axes["bridge"].braking_dropped_from_version, None);
    assert_eq!(f.axes["bridge"].state.delay_s, Some(0.18));
    let cfg = Config::default();
    assert!(matches!(
        f.decide(&cfg.axes)[1],
        AxisRestore::Restore(LearnedState { moves: 3, .. })
    ));
    // Written again, it is a current-version file without the marker.
    let again = StateFile::parse(&f.render().unwrap()).unwrap();
    assert_eq!(again.version, VERSION);
    assert_eq!(again.axes["trolley"].braking_dropped_from_version, None);
    // A version-1 braking entry of the wrong shape (here the version-2 one).
    let v2_fit = v1_fit.replace("\"sums\"", "\"rhs\"");
    assert!(matches!(
        StateFile::parse(&file(&v2_fit)),
        Err(StoreError::Content(_))
    ));
}

/// A version-2 file written by the daemon before the format change (crane-sim,
/// four moves on the default config, 0.15 s dead time + 0.05 s lag, 1.5 % slip):
/// it loads as version 3 with its delay, ratio, moves and braking fit; the planner
/// restores it and predicts what the version-2 fit predicted; written again it
/// is a version-3 file that reads back the same.
#[test]
fn a_real_version_2_file_keeps_its_delay_ratio_and_braking_fit() {
    use crane_core::planner::{BrakingFit, Planner};
    let text = include_str!("testdata/learned-v2.json");
    let raw: serde_json::Value = serde_json::from_str(text).unwrap();
    let v2 = &raw["axes"]["trolley"]["state"];
    let v2_fit: BrakingFit = serde_json::from_value(v2["braking"].clone()).unwrap();
    assert!(v2_fit.measurements >= 2, "a fixture with several brakes");

    let f = StateFile::parse(text).unwrap();
    assert_eq!(f.version, VERSION);
    let t = &f.axes["trolley"];
    assert_eq!(t.braking_dropped_from_version, None);
    assert_eq!(t.state.delay_s, v2["delay_s"].as_f64());
    assert_eq!(t.state.speed_ratio, v2["speed_ratio"].as_f64());
    assert_eq!(u64::from(t.state.moves), v2["moves"].as_u64().unwrap());
    let b = t.state.braking.expect("the braking fit is kept");
    assert_eq!(
        (b.coast_delay_s, b.coast_delay_s_per_mps2, b.slide_m),
        (v2_fit.delay_s, v2_fit.ramp_delay_s_per_mps2, v2_fit.slide_m)
    );
    assert_eq!(b.measurements, v2_fit.measurements);

    let cfg = Config::default();
    let trolley = cfg.axes.iter().position(|a| a.name == "trolley").unwrap();
    let AxisRestore::Restore(state) = f.decide(&cfg.axes)[trolley].clone() else {
        panic!("learned against the default config");
    };
    let mut p = Planner::new(cfg.axes[trolley].planner.clone());
    p.restore_learned(state.clone()).expect("restores");
    assert!(p.braking_learned());
    assert_eq!(p.delay_in_use_s(), state.delay_s.unwrap());
    let k = p.speed_ratio_in_use();
    for (v, rope) in [(0.1, 4.0), (0.06, 1.0), (0.15, 10.0)] {
        let a0 = cfg.axes[trolley].planner.v_max_mps() / crane_core::planner::sway_period_s(rope);
        let want = v2_fit.distance_m(v, a0, k);
        let got = p.braking_distance_in_use_m(v, rope);
        assert!(
            (got - want).abs() < 1e-9,
            "{v} m/s rope {rope} m: {got} vs {want}"
        );
    }
    // The planner's own snapshot is the same facts (re-solved: equal to rounding).
    let snap = p.learned_state();
    assert_eq!(
        (snap.delay_s, snap.speed_ratio, snap.moves),
        (state.delay_s, state.speed_ratio, state.moves)
    );
    let (s1, s0) = (snap.braking.unwrap(), state.braking.unwrap());
    assert_eq!(s1.measured.information, s0.measured.information);
    for (x, y) in [
        (s1.coast_delay_s, s0.coast_delay_s),
        (s1.coast_delay_s_per_mps2, s0.coast_delay_s_per_mps2),
        (s1.slide_m, s0.slide_m),
    ] {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }

    let again = StateFile::parse(&f.render().unwrap()).unwrap();
    assert_eq!(again.version, VERSION);
    assert_eq!(again, f);
}
