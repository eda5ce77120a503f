//! The learning API on the test-only ideal plant (pure delay + slip, exact pendulum).

use super::*;
use crate::planner::estimate::SpeedRatio;
use crate::planner::testsim::{commissioned_params, run, IdealPlant};
use crate::planner::{MoveRequest, PlanError, Planner, SpeedController, Stage};
use crate::test_support::move_to;

fn fixed(dt: f64) -> impl Fn(usize) -> f64 {
    move |_| dt
}

/// A planner configured with 0.10 s of dead time (its table commissioned on the
/// drive's 0.20 s), and that drive: the 0.10 s it does not know is what it learns.
fn configured_short_of_the_drive() -> (Planner, IdealPlant) {
    let params = commissioned_params(1.0, 0.1, 0.2, 1.0)
        .with_dead_time_s(0.10)
        .unwrap();
    (Planner::new(params), IdealPlant::new(4.0, 0.2, 1.0, 0.0))
}

#[test]
fn the_first_move_learns_the_delay_and_uses_it_for_its_own_switch() {
    // Configured 0.10 s, the drive has 0.20 s.
    let (mut p, mut plant) = configured_short_of_the_drive();
    let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), None);
    assert!(r.arrived);
    assert!(r.residual_deg < 0.1, "{}°", r.residual_deg);
    let d = p.delay_in_use_s();
    assert!((d - 0.2).abs() < 0.01, "learned {d}");
}

#[test]
fn forget_and_restore() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.15, 1.0));
    let s = LearnedState {
        delay_s: Some(0.2),
        speed_ratio: Some(0.98),
        braking: None,
        moves: 3,
    };
    p.restore_learned(s.clone()).unwrap();
    assert_eq!(p.learned_state(), s);
    assert_eq!(p.delay_in_use_s(), 0.2);
    assert_eq!(p.speed_ratio_in_use(), 0.98);
    assert!(p
        .restore_learned(LearnedState {
            delay_s: Some(5.0),
            ..s.clone()
        })
        .is_err());
    assert_eq!(p.learned_state(), s, "a refused state changes nothing");
    p.forget_learned().unwrap();
    assert_eq!(p.delay_in_use_s(), 0.15);
    assert_eq!(p.learned_moves(), 0);
    p.start_move(move_to(5.0, 4.0)).unwrap();
    p.step(0.01, 0.0, 4.0);
    assert_eq!(p.forget_learned(), Err(PlanError::NotAllowed));
}

/// After `run`, hold the axis still at its final position for `s` seconds.
fn stand_still(p: &mut Planner, plant: &IdealPlant, from_s: f64, s: f64) {
    let mut t = from_s;
    while t < from_s + s {
        p.step(t, plant.x_m, plant.rope_m);
        t += 0.01;
    }
}

fn taught_planner() -> (Planner, IdealPlant) {
    let (mut p, mut plant) = configured_short_of_the_drive();
    let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), None);
    stand_still(&mut p, &plant, r.move_time_s + 1.0, 2.0);
    (p, plant)
}

#[test]
fn one_lesson_per_move_with_the_braking_measured_at_standstill() {
    let (mut p, _) = taught_planner();
    let lesson = p.take_lesson().expect("a lesson");
    assert_eq!(p.take_lesson(), None, "only once");
    assert_eq!(lesson.moves, 1);
    assert_eq!(lesson.delay_s.0, 0.1);
    assert!((lesson.delay_s.1 - 0.2).abs() < 0.01, "{lesson:?}");
    let measured = lesson.measured_braking_m.expect("braking taught");
    // The ideal plant brakes exactly as the table says (it was commissioned on it).
    assert!(
        (measured - lesson.braking_distance_m.0).abs() < 0.002,
        "{lesson:?}"
    );
    assert!(p.learned_state().braking.is_some());
}

#[test]
fn stopped_and_disturbed_moves_teach_nothing() {
    for disturb in [false, true] {
        let (mut p, mut plant) = configured_short_of_the_drive();
        let stop_at = (!disturb).then_some(6.0);
        if disturb {
            // Disturbed during the move (the shell saw a target change).
            p.start_move(move_to(8.0, 4.0)).unwrap();
            p.mark_disturbed();
            let mut x = 0.0;
            let mut t = 0.0;
            while p.stage() != Stage::Arrived && t < 60.0 {
                x += p.step(t, x, 4.0).speed_ref_mps * 0.01;
                t += 0.01;
            }
            stand_still(&mut p, &IdealPlant::new(4.0, 0.0, 1.0, x), t, 2.0);
        } else {
            run(&mut p, &mut plant, 8.0, &fixed(0.01), stop_at);
            stand_still(&mut p, &plant, 30.0, 2.0);
        }
        assert_eq!(p.take_lesson(), None, "disturbed {disturb}");
        assert_eq!(p.learned_moves(), 0);
        assert_eq!(p.learned_state().delay_s, None);
    }
}

#[test]
fn learning_off_uses_the_configured_values_only() {
    let (mut p, mut plant) = configured_short_of_the_drive();
    p.set_learning_enabled(false);
    let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), None);
    stand_still(&mut p, &plant, r.move_time_s + 1.0, 2.0);
    assert_eq!(p.delay_in_use_s(), 0.1);
    assert_eq!(p.take_lesson(), None);
    assert_eq!(p.learned_moves(), 0);
    assert!(
        r.residual_deg > 0.3,
        "the wrong config shows: {}",
        r.residual_deg
    );
}

#[test]
fn restore_refuses_tampered_or_foreign_braking_fits_whole() {
    let (p, _) = taught_planner();
    let good = p.learned_state();
    let mut fresh = Planner::new(p.params().clone());
    fresh.restore_learned(good.clone()).unwrap();
    // The same facts, re-solved on restore: equal to rounding.
    let back = fresh.learned_state();
    assert_eq!(
        (back.delay_s, back.speed_ratio, back.moves),
        (good.delay_s, good.speed_ratio, good.moves)
    );
    let (b, g) = (back.braking.unwrap(), good.braking.unwrap());
    assert_eq!(
        (b.measured.information, b.measurements),
        (g.measured.information, g.measurements)
    );
    let coefficients = |x: &LearnedBraking| [x.coast_delay_s, x.coast_delay_s_per_mps2, x.slide_m];
    for (x, y) in coefficients(&b).into_iter().zip(coefficients(&g)) {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }

    let mut tampered = good.clone();
    if let Some(b) = tampered.braking.as_mut() {
        b.slide_m += 0.005;
    }
    let mut q = Planner::new(p.params().clone());
    assert!(matches!(
        q.restore_learned(tampered),
        Err(LearnError::Braking(_))
    ));
    assert_eq!(q.learned_moves(), 0, "refused whole");

    // Learned against another table (the config changed): refused.
    let other = p
        .params()
        .clone()
        .with_braking_table(crate::planner::BrakingTable::new(vec![(0.1, 0.05)]).unwrap());
    let mut r = Planner::new(other);
    assert!(r.restore_learned(good).is_err());
}

#[test]
fn forget_brings_the_speed_ratio_back_to_one() {
    let mut p = Planner::new(commissioned_params(1.0, 0.1, 0.15, 0.97));
    let mut plant = IdealPlant::new(4.0, 0.15, 0.97, 0.0);
    let r = run(&mut p, &mut plant, 8.0, &fixed(0.01), None);
    assert!((p.speed_ratio_in_use() - 0.97).abs() < 0.005);
    stand_still(&mut p, &plant, r.move_time_s + 1.0, 2.0);
    p.forget_learned().unwrap();
    assert_eq!(p.speed_ratio_in_use(), 1.0);
    // And the next move starts from 1, not from the forgotten move's fit.
    p.start_move(MoveRequest {
        now_s: 100.0,
        position_m: plant.x_m,
        ..move_to(0.0, 4.0)
    })
    .unwrap();
    assert_eq!(p.speed_ratio_in_use(), 1.0);
}

/// A brake measured before any speed ratio was known (a first creep-only move) is not
/// taught with ratio 1: it waits and is taught with the first ratio measured later.
#[test]
fn a_brake_measured_before_any_speed_ratio_waits_for_one() {
    let params = commissioned_params(1.0, 0.1, 0.15, 1.0);
    let mut l = Learner::new(&params);
    let fresh = SpeedRatio::default();
    let drive = Drive {
        params: &params,
        ratio: &fresh,
        cycle_s: 0.0,
    };
    // The real crane: 3 % slow, coast 0.1 m/s × 0.2 s + 1 mm.
    let (k, coast) = (0.97, 0.021);
    let brake = |a: f64, ratio: f64, ratio_measured: bool| BrakeStart {
        remaining_m: 0.5,
        v_b_mps: 0.1,
        a_mps2: a,
        ratio,
        ratio_measured,
        ramp_in_per_ratio_m: 0.0,
        rope_m: 4.0,
        target_m: 10.0,
        direction: 1.0,
    };
    // The standstill that makes the measured distance `d`.
    let rest_for = |d: f64| 10.0 - (0.5 - d);
    let slow = brake(0.025, 1.0, false);
    let d_slow = k * 0.01 / (2.0 * 0.025) + coast;
    assert_eq!(l.teach_braking(drive, &slow, rest_for(d_slow)), None);
    assert!(l.braking.is_none() && l.pending_brake.is_some());
    // A later move measured the ratio and brakes at the table's ramp.
    l.speed_ratio = Some(k);
    let fast = brake(0.25, k, true);
    let d_fast = k * 0.01 / (2.0 * 0.25) + coast;
    let got = l
        .teach_braking(drive, &fast, rest_for(d_fast))
        .expect("taught");
    assert!((got - d_fast).abs() < 1e-9);
    let fit = l.braking.expect("fitted");
    assert_eq!(fit.measurements, 2, "the waiting brake was taught first");
    assert!(l.pending_brake.is_none());
    // Both taught with k: the coast is right at the slow ramp (with ratio 1 it would
    // have read 6 mm short).
    let e = fit.distance_m(0.1, 0.025, k) - d_slow;
    assert!(e.abs() < 0.001, "{e} {fit:?}");
}

/// `braking_distance_in_use_m`: the configured table at its own rope until a
/// braking model is learned; then the lesson's "new" prediction at v_min, and the
/// same restored on a fresh planner (what `learned show` computes).
#[test]
fn the_braking_distance_in_use_is_the_table_then_the_learned_model() {
    let p = Planner::new(commissioned_params(1.0, 0.1, 0.15, 1.0));
    let rope = p.params().braking_table_rope_length_m();
    assert!(!p.braking_learned());
    for &(v, d) in p.params().braking_table().points() {
        let got = p.braking_distance_in_use_m(v, rope);
        assert!((got - d).abs() < 1e-9, "table {d} at {v}: {got}");
    }
    let (mut taught, plant) = taught_planner();
    let lesson = taught.take_lesson().expect("a lesson");
    assert!(taught.braking_learned());
    let v_min = taught.params().v_min_mps();
    let now = taught.braking_distance_in_use_m(v_min, plant.rope_m);
    assert!(
        (now - lesson.braking_distance_m.1).abs() < 1e-9,
        "{now} {lesson:?}"
    );
    let mut fresh = Planner::new(taught.params().clone());
    fresh.restore_learned(taught.learned_state()).unwrap();
    assert!(fresh.braking_learned());
    let restored = fresh.braking_distance_in_use_m(v_min, plant.rope_m);
    assert!((restored - now).abs() < 1e-9, "{restored} vs {now}");
}
