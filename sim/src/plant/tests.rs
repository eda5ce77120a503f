//! Plant behaviour tests: pendulum physics, drive properties, laser, determinism.

use super::*;
use crane_core::planner::G_MPS2;

fn run_const(plant: &mut Plant, speed_ref_mps: f64, duration_s: f64, dt_s: f64) {
    let n = (duration_s / dt_s).round() as usize;
    for _ in 0..n {
        plant.step(dt_s, speed_ref_mps);
    }
}

#[test]
fn small_angle_period_matches_two_pi_sqrt_l_over_g() {
    for l in [1.0, 4.0, 9.0] {
        let mut plant = Plant::new(PlantParams {
            initial_sway_rad: 0.01,
            ..PlantParams::ideal(l)
        })
        .expect("plant");
        // Time the downward zero crossings of θ (θ starts at its maximum).
        let dt = 1e-3;
        let mut last = plant.sway_rad();
        let mut crossings = Vec::new();
        while crossings.len() < 6 {
            plant.step(dt, 0.0);
            let th = plant.sway_rad();
            if last > 0.0 && th <= 0.0 {
                // Linear interpolation of the crossing time.
                let frac = last / (last - th);
                crossings.push(plant.time_s() - dt + frac * dt);
            }
            last = th;
        }
        let measured = (crossings[5] - crossings[0]) / 5.0;
        let expected = std::f64::consts::TAU * (l / G_MPS2).sqrt();
        let rel = (measured - expected).abs() / expected;
        assert!(rel < 0.005, "l={l}: {measured} vs {expected}");
        // Undamped and trolley held: energy is conserved.
        let e0 = pendulum::energy_per_kg(0.01, 0.0, l);
        let e = pendulum::energy_per_kg(plant.sway_rad(), plant.sway_rate_radps(), l);
        assert!((e - e0).abs() / e0 < 1e-6, "energy drift {e0} → {e}");
    }
}

#[test]
fn large_angle_period_is_longer_nonlinear() {
    let mut plant = Plant::new(PlantParams {
        initial_sway_rad: 0.5,
        ..PlantParams::ideal(4.0)
    })
    .expect("plant");
    let mut last = plant.sway_rad();
    let mut first = None;
    let mut second = None;
    while second.is_none() {
        plant.step(1e-3, 0.0);
        let th = plant.sway_rad();
        if last > 0.0 && th <= 0.0 {
            if first.is_none() {
                first = Some(plant.time_s());
            } else {
                second = Some(plant.time_s());
            }
        }
        last = th;
    }
    let t = second.unwrap_or(0.0) - first.unwrap_or(0.0);
    // T ≈ T0 (1 + θ0²/16) for θ0 = 0.5 rad: 1.6 % longer.
    let t0 = pendulum::period_s(4.0);
    assert!((t / t0 - (1.0 + 0.25 / 16.0)).abs() < 0.002, "{t} vs {t0}");
}

#[test]
fn paper_acceleration_for_one_period_leaves_no_sway() {
    // Stage 1 of the paper on the ideal plant: accelerate at a0 for exactly t1.
    let l = 4.0;
    let t1 = pendulum::period_s(l);
    let a0 = 1.0 / t1;
    let mut plant = Plant::new(PlantParams::ideal(l)).expect("plant");
    let dt = 1e-3;
    let n = (t1 / dt).round() as usize;
    let mut max_sway = 0.0f64;
    for k in 0..n {
        plant.step(dt, a0 * (k as f64 + 0.5) * dt);
        max_sway = max_sway.max(plant.sway_rad().abs());
    }
    // Peak 2 a0 / g; back to (almost) rest after one period.
    assert!(
        (max_sway - 2.0 * a0 / G_MPS2).abs() < 2e-3 * max_sway + 1e-4,
        "{max_sway} {}",
        plant.residual_sway_rad()
    );
    assert!(
        plant.residual_sway_rad() < 0.02 * max_sway,
        "{}",
        plant.residual_sway_rad()
    );
}

#[test]
fn damping_decays_sway() {
    let mut plant = Plant::new(PlantParams {
        initial_sway_rad: 0.05,
        pendulum_damping_ratio: 0.05,
        ..PlantParams::ideal(4.0)
    })
    .expect("plant");
    run_const(&mut plant, 0.0, 20.0, 0.01);
    // exp(−ζ ω t) = exp(−0.05 × 1.566 × 20) ≈ 0.21.
    let r = plant.residual_sway_rad() / 0.05;
    assert!((r - 0.209).abs() < 0.02, "{r}");
}

#[test]
fn slip_makes_steady_speed_one_to_three_percent_low() {
    for dir in [1.0, -1.0] {
        let mut plant = Plant::new(PlantParams::default()).expect("plant");
        run_const(&mut plant, 0.5 * dir, 8.0, 0.01);
        let ratio = plant.trolley_speed_mps() / (0.5 * dir);
        assert!((0.97..=0.99).contains(&ratio), "ratio {ratio}");
        // Also visible through the laser over one second.
        let x0 = plant.true_position_m();
        run_const(&mut plant, 0.5 * dir, 1.0, 0.01);
        let v = (plant.true_position_m() - x0) / 1.0;
        assert!((v / (0.5 * dir) - 0.98).abs() < 1e-3);
    }
}

#[test]
fn dead_time_delays_the_first_motion() {
    let p = PlantParams {
        laser_noise_sigma_m: 0.0,
        ..PlantParams::default()
    };
    let mut plant = Plant::new(p).expect("plant");
    let dt = 1e-3;
    let mut first_motion = None;
    for _ in 0..1000 {
        plant.step(dt, 0.3);
        if first_motion.is_none() && plant.true_position_m() > 0.0 {
            first_motion = Some(plant.time_s());
        }
    }
    let t = first_motion.unwrap_or(f64::INFINITY);
    assert!(t > 0.15 && t <= 0.152, "first motion at {t}");
}

#[test]
fn chatter_below_the_band_fluctuates_and_not_above() {
    // The trolley speed's range over 3 s at `speed_ref_mps`, after 3 s to settle.
    let speed_range = |speed_ref_mps: f64| {
        let mut plant = Plant::new(PlantParams::default()).expect("plant");
        run_const(&mut plant, speed_ref_mps, 3.0, 0.01);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..300 {
            plant.step(0.01, speed_ref_mps);
            lo = lo.min(plant.trolley_speed_mps());
            hi = hi.max(plant.trolley_speed_mps());
        }
        (lo, hi)
    };
    let (lo, hi) = speed_range(0.05);
    assert!(hi - lo > 0.01, "no chatter: {lo}..{hi}");
    let (lo, hi) = speed_range(0.1);
    assert!(hi - lo < 1e-6, "chatter above the band: {lo}..{hi}");
}

#[test]
fn brake_engages_and_slides_at_most_the_slide_distance() {
    let mut slides = Vec::new();
    for seed in 0..20 {
        let p = PlantParams {
            seed,
            lag_time_constant_s: 0.0,
            ramp_limit_mps2: 0.05,
            ..PlantParams::default()
        };
        let mut plant = Plant::new(p).expect("plant");
        run_const(&mut plant, 0.1, 4.0, 0.01);
        // The ramp brings the speed to 0 (no lag): brake engages just under 0.01 m/s.
        let mut engaged_at = None;
        for _ in 0..3000 {
            plant.step(0.001, 0.0);
            if engaged_at.is_none() && plant.drive.mode != DriveMode::Running {
                engaged_at = Some(plant.true_position_m());
            }
        }
        assert!(plant.brake_held());
        assert_eq!(plant.trolley_speed_mps(), 0.0);
        let x = plant.true_position_m();
        slides.push(x - engaged_at.unwrap_or(x));
        run_const(&mut plant, 0.0, 1.0, 0.01);
        assert_eq!(plant.true_position_m(), x, "held brake must not move");
    }
    assert!(
        slides.iter().all(|&s| (0.0..=0.0021).contains(&s)),
        "{slides:?}"
    );
    let spread =
        slides.iter().cloned().fold(0.0, f64::max) - slides.iter().cloned().fold(1.0, f64::min);
    assert!(spread > 0.001, "slide not random: {slides:?}");
}

#[test]
fn drive_is_symmetric() {
    let mut a = Plant::new(PlantParams {
        laser_noise_sigma_m: 0.0,
        brake_slide_max_m: 0.0,
        ..PlantParams::default()
    })
    .expect("plant");
    let mut b = a.clone();
    for k in 0..2000 {
        let r = if k < 1000 { 0.4 } else { 0.0 };
        a.step(0.005, r);
        b.step(0.005, -r);
        assert!((a.true_position_m() + b.true_position_m()).abs() < 1e-12);
        assert!((a.sway_rad() + b.sway_rad()).abs() < 1e-12);
    }
}

#[test]
fn encoder_drifts_from_the_laser_truth() {
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    run_const(&mut plant, 0.5, 10.0, 0.01);
    run_const(&mut plant, 0.0, 3.0, 0.01);
    let travel = plant.true_position_m();
    let drift = plant.encoder_position_m() - travel;
    assert!(travel > 4.0);
    assert!(
        drift > 0.002 * travel && drift < 0.006 * travel,
        "drift {drift}"
    );
    assert!((plant.laser_position_m() - travel).abs() < 0.003);
}

#[test]
fn laser_is_quantised_and_sampled_at_500_hz() {
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    let mut changes = 0u32;
    // 1 s in 0.5 ms steps while moving: the reading changes only at 2 ms sample instants.
    run_const(&mut plant, 0.5, 3.0, 0.01);
    let mut last = plant.laser_position_m();
    let mut values = Vec::new();
    let samples0 = plant.laser_samples();
    for k in 1..=2000 {
        plant.step(0.0005, 0.5);
        let v = plant.laser_position_m();
        if v != last {
            changes += 1;
            // A change only right after a sample instant (every 4th half-millisecond).
            assert_eq!(k % 4, 0, "laser changed between samples at step {k}");
        }
        last = v;
        values.push(v);
    }
    assert_eq!(plant.laser_samples() - samples0, 500);
    assert!(changes > 450, "{changes}");
    for v in values {
        let q = v / 1e-4;
        assert!((q - q.round()).abs() < 1e-6, "{v} not on the 0.1 mm grid");
    }
}

#[test]
fn laser_noise_has_the_configured_sigma() {
    let mut plant = Plant::new(PlantParams {
        initial_position_m: 10.0,
        ..PlantParams::default()
    })
    .expect("plant");
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let n = 5000;
    for _ in 0..n {
        plant.step(0.002, 0.0);
        let e = plant.laser_position_m() - 10.0;
        sum += e;
        sum2 += e * e;
    }
    let mean = sum / n as f64;
    let sd = (sum2 / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 5e-5, "{mean}");
    assert!((sd - 5e-4).abs() < 3e-5, "{sd}");
}

#[test]
fn same_seed_same_trajectory_other_seed_differs() {
    let run = |seed: u64| {
        let mut plant = Plant::new(PlantParams {
            seed,
            ..PlantParams::default()
        })
        .expect("plant");
        let mut out = Vec::new();
        for k in 0..1500 {
            let r = if k < 800 {
                0.06 + 0.0005 * k as f64
            } else {
                0.0
            };
            plant.step(0.01, r);
            out.push((
                plant.laser_position_m(),
                plant.true_position_m(),
                plant.sway_rad(),
            ));
        }
        out
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn bad_step_inputs_do_not_corrupt_the_state() {
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    plant.step(f64::NAN, 1.0);
    plant.step(-1.0, 1.0);
    assert_eq!(plant.time_s(), 0.0);
    plant.step(1.0, f64::INFINITY);
    assert_eq!(plant.true_position_m(), 0.0);
    assert!(plant.set_rope_length_m(0.0).is_err());
    assert!(plant.set_rope_length_m(6.0).is_ok());
    assert_eq!(plant.rope_length_m(), 6.0);
    assert!(Plant::new(PlantParams {
        rope_length_m: -1.0,
        ..PlantParams::default()
    })
    .is_err());
}

#[test]
fn hoisting_changes_the_rope_continuously_and_follows_the_adiabatic_sway_law() {
    // A free swing of 2° on 4 m, paid out slowly to 6 m: the action is an adiabatic
    // invariant, so the angle amplitude goes as l^(-3/4) (the 2 l' θ' term); without the
    // term it would not change at all.
    let mut plant = Plant::new(PlantParams {
        initial_sway_rad: 2f64.to_radians(),
        ..PlantParams::ideal(4.0)
    })
    .expect("plant");
    plant.hoist_to(6.0, 0.05).expect("hoist");
    assert_eq!(plant.rope_speed_mps(), 0.05);
    plant.step(20.0, 0.0);
    assert!(
        (plant.rope_length_m() - 5.0).abs() < 1e-9,
        "{}",
        plant.rope_length_m()
    );
    plant.step(30.0, 0.0);
    assert_eq!(plant.rope_length_m(), 6.0);
    assert_eq!(plant.rope_speed_mps(), 0.0);
    let want = 2.0 * (4.0f64 / 6.0).powf(0.75);
    let got = plant.residual_sway_rad().to_degrees();
    assert!((got - want).abs() < 0.03 * want, "{got} vs {want}");
    // Hauling in excites it again.
    plant.hoist_to(4.0, 0.05).expect("hoist");
    plant.step(45.0, 0.0);
    let back = plant.residual_sway_rad().to_degrees();
    assert!((back - 2.0).abs() < 0.06, "{back}");
    assert!(plant.hoist_to(3.0, 0.0).is_err());
    assert!(plant.hoist_to(f64::NAN, 1.0).is_err());
}

#[test]
fn sway_sensor_samples_late_with_bounded_noise_and_can_stop() {
    let l = 4.0;
    let mut plant = Plant::new(PlantParams {
        initial_sway_rad: 0.03,
        sway_sensor_period_s: 0.05,
        sway_sensor_latency_s: 0.06,
        sway_sensor_noise_m: 0.001,
        ..PlantParams::ideal(l)
    })
    .expect("plant");
    assert_eq!(
        plant.sway_sensor().map(|(v, s)| (v.is_nan(), s)),
        Some((true, 0))
    );
    // Truth history to check the latency against: (t, l·sin θ).
    let mut truth = vec![(0.0, l * plant.sway_rad().sin())];
    let mut last_seq = 0;
    let mut samples = 0;
    for _ in 0..2000 {
        plant.step(1e-3, 0.0);
        truth.push((plant.time_s(), l * plant.sway_rad().sin()));
        let (v, seq) = plant.sway_sensor().unwrap();
        if seq != last_seq {
            last_seq = seq;
            samples += 1;
            // The value taken 60 ms ago (±1 ms of the substep), within ±1 mm.
            let t_m = plant.time_s() - 0.06;
            let near = truth
                .iter()
                .filter(|(t, _)| (t - t_m).abs() <= 1.5e-3)
                .any(|(_, x)| (v - x).abs() <= 0.001 + 1e-4);
            assert!(near, "sample {v} at {}", plant.time_s());
        }
    }
    // 2 s at 50 ms, the first handed over at 60 ms.
    assert!((39..=40).contains(&samples), "{samples}");
    plant.freeze_sway_sensor_until(plant.time_s() + 0.5);
    let frozen = plant.sway_sensor();
    run_const(&mut plant, 0.0, 0.4, 1e-3);
    assert_eq!(plant.sway_sensor(), frozen, "counter and value hold");
    run_const(&mut plant, 0.0, 0.2, 1e-3);
    assert_ne!(plant.sway_sensor().map(|x| x.1), frozen.map(|x| x.1));
    plant.sway_sensor_nan_until(plant.time_s() + 1.0);
    run_const(&mut plant, 0.0, 0.2, 1e-3);
    assert!(plant.sway_sensor().is_some_and(|(v, _)| v.is_nan()));
    // Without a period there is no sensor.
    let none = Plant::new(PlantParams::ideal(l)).expect("plant");
    assert_eq!(none.sway_sensor(), None);
}

#[test]
fn a_gust_swings_a_load_at_rest() {
    let l = 4.0;
    let mut plant = Plant::new(PlantParams::ideal(l)).expect("plant");
    let half = 0.5 * std::f64::consts::TAU * (l / G_MPS2).sqrt();
    plant.gust(0.171, half);
    run_const(&mut plant, 0.0, half + 0.5, 1e-3);
    // Half a period of constant push: 2a/g.
    let want = 2.0 * 0.171 / G_MPS2;
    assert!(
        (plant.residual_sway_rad() - want).abs() < 0.02 * want,
        "{}",
        plant.residual_sway_rad()
    );
    assert_eq!(plant.true_position_m(), 0.0, "the trolley stays");
}
