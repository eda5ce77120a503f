//! The learning API on the test-only ideal plant (pure delay + slip, exact pendulum).

use super::*;
use crate::planner::testsim::{commissioned_params, run, IdealPlant};
use crate::planner::{PlanError, Planner, SpeedController};

fn fixed(dt: f64) -> impl Fn(usize) -> f64 {
    move |_| dt
}

#[test]
fn the_first_move_learns_the_delay_and_uses_it_for_its_own_switch() {
    // Configured 0.10 s, the drive has 0.20 s.
    let mut params = commissioned_params(1.0, 0.1, 0.2, 1.0);
    params.dead_time_s = 0.10;
    let mut p = Planner::new(params);
    let mut plant = IdealPlant::new(4.0, 0.2, 1.0, 0.0);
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
    p.start_move(0.0, 0.0, 5.0, 4.0).unwrap();
    p.step(0.01, 0.0, 4.0);
    assert_eq!(p.forget_learned(), Err(PlanError::NotAllowed));
}
