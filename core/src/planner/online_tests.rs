//! Behaviour of the online planner on the ideal plant (delay + slip, exact pendulum).

use super::testsim::{commissioned_params, run, IdealPlant};
use super::*;
use crate::test_support::move_to;

fn fixed(dt: f64) -> impl Fn(usize) -> f64 {
    move |_| dt
}
/// Deterministic 5–15 ms jitter.
fn jitter(k: usize) -> f64 {
    0.005 + 0.01 * (((k as u64).wrapping_mul(2654435761) % 1000) as f64 / 1000.0)
}

#[test]
fn paper_move_ends_sway_free_on_the_ideal_plant() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
    let mut plant = IdealPlant::new(4.0, 0.0, 1.0, 0.0);
    let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), None);
    eprintln!(
        "paper ideal: err {:.5} m residual {:.4}° max {:.3}° time {:.2} s",
        r.error_m, r.residual_deg, r.max_deg, r.move_time_s
    );
    assert!(r.arrived);
    assert!(r.residual_deg < 0.05, "{}", r.residual_deg);
    assert!(r.error_m.abs() < 1e-3);
    let plan = p.plan().unwrap();
    assert!((plan.t1_s - 4.012).abs() < 1e-3);
    // Peak sway of the step-acceleration profile: 2·a0/g.
    assert!((r.max_deg - (2.0 * plan.accel_mps2 / G_MPS2).to_degrees()).abs() < 0.1);
}

#[test]
fn dead_time_compensation_keeps_the_creep_one_period() {
    // Learning off: only the configured delay is compensated. Learning on: the
    // stage-1 fit finds the real one on the same move.
    for (configured, learning, expect_small) in
        [(0.15, false, true), (0.0, false, false), (0.0, true, true)]
    {
        let params = commissioned_params(1.0, 0.1, 0.15, 1.0)
            .with_dead_time_s(configured)
            .unwrap();
        let mut p = Planner::new(params);
        p.set_learning_enabled(learning);
        let mut plant = IdealPlant::new(4.0, 0.15, 1.0, 2.0);
        let r = run(&mut p, &mut plant, 10.0, &fixed(0.01), None);
        eprintln!(
            "τ 0.15, configured {configured}, learning {learning}: err {:.5} residual {:.3}°",
            r.error_m, r.residual_deg
        );
        assert!(r.error_m.abs() < 2e-3);
        assert_eq!(r.residual_deg < 0.05, expect_small, "{}", r.residual_deg);
    }
}

#[test]
fn both_directions_rope_lengths_and_jitter() {
    for rope in [2.0, 4.0, 7.0, 10.0] {
        for (from, to) in [
            (0.0, 25.0),
            (30.0, 2.0),
            (5.0, 9.0),
            (9.0, 5.0),
            (3.0, 3.6),
            (3.0, 2.9),
        ] {
            let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.15, 1.0));
            let mut plant = IdealPlant::new(rope, 0.15, 1.0, from);
            let r = run(&mut p, &mut plant, to, &jitter, None);
            assert!(r.arrived, "{rope} {from}->{to}");
            assert!(r.error_m.abs() < 2e-3, "{rope} {from}->{to}: {}", r.error_m);
            assert!(
                r.residual_deg < 0.1,
                "{rope} {from}->{to}: {}°",
                r.residual_deg
            );
            assert!(r.max_dv_over_dt <= p.max_accel_mps2() + 1e-9);
        }
    }
}

#[test]
fn slip_is_measured_and_compensated() {
    for (from, to) in [(0.0, 20.0), (0.0, 4.0), (6.0, 0.0)] {
        let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.15, 0.97));
        let mut plant = IdealPlant::new(4.0, 0.15, 0.97, from);
        let r = run(&mut p, &mut plant, to, &fixed(0.01), None);
        eprintln!(
            "slip 3 % {from}->{to}: err {:.5} residual {:.3}° k {:.4}",
            r.error_m,
            r.residual_deg,
            p.speed_ratio()
        );
        assert!((p.speed_ratio() - 0.97).abs() < 0.005);
        assert!(
            r.error_m.abs() < 2e-3 && r.residual_deg < 0.1,
            "{} {}",
            r.error_m,
            r.residual_deg
        );
    }
}

#[test]
fn short_profiles_never_hold_below_v_min() {
    for d in [0.05, 0.2, 0.45, 0.7, 1.5, 4.0] {
        let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
        p.start_move(move_to(d, 4.0)).unwrap();
        let mut t = 0.0;
        let mut x = 0.0;
        let mut seen = vec![];
        while p.stage() != Stage::Arrived && t < 60.0 {
            let out = p.step(t, x, 4.0);
            if matches!(out.stage, Stage::Cruise | Stage::Creep) {
                assert!(
                    out.speed_ref_mps >= 0.1 - 1e-9,
                    "{d}: {:?} at {}",
                    out.stage,
                    out.speed_ref_mps
                );
            }
            if seen.last() != Some(&out.stage) {
                seen.push(out.stage);
            }
            x += out.speed_ref_mps * 0.01;
            t += 0.01;
        }
        assert!((x - d).abs() < 2e-3, "{d}: {x} via {seen:?}");
    }
}

#[test]
fn stop_from_every_stage_ramps_to_idle_sway_free() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
    // Stage times of the 8 m paper move: 1 until 4 s, 2 until ~6.6, 3 until ~10.2, 4 ...
    for stop_at in [1.0, 3.0, 5.0, 7.0, 9.5, 11.0, 14.5, 14.9] {
        let mut plant = IdealPlant::new(4.0, 0.0, 1.0, 0.0);
        let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), Some(stop_at));
        assert!(
            matches!(p.stage(), Stage::Idle | Stage::Arrived),
            "{stop_at}"
        );
        assert!(
            r.residual_deg < 0.05,
            "stop at {stop_at}: {}°",
            r.residual_deg
        );
        assert!(r.max_dv_over_dt <= p.max_accel_mps2() + 1e-9);
        p.stop(100.0); // no-op at standstill
        assert!(!p.stage().is_moving());
    }
}

#[test]
fn refuses_moves_while_moving_and_bad_inputs() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
    assert_eq!(
        p.start_move(MoveRequest {
            position_m: f64::NAN,
            ..move_to(1.0, 4.0)
        }),
        Err(PlanError::NonFinite)
    );
    assert_eq!(
        p.start_move(move_to(1.0, 0.0)),
        Err(PlanError::BadRopeLength)
    );
    assert_eq!(
        p.start_move(move_to(1.0, f64::NAN)),
        Err(PlanError::BadRopeLength)
    );
    assert_eq!(p.stage(), Stage::Idle);
    p.start_move(move_to(5.0, 4.0)).unwrap();
    p.step(1.0, 0.1, 4.0);
    let before = *p.plan().unwrap();
    assert_eq!(
        p.start_move(MoveRequest {
            now_s: 1.0,
            position_m: 0.1,
            ..move_to(-5.0, 4.0)
        }),
        Err(PlanError::NotAllowed)
    );
    assert_eq!(*p.plan().unwrap(), before);
    assert_eq!(p.stage(), Stage::Accelerate);
}

#[test]
fn garbage_inputs_never_give_nan_and_a_lost_laser_stops() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
    p.start_move(move_to(20.0, 4.0)).unwrap();
    let mut t = 0.0;
    let mut x = 0.0;
    let mut last = 0.0;
    while t < 6.0 {
        let out = p.step(t, x, 4.0);
        x += out.speed_ref_mps * 0.01;
        last = out.speed_ref_mps;
        t += 0.01;
    }
    for i in 0..600 {
        let pos = if i % 2 == 0 { f64::NAN } else { f64::INFINITY };
        let rope = [f64::NAN, -1.0, 0.0, 4.0][i % 4];
        let now = match i % 7 {
            3 => f64::NAN,
            5 => t - 5.0,
            _ => t + i as f64 * 0.01,
        };
        let out = p.step(now, pos, rope);
        assert!(
            out.speed_ref_mps.is_finite()
                && out.remaining_m.is_finite()
                && out.sway_rad.is_finite()
        );
        assert!((out.speed_ref_mps - last).abs() <= p.max_accel_mps2() * 0.02 + 1e-9);
        last = out.speed_ref_mps;
    }
    // 6 s later: the lost-laser stop has ramped to zero.
    assert_eq!(p.stage(), Stage::Idle);
}

/// Step the planner on a kinematic axis; returns the speed references.
fn kinematic(p: &mut Planner, until_s: f64, mut at: impl FnMut(&mut Planner, f64)) -> Vec<f64> {
    let (mut x, mut t, mut refs) = (0.0, 0.0, Vec::new());
    p.start_move(move_to(8.0, 4.0)).unwrap();
    while t < until_s {
        at(p, t);
        let v = p.step(t, x, 4.0).speed_ref_mps;
        refs.push(v);
        x += v * 0.01;
        t += 0.01;
    }
    refs
}

#[test]
fn a_stop_while_accelerating_never_speeds_up() {
    for stop_at in [0.05, 1.0, 2.0, 3.9] {
        let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0));
        let k = (stop_at / 0.01) as usize;
        let refs = kinematic(&mut p, 20.0, |p, t| {
            if (t - stop_at).abs() < 0.005 {
                p.stop(t);
            }
        });
        let at_stop = refs[k];
        assert!(at_stop < 1.0);
        assert!(
            refs[k..].iter().all(|v| *v <= at_stop + 1e-9),
            "stop at {stop_at}: rose above {at_stop}"
        );
        assert_eq!(*refs.last().unwrap(), 0.0);
        assert!(!p.stage().is_moving());
    }
}
