use super::*;
use crate::planner::sway::SwayModel;
use crate::planner::G_MPS2;
use crate::test_support::proptest_config;
use proptest::prelude::*;

const CYCLE_S: f64 = 0.01;

fn params() -> ManualParams {
    ManualParams {
        v_max_mps: 1.0,
        accel_mps2: 1.0 / sway_period_s(4.0),
        limits_m: (0.0, 30.0),
        delay_s: 0.0,
    }
}

fn joystick() -> Joystick {
    Joystick::new(params(), 4.0, 30.0, CYCLE_S).expect("joystick")
}

/// What a run of a joystick script did on an ideal trolley (position = ∫ reference)
/// with the linearised pendulum of rope `pendulum_rope_m` (the shaper is told 4 m).
struct Outcome {
    position_m: f64,
    residual_deg: f64,
    max_deg: f64,
    max_speed_mps: f64,
    max_accel_mps2: f64,
    stopped: bool,
}

/// `script(t)` is the request at `t`; runs `duration_s` then 25 s more at request 0.
fn run(
    j: &mut Joystick,
    start_m: f64,
    pendulum_rope_m: f64,
    duration_s: f64,
    script: impl Fn(f64) -> f64,
) -> Outcome {
    let mut sway = SwayModel::default();
    let (mut x, mut last_v) = (start_m, 0.0);
    let (mut max_deg, mut max_v, mut max_a) = (0.0f64, 0.0f64, 0.0f64);
    let n = ((duration_s + 25.0) / CYCLE_S).round() as usize;
    let t0 = j.last_now_s.map_or(0.0, |t| t + CYCLE_S);
    for k in 0..n {
        let t = k as f64 * CYCLE_S;
        // The first cycle reads 0: it arms the follower (a fresh one is held off).
        let req = if k > 0 && t < duration_s {
            script(t)
        } else {
            0.0
        };
        let out = j.step(t0 + t, req, x, 4.0);
        let v = out.speed_ref_mps;
        // The reference is held for the cycle: a velocity step at the cycle start.
        sway.step((v - last_v) / 1e-3, 1e-3, pendulum_rope_m);
        sway.step(0.0, CYCLE_S - 1e-3, pendulum_rope_m);
        max_a = max_a.max((v - last_v).abs() / CYCLE_S);
        max_v = max_v.max(v.abs());
        max_deg = max_deg.max(sway.theta_rad().abs().to_degrees());
        last_v = v;
        x += v * CYCLE_S;
    }
    Outcome {
        position_m: x,
        residual_deg: sway.amplitude_rad(pendulum_rope_m).to_degrees(),
        max_deg,
        max_speed_mps: max_v,
        max_accel_mps2: max_a,
        stopped: !j.is_moving() && last_v == 0.0,
    }
}

/// The worst sway a speed change at `a` leaves unshaped: 2a/g, degrees.
fn unshaped_bound_deg(a: f64) -> f64 {
    (2.0 * a / G_MPS2).to_degrees()
}

/// The share of an unshaped sway that the manual ZVD leaves on a pendulum whose
/// period is `factor` × the live rope's.
fn zvd_share(factor: f64) -> f64 {
    let r = factor / DESIGN_PERIOD_FACTOR;
    (std::f64::consts::FRAC_PI_2 / r).cos().powi(2)
}

#[test]
fn joystick_then_release_leaves_no_sway_even_with_the_period_20_percent_off() {
    // ZVD leaves ≤ 9.6 % of each ramp's unshaped sway at ±20 %: two ramps of 3.2 s here.
    for (rope, bound) in [(4.0, 0.02), (4.0 * 1.2 * 1.2, 0.4), (4.0 * 0.8 * 0.8, 0.4)] {
        let mut j = joystick();
        let o = run(&mut j, 5.0, rope, 6.0, |_| 0.8);
        assert!(o.stopped);
        assert!(o.residual_deg <= bound, "rope {rope}: {}°", o.residual_deg);
        assert!(o.max_deg > 0.1, "it did move: {}", o.max_deg);
        assert!(o.max_speed_mps <= 0.8 + 1e-9);
    }
}

#[test]
fn speed_steps_leave_no_sway() {
    let mut j = joystick();
    let script = |t: f64| match t {
        t if t < 3.0 => 0.5,
        t if t < 6.0 => 1.0,
        t if t < 9.0 => 0.3,
        _ => 0.0,
    };
    let o = run(&mut j, 0.0, 4.0, 12.0, script);
    assert!(o.residual_deg <= 0.02, "{}", o.residual_deg);
    let o = run(&mut joystick(), 0.0, 4.0 * 1.44, 12.0, script);
    assert!(o.residual_deg <= 0.3, "{}", o.residual_deg);
}

#[test]
fn zv_would_not_hold_the_promise_at_20_percent() {
    // The argument for ZVD, checked: the same release shaped by ZV on a 20 % longer
    // period leaves more than 0.3°.
    let zv = Shaper::for_rope(ShaperKind::Zv, 4.0).unwrap();
    let zvd = Shaper::new(ShaperKind::Zvd, DESIGN_PERIOD_FACTOR * sway_period_s(4.0)).unwrap();
    let a = params().accel_mps2;
    let ramp = |u: f64| (a * u).clamp(0.0, 0.8);
    let residual = |s: &Shaper| {
        let mut m = SwayModel::default();
        let (mut t, mut last) = (0.0, 0.0);
        while t < 15.0 {
            let v = s.apply(t, ramp);
            m.step((v - last) / 1e-3, 1e-3, 4.0 * 1.44);
            last = v;
            t += 1e-3;
        }
        m.amplitude_rad(4.0 * 1.44).to_degrees()
    };
    assert!(residual(&zv) > 0.3, "{}", residual(&zv));
    assert!(residual(&zvd) < 0.3, "{}", residual(&zvd));
}

#[test]
fn soft_limit_stops_before_the_limit_and_moving_away_stays_possible() {
    let mut j = joystick();
    let o = run(&mut j, 25.0, 4.0, 30.0, |_| 1.0);
    assert!(
        o.position_m <= 30.0 - LIMIT_MARGIN_M + 0.01,
        "{}",
        o.position_m
    );
    assert!(o.position_m >= 29.5, "{}", o.position_m);
    assert!(o.residual_deg <= 0.05, "{}", o.residual_deg);
    let at = o.position_m;
    let back = run(&mut j, at, 4.0, 10.0, |_| -0.5);
    assert!(back.position_m < at - 2.0, "{} from {at}", back.position_m);
    // The lower limit too, from full speed.
    let mut j = joystick();
    let o = run(&mut j, 6.0, 4.0, 40.0, |_| -1.0);
    assert!(o.position_m >= LIMIT_MARGIN_M - 0.01, "{}", o.position_m);
    assert!(o.position_m <= 0.5, "{}", o.position_m);
}

#[test]
fn a_release_holds_the_request_off_until_it_reads_zero() {
    let mut j = joystick();
    // A fresh follower is held off: a deflected joystick at start moves nothing.
    for k in 0..100 {
        assert_eq!(
            j.step(k as f64 * CYCLE_S, 0.5, 10.0, 4.0).speed_ref_mps,
            0.0
        );
    }
    j.step(1.0, 0.0, 10.0, 4.0);
    assert!(!j.is_held_off());
    let mut t = 1.0;
    while t < 5.0 {
        t += CYCLE_S;
        j.step(t, 0.5, 10.0, 4.0);
    }
    assert!(j.speed_ref_mps() > 0.1);
    j.release();
    let released_at = t;
    while j.is_moving() && t < 30.0 {
        t += CYCLE_S;
        let v = j.step(t, 0.5, 10.0, 4.0).speed_ref_mps;
        assert!((0.0..=0.5).contains(&v), "{v}");
    }
    // The ramp down (≤ v/a = 2 s) plus the shaper's duration (one period).
    assert!(!j.is_moving());
    assert!(
        t - released_at <= 2.0 + sway_period_s(4.0) + 0.05,
        "{}",
        t - released_at
    );
    assert_eq!(j.step(t + 0.01, 0.5, 10.0, 4.0).speed_ref_mps, 0.0);
}

#[test]
fn bad_inputs_never_move_the_axis() {
    let mut j = joystick();
    j.step(0.0, 0.0, 10.0, 4.0);
    for (k, req) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
        .into_iter()
        .enumerate()
    {
        let o = j.step(0.01 * (k + 1) as f64, req, 10.0, 4.0);
        assert_eq!(o.speed_ref_mps, 0.0);
    }
    // A lost position: nothing towards a limit.
    for k in 0..50 {
        let o = j.step(0.1 + 0.01 * k as f64, 1.0, f64::NAN, f64::NAN);
        assert_eq!(o.speed_ref_mps, 0.0);
        assert!(o.limited);
    }
    // Above v_max is v_max.
    let o = run(&mut joystick(), 0.0, 4.0, 20.0, |t| {
        if t < 0.5 {
            0.0
        } else {
            7.0
        }
    });
    assert!(o.max_speed_mps <= 1.0 + 1e-9);
    assert!(Joystick::new(
        ManualParams {
            accel_mps2: 0.0,
            ..params()
        },
        4.0,
        30.0,
        0.01
    )
    .is_none());
    assert!(Joystick::new(
        ManualParams {
            limits_m: (5.0, 5.0),
            ..params()
        },
        4.0,
        30.0,
        0.01
    )
    .is_none());
}

proptest! {
    #![proptest_config(proptest_config(32, 0x6a09_e667))]

    /// Any joystick script (up to five speeds, 0.3–4 s each) on a pendulum whose period
    /// is up to 20 % off the shaper's: never beyond v_max or the acceleration limit,
    /// stops, and leaves at most ZVD's share of the unshaped bound.
    #[test]
    fn any_script_stops_sway_free_within_the_limits(
        speeds in proptest::collection::vec(-1.2f64..1.2, 1..5),
        durations in proptest::collection::vec(0.3f64..4.0, 5),
        period_factor in 0.8f64..1.2,
    ) {
        let ends: Vec<f64> = durations.iter().scan(0.0, |acc, d| { *acc += d; Some(*acc) }).collect();
        let total = ends[speeds.len() - 1];
        let script = |t: f64| {
            let i = ends.iter().position(|&e| t < e).unwrap_or(speeds.len() - 1);
            speeds[i.min(speeds.len() - 1)]
        };
        let rope = 4.0 * period_factor * period_factor;
        let o = run(&mut joystick(), 15.0, rope, total, script);
        let a = params().accel_mps2;
        prop_assert!(o.stopped);
        prop_assert!(o.max_speed_mps <= 1.0 + 1e-9);
        prop_assert!(o.max_accel_mps2 <= a * (1.0 + 1e-6) + 1e-9, "{}", o.max_accel_mps2);
        // Each ramp (every request and the release) adds at most 2a/g unshaped.
        let share = zvd_share(period_factor);
        let bound = (speeds.len() as f64 + 1.0) * share * unshaped_bound_deg(a) + 0.01;
        prop_assert!(zvd_share(0.8).max(zvd_share(1.2)) * unshaped_bound_deg(a) <= 0.3);
        prop_assert!(o.residual_deg <= bound, "{} > {}", o.residual_deg, bound);
    }
}
