//! The simulated plant's braking distance over (v_b, ramp rate): the shape the
//! learned braking model (crane_core::planner::estimate::braking) must follow, as
//! four tables on stderr.
//!
//! `cargo run --release -p crane-sim --example braking_shape_tables [TABLE…]`,
//! TABLE one of `coast` (coast over speed and ramp), `scatter` (its scatter near
//! the ramp limit), `off-ramp` (braking off a ramp against from steady speed),
//! `single` (single brakes at the ramp limit); none: all four, in that order.

use crane_sim::plant::commissioning::{brake_to_standstill_m, measure_braking_m};

use crane_testkit::closed_loop::drive;

/// The tables by name, in the order they print.
const TABLES: [(&str, fn()); 4] = [
    ("coast", print_braking_coast_over_speed_and_ramp),
    ("scatter", print_braking_coast_scatter_near_the_ramp_limit),
    (
        "off-ramp",
        print_braking_off_a_ramp_against_from_steady_speed,
    ),
    ("single", print_single_brakes_at_the_ramp_limit),
];

fn main() -> std::process::ExitCode {
    let names: Vec<String> = std::env::args().skip(1).collect();
    if let Some(bad) = names.iter().find(|n| TABLES.iter().all(|(t, _)| t != n)) {
        let known: Vec<&str> = TABLES.iter().map(|(t, _)| *t).collect();
        eprintln!("unknown table {bad:?}: one of {}", known.join(", "));
        return std::process::ExitCode::FAILURE;
    }
    for (name, print) in TABLES {
        if names.is_empty() || names.iter().any(|n| n == name) {
            print();
        }
    }
    std::process::ExitCode::SUCCESS
}

fn print_braking_coast_over_speed_and_ramp() {
    let rates = [0.006, 0.015, 0.035, 0.07, 0.14, 0.25, 0.5];
    for (dead, lag, slip) in [
        (0.10, 0.0, 0.0),
        (0.10, 0.1, 0.0),
        (0.175, 0.05, 0.015),
        (0.25, 0.1, 0.03),
        (0.25, 0.0, 0.03),
    ] {
        let pp = drive(dead, lag, slip, 7);
        eprintln!(
            "dead {dead} lag {lag} slip {slip}: coast d - k v²/2a, mm (v rows, a cols {rates:?})"
        );
        for v in [0.04, 0.07, 0.1, 0.15] {
            let k = 1.0 - slip;
            let row: Vec<String> = rates
                .iter()
                .map(|&a| {
                    let d = measure_braking_m(&pp, v, a, 2.0).unwrap();
                    format!("{:6.2}", 1e3 * (d - k * v * v / (2.0 * a)))
                })
                .collect();
            eprintln!(
                "  v {v:.2}: {}   [k·v·(τ+lag) = {:.2}]",
                row.join(" "),
                1e3 * k * v * (dead + lag)
            );
        }
    }
}

fn print_braking_coast_scatter_near_the_ramp_limit() {
    let rates = [0.02, 0.035, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5];
    for (dead, lag, slip) in [(0.10, 0.0, 0.0), (0.175, 0.05, 0.015), (0.25, 0.1, 0.03)] {
        let k = 1.0 - slip;
        eprintln!("dead {dead} lag {lag} slip {slip}: coast − k·v·(τ+lag) mean±sd mm over 8 seeds, a {rates:?}");
        for v in [0.06, 0.1] {
            let row: Vec<String> = rates
                .iter()
                .map(|&a| {
                    let c: Vec<f64> = (0..8)
                        .map(|s| {
                            let pp = drive(dead, lag, slip, 100 + s);
                            let d = measure_braking_m(&pp, v, a, 2.0).unwrap();
                            1e3 * (d - k * v * v / (2.0 * a) - k * v * (dead + lag))
                        })
                        .collect();
                    let m = c.iter().sum::<f64>() / 8.0;
                    let sd = (c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 7.0).sqrt();
                    format!("{m:5.2}±{sd:4.2}")
                })
                .collect();
            eprintln!("  v {v:.2}: {}", row.join(" "));
        }
    }
}

/// Braking right at the end of an up-ramp at the same rate (the short profile: no
/// steady speed before the brake), mean over 8 seeds, from the brake command's laser
/// reading to standstill, m.
fn brake_off_a_ramp_m(pp: &crane_sim::plant::PlantParams, v: f64, a: f64) -> f64 {
    let mut sum = 0.0;
    for s in 0..8 {
        let mut plant = crane_sim::plant::Plant::new(crane_sim::plant::PlantParams {
            seed: 500 + s,
            rope_length_m: 2.0,
            ..pp.clone()
        })
        .unwrap();
        let dt = 0.01;
        let n_up = (v / a / dt).round() as u32;
        for k in 0..n_up {
            plant.step(dt, a * f64::from(k) * dt);
        }
        sum += brake_to_standstill_m(&mut plant, v, a);
    }
    sum / 8.0
}

fn print_braking_off_a_ramp_against_from_steady_speed() {
    for (dead, lag, slip) in [
        (0.10, 0.0, 0.0),
        (0.10, 0.1, 0.0),
        (0.25, 0.0, 0.03),
        (0.25, 0.1, 0.0),
    ] {
        let pp = drive(dead, lag, slip, 7);
        let k = 1.0 - slip;
        for (v, a) in [(0.1, 0.035), (0.07, 0.025), (0.1, 0.1)] {
            let steady = measure_braking_m(&pp, v, a, 2.0).unwrap();
            let ramp = brake_off_a_ramp_m(&pp, v, a);
            let tau = dead + lag + 0.005;
            eprintln!(
                "dead {dead} lag {lag} slip {slip} v {v} a {a}: steady − off-ramp {:.2} mm; k·a·τ²/2 {:.2} mm, + k·a·lag²/2 {:.2} mm",
                1e3 * (steady - ramp),
                1e3 * k * a * tau * tau / 2.0,
                1e3 * k * a * (tau * tau + lag * lag) / 2.0
            );
        }
    }
}

fn print_single_brakes_at_the_ramp_limit() {
    for (dead, lag) in [(0.25, 0.0), (0.1, 0.0), (0.25, 0.1)] {
        for a in [0.3, 0.44, 0.47, 0.4985] {
            let c: Vec<f64> = (0..40)
                .map(|s| {
                    let pp = crane_sim::plant::PlantParams {
                        dead_time_s: dead,
                        lag_time_constant_s: lag,
                        load_slip_fraction: 0.0,
                        seed: 1000 + s,
                        ..Default::default()
                    };
                    // One brake: the commissioning mean over 5 runs is of 5 seeds; use it /5-free by
                    // measuring with COMMISSIONING_RUNS seeds derived from this one.
                    1e3 * (measure_braking_m(&pp, 0.1, a, 1.0).unwrap()
                        - 0.01 / (2.0 * a)
                        - 0.1 * dead)
                })
                .collect();
            let m = c.iter().sum::<f64>() / c.len() as f64;
            let sd = (c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (c.len() - 1) as f64).sqrt();
            let max = c.iter().cloned().fold(f64::MIN, f64::max);
            eprintln!("dead {dead} lag {lag} a {a}: excess coast (5-brake means) {m:.2} ± {sd:.2} mm, max {max:.2}; single-brake sd ≈ {:.2}", sd * 5f64.sqrt());
        }
    }
}
