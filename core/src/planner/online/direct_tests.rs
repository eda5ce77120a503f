//! The direct profile against the test-only ideal plant (delay + slip, exact pendulum).

use crate::planner::testsim::{commissioned_params, run, IdealPlant};
use crate::planner::{
    sway_period_s, LaserSample, MotionProfile, MoveRequest, Planner, PlannerParams,
    PlannerSettings, SpeedController, Stage, StepOutput,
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
        let settings: PlannerSettings = base.settings().with_a_max_mps2(Some(a_max));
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

/// A PLC that starts and stops every cycle: each stop just after a start ramps
/// straight to 0 and ends within a few cycles, not half a period later.
#[test]
fn a_stop_just_after_the_start_ramps_straight_to_idle() {
    for rope in [1.0, 4.0, 12.0] {
        let mut p = Planner::new(direct(0.15, 1.0));
        let (mut t, mut x, mut last_v) = (0.0, 5.0, 0.0f64);
        for _ in 0..20 {
            p.start_move(MoveRequest {
                now_s: t,
                position_m: x,
                target_m: 13.0,
                rope_length_m: rope,
            })
            .unwrap();
            t += 0.01;
            let o = p.step(t, x, rope);
            x += o.speed_ref_mps * 0.01;
            p.stop(t);
            let mut cycles = 0;
            while p.stage().is_moving() {
                t += 0.01;
                let o = p.step(t, x, rope);
                assert!(
                    (o.speed_ref_mps - last_v).abs() <= 0.01,
                    "rope {rope}: stepped"
                );
                last_v = o.speed_ref_mps;
                x += o.speed_ref_mps * 0.01;
                cycles += 1;
                assert!(
                    cycles < 5,
                    "rope {rope}: stop still running after {cycles} cycles"
                );
            }
            assert_eq!(p.stage(), Stage::Idle, "rope {rope}");
            assert_eq!(last_v, 0.0);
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

/// A planner whose laser values arrived `age_s` before each cycle reads them.
struct ArrivedEarly<'a>(&'a mut Planner, f64);

impl SpeedController for ArrivedEarly<'_> {
    fn start_move(&mut self, request: MoveRequest) -> Result<(), crate::planner::PlanError> {
        self.0.start_move(request)
    }
    fn stop(&mut self, now_s: f64) {
        self.0.stop(now_s);
    }
    fn step(&mut self, now_s: f64, position_m: f64, rope_length_m: f64) -> StepOutput {
        let laser = LaserSample {
            position_m,
            stamp_s: now_s - self.1,
        };
        self.0.step_sampled(now_s, laser, rope_length_m)
    }
    fn stage(&self) -> Stage {
        self.0.stage()
    }
}

/// The stage-1 and stage-3 delay fits of one 8 m move at rope 4 m, its values stamped
/// `age_s` before they are read, s.
fn delays_with_stamps(params: PlannerParams, age_s: f64) -> (Option<f64>, Option<f64>) {
    let mut p = Planner::new(params);
    let mut plant = IdealPlant::new(4.0, 0.2, 1.0, 0.0);
    let r = run(
        &mut ArrivedEarly(&mut p, age_s),
        &mut plant,
        8.0,
        &|_| 0.01,
        None,
    );
    assert!(r.arrived);
    (
        p.speed_ratio.stage1_delay_s(),
        p.speed_ratio.stage3_delay_s(),
    )
}

/// The direct profile's switch takes laser values as read (it does not move them on
/// by their age), so its delay fits are timed by the reading cycle too: an arrival
/// stamp does not change what it learns. The paper profile's fits take the stamp (its
/// switches move values on by their age): stamped 30 ms early, they read 30 ms less.
#[test]
fn the_direct_profile_times_its_delay_fits_by_the_reading_cycle() {
    let direct = direct(0.2, 1.0);
    let read = delays_with_stamps(direct.clone(), 0.0);
    assert!(read.0.is_some(), "the direct move's stage-1 fit");
    assert_eq!(delays_with_stamps(direct, 0.03), read);
    let paper = commissioned_params(1.0, 0.1, 0.2, 1.0);
    let delays = |age_s| {
        let (d1, d3) = delays_with_stamps(paper.clone(), age_s);
        [d1.expect("stage 1's fit"), d3.expect("stage 3's fit")]
    };
    let (read, early) = (delays(0.0), delays(0.03));
    for (r, e) in read.iter().zip(&early) {
        assert!((r - e - 0.03).abs() < 0.002, "{read:?} vs {early:?}");
    }
}
