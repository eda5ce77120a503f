//! Properties of the online planner over random moves, rope lengths, speed pairs and
//! dead times, driven by an ideal kinematic integrator with 5–15 ms cycle jitter.

use crane_planner::planner::{
    sway_period_s, BrakingTable, MotionProfile, Planner, PlannerParams, SpeedController, Stage,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config() -> Config {
    Config {
        cases: 48,
        rng_seed: RngSeed::Fixed(0x5eed_c4a1),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A table as commissioning would measure it on a drive with delay `tau`.
fn params(v_max: f64, v_min: f64, tau: f64) -> PlannerParams {
    let a_t = v_max / sway_period_s(4.0);
    let pts = [0.8, 1.0, 1.2, 1.5]
        .map(|f| {
            let v = f * v_min;
            (v, v * (tau + 0.005) + v * v / (2.0 * a_t))
        })
        .to_vec();
    PlannerParams {
        v_max_mps: v_max,
        v_min_mps: v_min,
        dead_time_s: tau,
        braking_table: BrakingTable::new(pts).unwrap(),
        braking_table_rope_length_m: 4.0,
        profile: MotionProfile::Paper,
        a_max_mps2: None,
    }
}

/// Checks every cycle; returns the final stage and the time it took.
fn drive(
    p: &mut Planner,
    v_min: f64,
    x0: f64,
    jitter: &[f64],
    limit_s: f64,
    stop_at_s: Option<f64>,
) -> (Stage, f64, f64) {
    let (mut t, mut x, mut last) = (0.0, x0, 0.0f64);
    let v_max = p.params().v_max_mps;
    let a_max = p.max_accel_mps2();
    let mut k = 0;
    while t < limit_s {
        if stop_at_s.is_some_and(|s| t >= s) && p.stage() != Stage::Stopping {
            p.stop(t);
        }
        let out = p.step(t, x, 5.0);
        let v = out.speed_ref_mps;
        assert!(v.is_finite() && out.sway_rad.is_finite() && out.remaining_m.is_finite());
        assert!(v.abs() <= v_max + 1e-12, "|v| {v} > v_max");
        if k > 0 {
            let dt = jitter[(k - 1) % jitter.len()];
            assert!(
                (v - last).abs() <= a_max * dt + 1e-9,
                "step {} at {t}",
                v - last
            );
        }
        match out.stage {
            Stage::Creep => assert!((v.abs() - v_min).abs() < 1e-12, "creep at {v}"),
            Stage::Cruise => assert!(v.abs() >= v_min - 1e-12, "cruise at {v}"),
            _ => {}
        }
        if !out.stage.is_moving() {
            return (out.stage, t, x);
        }
        last = v;
        let dt = jitter[k % jitter.len()];
        x += v * dt;
        t += dt;
        k += 1;
    }
    (p.stage(), t, x)
}

fn speeds() -> impl Strategy<Value = (f64, f64)> {
    (0.3f64..2.0, 0.05f64..0.4).prop_map(|(v_max, f)| (v_max, (f * v_max).max(0.03)))
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn every_move_arrives_with_ramps_only(
        d in 0.05f64..40.0,
        dir in prop::bool::ANY,
        rope in 1.0f64..15.0,
        (v_max, v_min) in speeds(),
        tau in 0.0f64..0.3,
        jitter in prop::collection::vec(0.005f64..0.015, 16),
    ) {
        let target = if dir { 10.0 + d } else { 10.0 - d };
        let mut p = Planner::new(params(v_max, v_min, tau));
        p.start_move(0.0, 10.0, target, rope).unwrap();
        let t1 = sway_period_s(rope);
        let limit = d / v_min + 6.0 * t1 + 5.0;
        let (stage, t, x) = drive(&mut p, v_min, 10.0, &jitter, limit, None);
        prop_assert_eq!(stage, Stage::Arrived, "after {} s", t);
        // The kinematic drive has no delay, so a configured τ only moves switches:
        // the stop stays within the dead-time compensation.
        prop_assert!((x - target).abs() <= v_max * tau + 0.005, "stopped at {} for {}", x, target);
    }

    #[test]
    fn stop_from_anywhere_reaches_idle_with_ramps_only(
        d in 0.05f64..40.0,
        dir in prop::bool::ANY,
        rope in 1.0f64..15.0,
        (v_max, v_min) in speeds(),
        tau in 0.0f64..0.3,
        stop_fraction in 0.0f64..1.0,
        jitter in prop::collection::vec(0.005f64..0.015, 16),
    ) {
        let target = if dir { 10.0 + d } else { 10.0 - d };
        let mut p = Planner::new(params(v_max, v_min, tau));
        p.start_move(0.0, 10.0, target, rope).unwrap();
        let t1 = sway_period_s(rope);
        let limit = d / v_min + 6.0 * t1 + 5.0;
        // Where the move would end, then stop somewhere inside it.
        let mut probe = p.clone();
        let (_, t_end, _) = drive(&mut probe, v_min, 10.0, &jitter, limit, None);
        let stop_at = stop_fraction * t_end;
        let (stage, t, _) = drive(&mut p, v_min, 10.0, &jitter, limit, Some(stop_at));
        prop_assert!(matches!(stage, Stage::Idle | Stage::Arrived), "{:?}", stage);
        // Finishing a stage-1 ramp plus one period down, or a creep period plus brake.
        prop_assert!(t <= stop_at + 2.0 * t1 + 0.1, "stopped at {} after stop at {}", t, stop_at);
    }
}

fn direct_params(v_max: f64, v_min: f64, tau: f64, a_max: Option<f64>) -> PlannerParams {
    PlannerParams {
        profile: MotionProfile::Direct,
        a_max_mps2: a_max,
        ..params(v_max, v_min, tau)
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn direct_moves_arrive_with_ramps_only(
        d in 0.001f64..40.0,
        dir in prop::bool::ANY,
        rope in 0.5f64..15.0,
        (v_max, v_min) in speeds(),
        tau in 0.0f64..0.3,
        a_max in prop::option::of(0.05f64..2.0),
        jitter in prop::collection::vec(0.005f64..0.015, 16),
    ) {
        let target = if dir { 10.0 + d } else { 10.0 - d };
        let mut p = Planner::new(direct_params(v_max, v_min, tau, a_max));
        p.start_move(0.0, 10.0, target, rope).unwrap();
        if let Some(a) = a_max {
            prop_assert!(p.max_accel_mps2() <= a + 1e-12);
        }
        let t1 = sway_period_s(rope);
        let limit = d / v_min + 6.0 * t1 + 5.0;
        let (stage, t, x) = drive(&mut p, v_min, 10.0, &jitter, limit, None);
        prop_assert_eq!(stage, Stage::Arrived, "after {} s", t);
        prop_assert!((x - target).abs() <= v_max * tau + 0.005, "stopped at {} for {}", x, target);
    }

    #[test]
    fn direct_stop_from_anywhere_reaches_idle_short_of_the_target(
        d in 0.01f64..40.0,
        dir in prop::bool::ANY,
        rope in 0.5f64..15.0,
        (v_max, v_min) in speeds(),
        tau in 0.0f64..0.3,
        stop_fraction in 0.0f64..1.0,
        jitter in prop::collection::vec(0.005f64..0.015, 16),
    ) {
        let target = if dir { 10.0 + d } else { 10.0 - d };
        let mut p = Planner::new(direct_params(v_max, v_min, tau, None));
        p.start_move(0.0, 10.0, target, rope).unwrap();
        let t1 = sway_period_s(rope);
        let limit = d / v_min + 6.0 * t1 + 5.0;
        let mut probe = p.clone();
        let (_, t_end, _) = drive(&mut probe, v_min, 10.0, &jitter, limit, None);
        let stop_at = stop_fraction * t_end;
        let (stage, t, x) = drive(&mut p, v_min, 10.0, &jitter, limit, Some(stop_at));
        prop_assert!(matches!(stage, Stage::Idle | Stage::Arrived), "{:?}", stage);
        prop_assert!(t <= stop_at + 2.0 * t1 + 0.1, "stopped at {} after stop at {}", t, stop_at);
        // Never beyond the target (the kinematic drive has no delay: the τ margin).
        let over = if dir { x - target } else { target - x };
        prop_assert!(over <= 0.005, "beyond the target by {}", over);
    }

    #[test]
    fn direct_output_is_finite_and_bounded_on_garbage_inputs(
        inputs in prop::collection::vec((any::<f64>(), any::<f64>(), any::<f64>()), 1..200),
        rope in 0.5f64..15.0,
    ) {
        let mut p = Planner::new(direct_params(1.0, 0.1, 0.2, Some(0.4)));
        p.start_move(0.0, 0.0, 5.0, rope).unwrap();
        let mut t = 0.0;
        let mut last = 0.0f64;
        let mut last_t = 0.0f64;
        for (dt, x, l) in inputs {
            t += (dt.abs() % 0.05).max(1e-4);
            let out = p.step(t, x, l);
            prop_assert!(out.speed_ref_mps.is_finite() && out.speed_ref_mps.abs() <= 1.0);
            prop_assert!(out.remaining_m.is_finite() && out.sway_rad.is_finite());
            prop_assert!((out.speed_ref_mps - last).abs() <= p.max_accel_mps2() * (t - last_t) + 1e-9);
            last = out.speed_ref_mps;
            last_t = t;
        }
    }
}
