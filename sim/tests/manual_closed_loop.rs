//! Manual mode (issue 11) against the non-ideal plant (delay, lag, slip, noise,
//! chatter, brake slide) in simulated time: a scripted joystick through the
//! planner's joystick follower, 10 ms cycles with 1 ms jitter.

use crane_core::planner::manual::{Joystick, ManualParams, LIMIT_MARGIN_M};
use crane_core::planner::sway_period_s;
use crane_sim::plant::commissioning::measure_dead_time;
use crane_sim::plant::{Plant, PlantParams};
use crane_sim::runner::{
    run_manual, Hoist, HoistStart, JoystickScript, ManualRunResult, RunOptions,
};

fn joystick(pp: &PlantParams) -> Joystick {
    let p = ManualParams {
        v_max_mps: 1.0,
        accel_mps2: 1.0 / sway_period_s(4.0),
        limits_m: (0.0, 30.0),
        delay_s: measure_dead_time(pp).unwrap(),
    };
    Joystick::new(p, pp.rope_length_m, 30.0, 0.005).unwrap()
}

fn plant(pp: &PlantParams, from: f64, seed: u64) -> Plant {
    Plant::new(PlantParams {
        initial_position_m: from,
        seed,
        ..pp.clone()
    })
    .unwrap()
}

fn opts(seed: u64, hoist: Option<Hoist>) -> RunOptions {
    RunOptions {
        cycle_jitter_s: 0.001,
        jitter_seed: seed,
        timeout_s: 60.0,
        settle_s: 3.0,
        hoist,
        ..RunOptions::default()
    }
}

fn report(name: &str, r: &ManualRunResult) {
    eprintln!(
        "{name}: end {:.4} m (max {:.4}), residual {:.3}°, max sway moving {:.2}°, stop {:?} s",
        r.final_position_m,
        r.max_position_m,
        r.residual_sway_deg,
        r.max_sway_moving_deg,
        r.stop_time_s
    );
}

fn script(steps: &[(f64, f64)], end_s: f64) -> JoystickScript {
    JoystickScript {
        steps: steps.to_vec(),
        end_s,
    }
}

#[test]
fn joystick_0p8_for_6s_then_release_leaves_no_sway() {
    let pp = PlantParams::default();
    for seed in [1, 2, 3] {
        let mut j = joystick(&pp);
        let r = run_manual(
            &mut j,
            &mut plant(&pp, 5.0, seed),
            &script(&[(0.0, 0.8)], 6.0),
            &opts(seed, None),
        )
        .unwrap();
        report("0.8 m/s 6 s", &r);
        assert!(r.stop_time_s.is_some());
        assert!(r.residual_sway_deg <= 0.3, "{}", r.residual_sway_deg);
        assert!(
            r.max_sway_moving_deg > 0.3,
            "it moved: {}",
            r.max_sway_moving_deg
        );
    }
}

#[test]
fn speed_steps_0p5_1_0p3_0_leave_no_sway() {
    let pp = PlantParams::default();
    let mut j = joystick(&pp);
    let s = script(&[(0.0, 0.5), (3.0, 1.0), (6.0, 0.3)], 9.0);
    let r = run_manual(&mut j, &mut plant(&pp, 2.0, 4), &s, &opts(4, None)).unwrap();
    report("0.5/1.0/0.3/0", &r);
    assert!(r.stop_time_s.is_some());
    assert!(r.residual_sway_deg <= 0.3, "{}", r.residual_sway_deg);
}

#[test]
fn held_towards_the_upper_limit_it_stops_before_it_and_can_move_away() {
    let pp = PlantParams::default();
    for seed in [5, 6] {
        let mut j = joystick(&pp);
        let mut p = plant(&pp, 25.0, seed);
        let r = run_manual(
            &mut j,
            &mut p,
            &script(&[(0.0, 1.0)], 30.0),
            &opts(seed, None),
        )
        .unwrap();
        report("+1.0 from 25 m", &r);
        assert!(r.max_position_m <= 30.0, "{}", r.max_position_m);
        assert!(r.final_position_m >= 29.5, "{}", r.final_position_m);
        assert!(
            r.final_position_m <= 30.0 - LIMIT_MARGIN_M + 0.02,
            "{}",
            r.final_position_m
        );
        assert!(r.residual_sway_deg <= 0.3, "{}", r.residual_sway_deg);
        let at = r.final_position_m;
        let back = run_manual(
            &mut j,
            &mut p,
            &script(&[(0.0, -0.5)], 8.0),
            &opts(seed, None),
        )
        .unwrap();
        report("then -0.5", &back);
        assert!(
            back.final_position_m < at - 1.5,
            "{} from {at}",
            back.final_position_m
        );
        assert!(back.residual_sway_deg <= 0.3, "{}", back.residual_sway_deg);
    }
}

#[test]
fn hoisting_while_driving_manually() {
    let pp = PlantParams::default();
    for (to_m, speed, at_s) in [(5.5, 0.3, 2.0), (2.5, 0.3, 2.0), (6.0, 0.5, 5.0)] {
        let mut j = joystick(&pp);
        let hoist = Hoist {
            start: HoistStart::AfterS(at_s),
            to_m,
            speed_mps: speed,
        };
        let s = script(&[(0.0, 0.8)], 7.0);
        let r = run_manual(&mut j, &mut plant(&pp, 2.0, 7), &s, &opts(7, Some(hoist))).unwrap();
        report(
            &format!("0.8 m/s 7 s, rope 4→{to_m} at {speed} m/s from {at_s} s"),
            &r,
        );
        assert!(r.residual_sway_deg <= 0.3, "{}", r.residual_sway_deg);
    }
}

/// What a fault does (the follower released mid-move, the request still held).
#[test]
fn a_release_while_moving_is_a_sway_free_stop() {
    let pp = PlantParams::default();
    let mut j = joystick(&pp);
    let mut p = plant(&pp, 2.0, 8);
    // Armed by a first reading at rest.
    j.step(0.0, 0.0, p.laser_position_m(), p.rope_length_m());
    p.step(0.01, 0.0);
    // Run 5 s at the request, then release while the operator still holds it.
    let mut t = p.time_s();
    let end = t + 5.0;
    while t < end {
        let o = j.step(t, 1.0, p.laser_position_m(), p.rope_length_m());
        p.step(0.01, o.speed_ref_mps);
        t = p.time_s();
    }
    assert!(p.trolley_speed_mps() > 0.3);
    j.release();
    while t < end + 20.0 {
        let o = j.step(t, 1.0, p.laser_position_m(), p.rope_length_m());
        p.step(0.01, o.speed_ref_mps);
        t = p.time_s();
    }
    assert!(!j.is_moving());
    let residual = p.residual_sway_rad().to_degrees();
    eprintln!("release at 5 s: residual {residual:.3}°");
    assert!(residual <= 0.5, "{residual}");
}
