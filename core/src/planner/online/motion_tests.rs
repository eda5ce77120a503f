//! One test per row of the transition table in [`super`] (`online::motion`), on a
//! kinematic axis (the laser reads the integrated reference; a script can move it).

use crate::planner::testsim::commissioned_params;
use crate::planner::{MotionProfile, MoveRequest, Planner, ProfileKind, SpeedController, Stage};

const DT_S: f64 = 0.01;
const ROPE_M: f64 = 4.0;

fn planner(profile: MotionProfile) -> Planner {
    let params = commissioned_params(1.0, 0.1, 0.0, 1.0)
        .with_profile(profile)
        .unwrap();
    Planner::new(params)
}

fn request(now_s: f64, from_m: f64, to_m: f64) -> MoveRequest {
    MoveRequest {
        now_s,
        position_m: from_m,
        target_m: to_m,
        rope_length_m: ROPE_M,
    }
}

/// Run a move 0 → `target_m` for up to 60 s; `script(p, t, x)` may act on the planner
/// and returns a laser offset, m (`None`: the laser is lost). Returns the stages
/// seen, in order, repeats folded.
fn stages(
    p: &mut Planner,
    target_m: f64,
    mut script: impl FnMut(&mut Planner, f64, f64) -> Option<f64>,
) -> Vec<Stage> {
    p.start_move(request(0.0, 0.0, target_m)).unwrap();
    let (mut x, mut t) = (0.0, 0.0);
    let mut seen = vec![p.stage()];
    while t < 60.0 {
        let laser = script(p, t, x).map_or(f64::NAN, |off| x + off);
        let out = p.step(t, laser, ROPE_M);
        if seen.last() != Some(&out.stage) {
            seen.push(out.stage);
        }
        if !out.stage.is_moving() && t > 0.0 {
            break;
        }
        x += out.speed_ref_mps * DT_S;
        t += DT_S;
    }
    seen
}

fn plain(_: &mut Planner, _: f64, _: f64) -> Option<f64> {
    Some(0.0)
}

use Stage::*;

/// The shortest distance (1 mm steps) whose paper plan is of `kind`.
fn distance_of_kind(kind: ProfileKind) -> f64 {
    (1..3000)
        .map(|mm| mm as f64 * 1e-3)
        .find(|&d| {
            let mut p = planner(MotionProfile::Paper);
            p.start_move(request(0.0, 0.0, d)).unwrap();
            p.plan().is_some_and(|plan| plan.kind == kind)
        })
        .expect("a distance of that kind")
}

#[test]
fn transition_a_move_shorter_than_min_move_arrives_at_once() {
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        let mut p = planner(profile);
        p.start_move(request(0.0, 1.0, 1.0001)).unwrap();
        assert_eq!(p.stage(), Arrived, "{profile:?}");
        // And again from Arrived.
        p.start_move(request(1.0, 1.0, 1.0002)).unwrap();
        assert_eq!(p.stage(), Arrived, "{profile:?}");
    }
}

#[test]
fn transition_a_move_starts_in_stage_1_from_idle_and_arrived() {
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        let mut p = planner(profile);
        assert_eq!(p.stage(), Idle);
        assert_eq!(*stages(&mut p, 3.0, plain).last().unwrap(), Arrived);
        p.start_move(request(100.0, 3.0, 0.0)).unwrap();
        assert_eq!(p.stage(), Accelerate, "{profile:?}");
    }
}

#[test]
fn transition_the_paper_full_profile_runs_1_2_3_4_5_6() {
    let mut p = planner(MotionProfile::Paper);
    let seen = stages(&mut p, 8.0, plain);
    assert_eq!(
        seen,
        [Accelerate, Cruise, Decelerate, Creep, Brake, Arrived]
    );
}

#[test]
fn transition_a_full_profile_whose_laser_is_past_the_threshold_skips_the_cruise() {
    // The laser jumps 9 m ahead during stage 1: at its end remaining ≤ the 2→3
    // threshold, so stage 3 follows stage 1 at once.
    let mut p = planner(MotionProfile::Paper);
    let seen = stages(&mut p, 12.0, |p, t, _| {
        let t1 = p.t1_s().unwrap();
        Some(if t > 0.5 * t1 { 9.0 } else { 0.0 })
    });
    assert_eq!(seen[..2], [Accelerate, Decelerate], "{seen:?}");
}

#[test]
fn transition_a_creep_only_move_runs_1_4_5_6() {
    let d = distance_of_kind(ProfileKind::CreepOnly);
    let mut p = planner(MotionProfile::Paper);
    assert_eq!(
        stages(&mut p, d, plain),
        [Accelerate, Creep, Brake, Arrived]
    );
}

#[test]
fn transition_a_short_paper_move_brakes_at_its_peak() {
    let d = distance_of_kind(ProfileKind::Short);
    let mut p = planner(MotionProfile::Paper);
    assert_eq!(stages(&mut p, d, plain), [Accelerate, Brake, Arrived]);
}

#[test]
fn transition_a_direct_move_runs_1_2_3_5_6() {
    let mut p = planner(MotionProfile::Direct);
    let seen = stages(&mut p, 8.0, plain);
    assert_eq!(seen, [Accelerate, Cruise, Decelerate, Brake, Arrived]);
}

#[test]
fn transition_a_stop_or_a_lost_laser_ramps_through_stopping_to_idle() {
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        for stop_at_s in [1.0, 5.0, 9.0] {
            let mut p = planner(profile);
            let seen = stages(&mut p, 8.0, |p, t, _| {
                if (t - stop_at_s).abs() < 0.5 * DT_S {
                    p.stop(t);
                }
                Some(0.0)
            });
            assert_eq!(
                seen[seen.len() - 2..],
                [Stopping, Idle],
                "{profile:?} {seen:?}"
            );
        }
        let mut p = planner(profile);
        let seen = stages(&mut p, 8.0, |_, t, _| (t < 3.0).then_some(0.0));
        assert_eq!(
            seen[seen.len() - 2..],
            [Stopping, Idle],
            "lost laser {profile:?} {seen:?}"
        );
    }
}

#[test]
fn transition_a_halt_goes_to_idle_at_once() {
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        let mut p = planner(profile);
        let seen = stages(&mut p, 8.0, |p, t, _| {
            if (t - 2.0).abs() < 0.5 * DT_S {
                p.halt(t);
            }
            Some(0.0)
        });
        assert_eq!(seen.last(), Some(&Idle), "{profile:?} {seen:?}");
        assert!(!seen.contains(&Stopping), "{profile:?} {seen:?}");
    }
}

#[test]
fn transition_stop_and_halt_at_standstill_change_nothing() {
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        let mut p = planner(profile);
        p.stop(0.0);
        p.halt(0.0);
        assert_eq!(p.stage(), Idle);
        assert_eq!(*stages(&mut p, 2.0, plain).last().unwrap(), Arrived);
        p.stop(50.0);
        p.halt(50.0);
        assert_eq!(p.stage(), Arrived, "{profile:?}");
        assert_eq!(p.step(50.0, 2.0, ROPE_M).speed_ref_mps, 0.0);
    }
}
