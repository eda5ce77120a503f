use super::*;
use crate::learning::store::Fingerprint;
use crate::learning::test_state;

fn file_of(cfg: &Config) -> StateFile {
    StateFile::new(
        cfg.axes
            .iter()
            .map(|a| (a.name.clone(), Fingerprint::of(&a.planner), test_state(3))),
    )
}

#[test]
fn restored_axes_show_the_learned_delay_ratio_and_the_table_distances() {
    let cfg = Config::default();
    let r = build(
        &cfg,
        "x/learned.json".into(),
        Some(0.0),
        Some(Ok(file_of(&cfg))),
        None,
    )
    .unwrap();
    assert_eq!(r.axes.len(), cfg.axes.len());
    let t = r.axes.iter().find(|a| a.name == "trolley").unwrap();
    assert_eq!(t.state, "restored");
    assert!(t.fits_config);
    assert_eq!(t.moves, 3);
    assert!(t.speed_ratio_learned);
    assert!((t.speed_ratio - 0.985).abs() < 1e-12);
    assert!(t.delay_source.starts_with("learned"), "{}", t.delay_source);
    // The delay in use lies between the config's and the learned 0.2 s.
    let (lo, hi) = (t.dead_time_s.min(0.2), t.dead_time_s.max(0.2));
    assert!(
        (lo..=hi).contains(&t.delay_in_use_s),
        "{}",
        t.delay_in_use_s
    );
    assert!(!t.braking_learned);
    // At the table's own rope and speeds: the table, scaled by nothing (the ramp
    // part by the ratio only off the table's ramp, which is zero here).
    let a = &cfg.axes[1];
    let rope = a.planner.braking_table_rope_length_m();
    for &(v, d) in a.planner.braking_table().points() {
        let p = t
            .braking
            .iter()
            .find(|b| b.v_mps == v && b.rope_m == rope)
            .unwrap();
        assert!((p.table_m - d).abs() < 1e-9, "{p:?} vs {d}");
    }
    // Three ropes (shortest, table's, longest) for every speed.
    let ropes = sorted_unique(t.braking.iter().map(|b| b.rope_m).collect());
    assert_eq!(ropes.len(), 3, "{ropes:?}");
    assert_eq!(ropes[0], cfg.hoist.rope_length_min_m);
    assert_eq!(ropes[2], cfg.hoist.rope_length_max_m);
    let text = render_text(&r, 60.0);
    assert!(text.contains("axis trolley: restored"), "{text}");
    assert!(
        text.contains("1970-01-01 00:00:00 UTC (60 s ago)"),
        "{text}"
    );
    assert!(text.contains("rope "), "{text}");
}

#[test]
fn a_changed_config_missing_file_unknown_axis_and_one_axis() {
    let cfg = Config::default();
    let f = file_of(&cfg);
    let mut changed = cfg.clone();
    let mut s = changed.axes[1].planner.settings();
    s.dead_time_s = 0.3;
    changed.axes[1].planner = changed.axes[1].planner.clone().with_settings(s).unwrap();
    let r = build(&changed, "f".into(), None, Some(Ok(f)), Some("trolley")).unwrap();
    assert_eq!(r.axes.len(), 1);
    let t = &r.axes[0];
    assert!(!t.fits_config);
    assert!(t.state.contains("dead_time_s"), "{}", t.state);
    assert_eq!((t.moves, t.delay_in_use_s), (0, 0.3));
    assert!(render_text(&r, 0.0).contains("starts this axis from the config"));

    let r = build(&cfg, "f".into(), Some(5.0), None, None).unwrap();
    assert_eq!(r.file, "missing");
    assert_eq!(r.written_unix_s, None);
    assert!(r
        .axes
        .iter()
        .all(|a| a.state == "nothing learned" && a.fits_config));

    let r = build(
        &cfg,
        "f".into(),
        None,
        Some(Err("not valid JSON".into())),
        None,
    )
    .unwrap();
    assert!(r.file.starts_with("unusable"), "{}", r.file);

    let e = build(&cfg, "f".into(), None, None, Some("hook")).unwrap_err();
    assert!(e.to_string().contains("bridge, trolley"), "{e}");
}

#[test]
fn utc_dates() {
    assert_eq!(utc(0.0), "1970-01-01 00:00:00 UTC");
    assert_eq!(utc(951_782_400.0), "2000-02-29 00:00:00 UTC");
    assert_eq!(utc(1_798_064_654.9), "2026-12-23 22:24:14 UTC");
}
