//! The daemon's guided commissioning sequence (`crane_core::commission`) driven
//! in-process against the full simulated plant through a modelled PLC exchange,
//! for plants the embedded default does not fit: what it measures must match what
//! crane-sim's in-process commissioning measures on the same plant, as the daemon
//! sees it (`through_plc_link`), within 10 %.
//!
//! The link: the daemon cycles every 10 ms; the PLC exchanges every 10 ms, 3 ms
//! after the daemon's cycle: it writes the laser value it has (stamped with the
//! exchange's time, as the server stamps a write's arrival) and takes the daemon's
//! last reference for the drive until the next exchange.

use crane_core::commission::{CommissionParams, Commissioner, Sample, StepEvent};
use crane_sim::plant::commissioning::{measure_braking_table, measure_dead_time, through_plc_link};
use crane_sim::plant::{Plant, PlantParams};

const CYCLE_S: f64 = 0.01;
const PHASE_S: f64 = 0.003;
const SUBSTEP_S: f64 = 0.001;

fn params() -> CommissionParams {
    CommissionParams {
        v_min_mps: 0.1,
        v_max_mps: 1.0,
        config_dead_time_s: 0.15,
        limits_m: (0.0, 30.0),
        delay_runs: 4,
        brake_speeds_mps: vec![0.08, 0.1, 0.12, 0.15],
    }
}

/// Run the whole sequence on `plant`; the report and the largest sway, degrees.
fn commission(plant_params: &PlantParams) -> (crane_core::commission::Report, f64) {
    let mut plant = Plant::new(PlantParams {
        initial_position_m: 10.0,
        ..plant_params.clone()
    })
    .expect("plant");
    let rope = plant_params.rope_length_m;
    let mut c = Commissioner::start("trolley", params(), 0.0, 10.0, rope).expect("room");
    let mut ref_drive = 0.0;
    let (mut laser_m, mut stamp_s) = (plant.laser_position_m(), -PHASE_S);
    let mut report = None;
    let mut k = 0u64;
    let mut max_sway_rad = 0.0f64;
    while c.is_moving() && k < 30_000 {
        let now = k as f64 * CYCLE_S;
        let step = c.step(&Sample {
            now_s: now,
            position_m: laser_m,
            stamp_s,
            rope_length_m: rope,
            rope_ok: true,
        });
        let ref_daemon = step.speed_ref_mps;
        match step.event {
            Some(StepEvent::Finished(r)) => report = Some(r),
            Some(StepEvent::Failed(f)) => panic!("failed: {f:?}"),
            None => {}
        }
        // Plant up to the PLC's exchange, the exchange, then up to the next cycle.
        let n_before = (PHASE_S / SUBSTEP_S).round() as usize;
        let n_all = (CYCLE_S / SUBSTEP_S).round() as usize;
        for i in 0..n_all {
            if i == n_before {
                laser_m = plant.laser_position_m();
                stamp_s = now + PHASE_S;
                ref_drive = ref_daemon;
            }
            plant.step(SUBSTEP_S, ref_drive);
            max_sway_rad = max_sway_rad.max(plant.sway_rad().abs());
        }
        k += 1;
    }
    (*report.expect("finished"), max_sway_rad.to_degrees())
}

fn check(plant: PlantParams) {
    let (got, max_sway_deg) = commission(&plant);
    let table = measure_braking_table(&plant, &[0.08, 0.1, 0.12, 0.15], plant.rope_length_m, 1.0)
        .expect("table");
    let (table, dead) = through_plc_link(
        &table,
        measure_dead_time(&plant).expect("dead time"),
        CYCLE_S,
    );
    eprintln!(
        "plant dead {} lag {}: max sway {max_sway_deg:.2}°; guided {:.4} s {:?}; in-process {:.4} s {:?}",
        plant.dead_time_s,
        plant.lag_time_constant_s,
        got.dead_time_s,
        got.table(),
        dead,
        table
    );
    // Sway-free ramps: measured 1.2–2.3° left on these plants (19° with unaligned a0 ramps).
    assert!(
        max_sway_deg < 3.0,
        "the runs swung the load {max_sway_deg}°"
    );
    assert!(
        (got.dead_time_s - dead).abs() <= 0.1 * dead,
        "dead time {} vs {dead}",
        got.dead_time_s
    );
    for ((v, d), (tv, td)) in got.table().into_iter().zip(table) {
        assert!((v - tv).abs() < 1e-9);
        assert!((d - td).abs() <= 0.1 * td, "d_b({v}) = {d} vs {td}");
    }
}

#[test]
fn guided_commissioning_matches_the_default_plant() {
    check(PlantParams::default());
}

#[test]
fn guided_commissioning_matches_a_slow_drive_with_little_lag() {
    check(PlantParams {
        dead_time_s: 0.25,
        lag_time_constant_s: 0.05,
        ..PlantParams::default()
    });
}

#[test]
fn guided_commissioning_matches_a_fast_drive_at_a_long_rope() {
    check(PlantParams {
        dead_time_s: 0.08,
        lag_time_constant_s: 0.08,
        rope_length_m: 8.0,
        ..PlantParams::default()
    });
}
