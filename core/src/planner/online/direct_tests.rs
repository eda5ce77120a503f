//! The direct profile against the test-only ideal plant (delay + slip, exact pendulum).

use crate::planner::testsim::{commissioned_params, run, IdealPlant};
use crate::planner::{
    sway_period_s, MotionProfile, Planner, PlannerParams, PlannerSettings, SpeedController,
};

fn direct(dead_time_s: f64, ratio: f64) -> PlannerParams {
    commissioned_params(1.0, 0.1, dead_time_s, ratio)
        .with_profile(MotionProfile::Direct)
        .unwrap()
}

/// A planner that has already done one move on this drive (speed ratio learned).
fn warmed(params: PlannerParams, rope: f64, ratio: f64) -> Planner {
    let mut p = Planner::new(params.clone());
    let mut plant = IdealPlant::new(rope, params.dead_time_s(), ratio, 0.0);
    run(&mut p, &mut plant, 12.0, &|_| 0.01, None);
    p
}

#[test]
fn paper_move_reaches_the_bound_sway_free() {
    let (tau, k) = (0.2, 0.985);
    let mut p = warmed(direct(tau, k), 4.0, k);
    let mut plant = IdealPlant::new(4.0, tau, k, 12.0);
    let r = run(&mut p, &mut plant, 20.0, &|_| 0.01, None);
    let bound = 8.0 / k + sway_period_s(4.0) + tau;
    assert!(r.arrived);
    assert!(r.error_m.abs() < 0.002, "error {}", r.error_m);
    assert!(r.residual_deg < 0.05, "residual {}", r.residual_deg);
    assert!(r.move_time_s < bound + 0.1, "{} vs {bound}", r.move_time_s);
    assert!(r.max_dv_over_dt <= p.max_accel_mps2() + 1e-9);
    assert!((p.max_accel_mps2() - 1.01 / sway_period_s(4.0)).abs() < 1e-12);
}

#[test]
fn short_moves_are_zv_shaped() {
    for (d, limit) in [(0.5, 4.4), (0.2, 3.7), (0.05, 3.0)] {
        let mut p = warmed(direct(0.2, 0.985), 4.0, 0.985);
        let mut plant = IdealPlant::new(4.0, 0.2, 0.985, 12.0);
        let r = run(&mut p, &mut plant, 12.0 + d, &|_| 0.01, None);
        assert!(r.arrived, "{d}");
        assert!(r.error_m.abs() < 0.002, "{d}: error {}", r.error_m);
        assert!(r.residual_deg < 0.05, "{d}: residual {}", r.residual_deg);
        assert!(r.move_time_s < limit, "{d}: {} s", r.move_time_s);
    }
}

#[test]
fn envelope_arrives_accurately_with_ramps_only() {
    for rope in [1.0, 4.0, 12.0] {
        for (tau, k) in [(0.0, 1.0), (0.2, 0.97), (0.3, 0.985)] {
            for d in [0.02, 0.2, 0.7, 2.0, 6.0, 25.0] {
                for dir in [1.0, -1.0] {
                    let mut p = warmed(direct(tau, k), rope, k);
                    let mut plant = IdealPlant::new(rope, tau, k, 50.0);
                    let jitter = |i: usize| 0.008 + 0.004 * ((i * 7919) % 11) as f64 / 10.0;
                    let r = run(&mut p, &mut plant, 50.0 + dir * d, &jitter, None);
                    let case = format!("rope {rope} tau {tau} k {k} d {}", dir * d);
                    assert!(r.arrived, "{case}");
                    assert!(r.error_m.abs() < 0.003, "{case}: error {}", r.error_m);
                    assert!(r.residual_deg < 0.1, "{case}: residual {}", r.residual_deg);
                    assert!(r.max_dv_over_dt <= p.max_accel_mps2() + 1e-9, "{case}");
                }
            }
        }
    }
}

#[test]
fn a_max_is_never_exceeded_and_shortens_moves() {
    let slow = {
        let mut p = warmed(direct(0.2, 1.0), 4.0, 1.0);
        let mut plant = IdealPlant::new(4.0, 0.2, 1.0, 12.0);
        run(&mut p, &mut plant, 20.0, &|_| 0.01, None)
    };
    for a_max in [0.1, 0.5] {
        let base = direct(0.2, 1.0);
        let settings = PlannerSettings {
            a_max_mps2: Some(a_max),
            ..base.settings()
        };
        let params = base.with_settings(settings).unwrap();
        let mut p = warmed(params, 4.0, 1.0);
        let mut plant = IdealPlant::new(4.0, 0.2, 1.0, 12.0);
        let r = run(&mut p, &mut plant, 20.0, &|_| 0.01, None);
        assert!(
            r.arrived && r.error_m.abs() < 0.002,
            "{a_max}: {}",
            r.error_m
        );
        assert!(r.residual_deg < 0.05, "{a_max}: {}", r.residual_deg);
        assert!(
            r.max_dv_over_dt <= a_max + 1e-9,
            "{a_max}: {}",
            r.max_dv_over_dt
        );
        if a_max > 0.25 {
            assert!(r.move_time_s < slow.move_time_s - 0.5);
        }
    }
}

#[test]
fn stops_are_sway_free_ramps_short_of_the_target() {
    let t1 = sway_period_s(4.0);
    for d in [0.3, 8.0] {
        let mut probe = warmed(direct(0.2, 0.985), 4.0, 0.985);
        let mut plant = IdealPlant::new(4.0, 0.2, 0.985, 12.0);
        let full = run(&mut probe, &mut plant, 12.0 + d, &|_| 0.01, None);
        for f in [0.02, 0.1, 0.3, 0.5, 0.7, 0.9] {
            let mut p = warmed(direct(0.2, 0.985), 4.0, 0.985);
            let mut plant = IdealPlant::new(4.0, 0.2, 0.985, 12.0);
            let stop_at = f * full.move_time_s;
            let r = run(&mut p, &mut plant, 12.0 + d, &|_| 0.01, Some(stop_at));
            let case = format!("d {d} stop at {stop_at:.2}");
            assert!(!p.stage().is_moving(), "{case}");
            assert!(r.move_time_s <= stop_at + 2.0 * t1 + 0.1, "{case}");
            assert!(
                r.error_m <= 0.002,
                "{case}: beyond the target by {}",
                r.error_m
            );
            assert!(r.residual_deg < 0.25, "{case}: residual {}", r.residual_deg);
            assert!(r.max_dv_over_dt <= p.max_accel_mps2() + 1e-9, "{case}");
        }
    }
}

#[test]
fn paper_profile_is_untouched_by_the_direct_code() {
    let mut paper = Planner::new(commissioned_params(1.0, 0.1, 0.2, 1.0));
    let mut plant = IdealPlant::new(4.0, 0.2, 1.0, 0.0);
    let r = run(&mut paper, &mut plant, 8.0, &|_| 0.01, None);
    assert!(r.arrived && r.move_time_s > 14.0, "{}", r.move_time_s);
}
