//! Properties of the online planner over random moves, rope lengths, speed pairs and
//! dead times, driven by an ideal kinematic integrator with 5–15 ms cycle jitter.

use crane_core::planner::{
    sway_period_s, BrakingTable, MotionProfile, MoveRequest, Planner, PlannerParams,
    PlannerSettings, SpeedController, Stage,
};
use crane_core::test_support::{move_to, proptest_config};
use proptest::prelude::*;

/// The properties' fixed seed.
const SEED: u64 = 0x5eed_c4a1;

/// A table as commissioning would measure it on a drive with delay `tau`.
fn params(v_max: f64, v_min: f64, tau: f64) -> PlannerParams {
    let a_t = v_max / sway_period_s(4.0);
    let pts = [0.8, 1.0, 1.2, 1.5]
        .map(|f| {
            let v = f * v_min;
            (v, v * (tau + 0.005) + v * v / (2.0 * a_t))
        })
        .to_vec();
    let settings = PlannerSettings::paper_defaults()
        .with_v_max_mps(v_max)
        .with_v_min_mps(v_min)
        .with_dead_time_s(tau);
    PlannerParams::new(settings, BrakingTable::new(pts).unwrap()).unwrap()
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
    let v_max = p.params().v_max_mps();
    let a_max = p.max_accel_mps2();
    // The move's rope every cycle (the planner follows a changing one:
    // tests/hoist_closed_loop.rs).
    let rope = p.plan().map_or(5.0, |plan| plan.rope_length_m);
    let mut k = 0;
    while t < limit_s {
        if stop_at_s.is_some_and(|s| t >= s) && p.stage() != Stage::Stopping {
            p.stop(t);
        }
        let out = p.step(t, x, rope);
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

/// Start a move of `d` from 10 m (upwards when `dir`) at `rope`: the target, the
/// sway period and a time limit generous for any such move.
fn start_from_10m(p: &mut Planner, d: f64, dir: bool, rope: f64, v_min: f64) -> (f64, f64, f64) {
    let target = if dir { 10.0 + d } else { 10.0 - d };
    p.start_move(MoveRequest {
        position_m: 10.0,
        ..move_to(target, rope)
    })
    .unwrap();
    let t1 = sway_period_s(rope);
    (target, t1, d / v_min + 6.0 * t1 + 5.0)
}

/// Where the move would end (driven on a clone), then the move driven with a stop at
/// `stop_fraction` of that time: (stage, time, position, stop time).
fn drive_with_stop(
    p: &mut Planner,
    v_min: f64,
    jitter: &[f64],
    limit_s: f64,
    stop_fraction: f64,
) -> (Stage, f64, f64, f64) {
    let mut probe = p.clone();
    let (_, t_end, _) = drive(&mut probe, v_min, 10.0, jitter, limit_s, None);
    let stop_at = stop_fraction * t_end;
    let (stage, t, x) = drive(p, v_min, 10.0, jitter, limit_s, Some(stop_at));
    (stage, t, x, stop_at)
}

fn speeds() -> impl Strategy<Value = (f64, f64)> {
    (0.3f64..2.0, 0.05f64..0.4).prop_map(|(v_max, f)| (v_max, (f * v_max).max(0.03)))
}

/// [`drive`] `p` to the end: it arrives (stage 6) within `tol_m` of `target`. The
/// kinematic drive has no delay, so a configured τ only moves switches: the
/// stop stays within the dead-time compensation (`tol_m` = v_max·τ + 5 mm).
fn arrives_near(
    p: &mut Planner,
    v_min: f64,
    jitter: &[f64],
    limit_s: f64,
    target: f64,
    tol_m: f64,
) -> Result<(), TestCaseError> {
    let (stage, t, x) = drive(p, v_min, 10.0, jitter, limit_s, None);
    prop_assert_eq!(stage, Stage::Arrived, "after {} s", t);
    prop_assert!(
        (x - target).abs() <= tol_m,
        "stopped at {} for {}",
        x,
        target
    );
    Ok(())
}

/// [`drive_with_stop`] `p` with the stop at `stop_fraction` of the move: it
/// comes to rest (idle, or arrived if the stop came late) by finishing a
/// stage-1 ramp (`t1_s`) plus one period down, or a creep period plus brake.
/// Where it stopped, m.
fn stops_in_time(
    p: &mut Planner,
    v_min: f64,
    jitter: &[f64],
    limit_s: f64,
    stop_fraction: f64,
    t1_s: f64,
) -> Result<f64, TestCaseError> {
    let (stage, t, x, stop_at) = drive_with_stop(p, v_min, jitter, limit_s, stop_fraction);
    prop_assert!(matches!(stage, Stage::Idle | Stage::Arrived), "{:?}", stage);
    prop_assert!(
        t <= stop_at + 2.0 * t1_s + 0.1,
        "stopped at {} after stop at {}",
        t,
        stop_at
    );
    Ok(x)
}

/// A move: distance in `d`, direction, rope in `rope`, (v_max, v_min), dead time.
fn a_move(
    d: std::ops::Range<f64>,
    rope: std::ops::Range<f64>,
) -> impl Strategy<Value = (f64, bool, f64, (f64, f64), f64)> {
    (d, prop::bool::ANY, rope, speeds(), 0.0f64..0.3)
}

/// The control cycles' lengths, s (cycled through).
fn jitters() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.005f64..0.015, 16)
}

proptest! {
    #![proptest_config(proptest_config(48, SEED))]

    #[test]
    fn every_move_arrives_with_ramps_only(
        (d, dir, rope, (v_max, v_min), tau) in a_move(0.05f64..40.0, 1.0f64..15.0),
        jitter in jitters(),
    ) {
        let mut p = Planner::new(params(v_max, v_min, tau));
        let (target, _, limit) = start_from_10m(&mut p, d, dir, rope, v_min);
        arrives_near(&mut p, v_min, &jitter, limit, target, v_max * tau + 0.005)?;
    }

    #[test]
    fn stop_from_anywhere_reaches_idle_with_ramps_only(
        (d, dir, rope, (v_max, v_min), tau) in a_move(0.05f64..40.0, 1.0f64..15.0),
        stop_fraction in 0.0f64..1.0,
        jitter in jitters(),
    ) {
        let mut p = Planner::new(params(v_max, v_min, tau));
        let (_, t1, limit) = start_from_10m(&mut p, d, dir, rope, v_min);
        // Stop somewhere inside the move.
        stops_in_time(&mut p, v_min, &jitter, limit, stop_fraction, t1)?;
    }
}

/// What a learning sequence does between moves.
#[derive(Debug, Clone)]
enum Between {
    Nothing,
    Forget,
    Learning(bool),
    Restore {
        delay_s: Option<f64>,
        ratio: Option<f64>,
    },
    /// Carry the learned state of this planner over (a restart).
    RoundTrip,
}

fn between() -> impl Strategy<Value = Between> {
    prop_oneof![
        Just(Between::Nothing),
        Just(Between::Forget),
        prop::bool::ANY.prop_map(Between::Learning),
        (
            prop::option::of(-0.2f64..1.0),
            prop::option::of(0.7f64..1.3)
        )
            .prop_map(|(delay_s, ratio)| Between::Restore { delay_s, ratio }),
        Just(Between::RoundTrip),
    ]
}

proptest! {
    #![proptest_config(proptest_config(24, SEED))]

    /// Whatever is learned, restored, forgotten or switched off between moves (and
    /// whatever the drive's real delay and slip), the reference stays a ramp: every
    /// cycle |Δv| ≤ a0·dt, and |v| ≤ v_max.
    #[test]
    fn learned_values_never_step_the_reference(
        real_delay_s in 0.0f64..0.35,
        real_ratio in 0.95f64..1.0,
        configured_delay_s in 0.0f64..0.3,
        rope in 1.0f64..12.0,
        plan in prop::collection::vec((0.2f64..20.0, between(), prop::option::of(0.1f64..1.0)), 4),
        jitter in jitters(),
    ) {
        let mut p = Planner::new(params(1.0, 0.1, configured_delay_s));
        let (mut t, mut x) = (0.0f64, 1.0f64);
        // The drive applies each reference after `real_delay_s`, at `real_ratio`.
        let mut applied: std::collections::VecDeque<(f64, f64)> = Default::default();
        let mut k = 0usize;
        let mut last = 0.0f64;
        for (d, op, stop_fraction) in plan {
            match op {
                Between::Nothing => {}
                Between::Forget => prop_assert!(p.forget_learned().is_ok()),
                Between::Learning(on) => p.set_learning_enabled(on),
                Between::Restore { delay_s, ratio } => {
                    let mut s = p.learned_state();
                    s.delay_s = delay_s;
                    s.speed_ratio = ratio;
                    let before = p.learned_state();
                    if p.restore_learned(s).is_err() {
                        prop_assert_eq!(p.learned_state(), before);
                    }
                }
                Between::RoundTrip => {
                    let s = p.learned_state();
                    let mut fresh = Planner::new(params(1.0, 0.1, configured_delay_s));
                    prop_assert!(fresh.restore_learned(s.clone()).is_ok(), "{:?}", s);
                    prop_assert_eq!(fresh.learned_state(), s);
                }
            }
            let target = if k % 2 == 0 { x + d } else { x - d };
            p.start_move(MoveRequest { now_s: t, position_m: x, target_m: target, rope_length_m: rope }).unwrap();
            let a_max = p.max_accel_mps2();
            let t_start = t;
            let limit = t + d / 0.1 + 6.0 * sway_period_s(rope) + 8.0;
            let mut stopped = false;
            while t < limit {
                if let Some(f) = stop_fraction {
                    if !stopped && t - t_start >= f * 20.0 && p.stage().is_moving() {
                        p.stop(t);
                        stopped = true;
                    }
                }
                let out = p.step(t, x, rope);
                let v = out.speed_ref_mps;
                prop_assert!(v.is_finite() && v.abs() <= 1.0 + 1e-12);
                let dt = jitter[k % jitter.len()];
                if k > 0 {
                    let dt_prev = jitter[(k - 1) % jitter.len()];
                    prop_assert!(
                        (v - last).abs() <= a_max * dt_prev + 1e-9,
                        "step {} at {} ({:?})", v - last, t, out.stage
                    );
                }
                last = v;
                applied.push_back((t + real_delay_s, real_ratio * v));
                // Integrate the delayed drive over [t, t + dt].
                let mut now = t;
                let mut speed = applied.front().map_or(0.0, |e| e.1);
                while applied.len() > 1 && applied[1].0 <= t + dt {
                    let (ta, va) = applied[1];
                    x += speed * (ta - now).max(0.0);
                    now = ta.max(now);
                    speed = va;
                    applied.pop_front();
                }
                if applied.front().is_some_and(|e| e.0 <= t + dt) {
                    speed = applied.front().map_or(0.0, |e| e.1);
                }
                x += speed * (t + dt - now);
                t += dt;
                k += 1;
                // Let the standstill watch finish after arrival.
                if !out.stage.is_moving() && !p.learning_watch_pending() && v == 0.0 && speed == 0.0 {
                    break;
                }
            }
            let _ = p.take_lesson();
        }
    }
}

fn direct_params(v_max: f64, v_min: f64, tau: f64, a_max: Option<f64>) -> PlannerParams {
    let paper = params(v_max, v_min, tau);
    let settings = paper
        .settings()
        .with_profile(MotionProfile::Direct)
        .with_a_max_mps2(a_max);
    paper.with_settings(settings).unwrap()
}

proptest! {
    #![proptest_config(proptest_config(48, SEED))]

    #[test]
    fn direct_moves_arrive_with_ramps_only(
        (d, dir, rope, (v_max, v_min), tau) in a_move(0.001f64..40.0, 0.5f64..15.0),
        a_max in prop::option::of(0.05f64..2.0),
        jitter in jitters(),
    ) {
        let mut p = Planner::new(direct_params(v_max, v_min, tau, a_max));
        let (target, _, limit) = start_from_10m(&mut p, d, dir, rope, v_min);
        if let Some(a) = a_max {
            prop_assert!(p.max_accel_mps2() <= a + 1e-12);
        }
        arrives_near(&mut p, v_min, &jitter, limit, target, v_max * tau + 0.005)?;
    }

    #[test]
    fn direct_stop_from_anywhere_reaches_idle_short_of_the_target(
        (d, dir, rope, (v_max, v_min), tau) in a_move(0.01f64..40.0, 0.5f64..15.0),
        stop_fraction in 0.0f64..1.0,
        jitter in jitters(),
    ) {
        let mut p = Planner::new(direct_params(v_max, v_min, tau, None));
        let (target, t1, limit) = start_from_10m(&mut p, d, dir, rope, v_min);
        let x = stops_in_time(&mut p, v_min, &jitter, limit, stop_fraction, t1)?;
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
        p.start_move(move_to(5.0, rope)).unwrap();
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
