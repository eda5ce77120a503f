//! Hoisting while travelling (issue 11): the rope changes length during a positioning
//! move; the plant has the `2 l' θ'` pendulum, the planner sees the live rope length.
//! Commissioned as on a crane (braking table and delay measured at 4 m).

use crane_core::planner::{
    BrakingTable, MotionProfile, Planner, PlannerParams, PlannerSettings, Stage,
};
use crane_sim::plant::commissioning::{measure_braking_table, measure_dead_time};
use crane_sim::plant::{Plant, PlantParams};
use crane_sim::runner::{run_move, Hoist, HoistStart, RunOptions, RunResult};

const TABLE_ROPE_M: f64 = 4.0;
const TABLE_SPEEDS: [f64; 4] = [0.08, 0.10, 0.12, 0.15];

fn commission(pp: &PlantParams) -> PlannerParams {
    let table = measure_braking_table(pp, &TABLE_SPEEDS, TABLE_ROPE_M, 1.0).unwrap();
    let settings = PlannerSettings::paper_defaults()
        .with_dead_time_s(measure_dead_time(pp).unwrap())
        .with_braking_table_rope_length_m(TABLE_ROPE_M);
    PlannerParams::new(settings, BrakingTable::new(table).unwrap()).unwrap()
}

fn hoisting_move(
    pp: &PlantParams,
    from: f64,
    to: f64,
    rope: f64,
    hoist: Hoist,
    seed: u64,
) -> RunResult {
    let mut planner = Planner::new(commission(pp));
    let mut plant = Plant::new(PlantParams {
        initial_position_m: from,
        rope_length_m: rope,
        seed,
        ..pp.clone()
    })
    .unwrap();
    let opts = RunOptions {
        cycle_jitter_s: 0.001,
        jitter_seed: seed,
        hoist: Some(hoist),
        ..RunOptions::default()
    };
    let r = run_move(&mut planner, &mut plant, to, rope, &opts).unwrap();
    eprintln!(
        "{from}->{to} rope {rope}->{} at {} m/s from {:?}: err {:+.4} m residual {:.3}° max {:.2}° t {:.1} s (rope now {:.2})",
        hoist.to_m,
        hoist.speed_mps,
        hoist.start,
        r.final_error_m,
        r.residual_sway_deg,
        r.max_sway_deg,
        r.move_time_s,
        plant.rope_length_m()
    );
    r
}

/// Arrived, within 5 mm and with at most 0.5° of residual sway.
#[track_caller]
fn assert_lands(r: &RunResult) {
    assert!(r.arrived);
    assert!(r.final_error_m.abs() <= 0.005, "{}", r.final_error_m);
    assert!(r.residual_sway_deg <= 0.5, "{}", r.residual_sway_deg);
}

/// Issue 11's figure: today (fixed-rope plan) 0.2 mm but 1.9° residual on this plant.
#[test]
fn positioning_8m_while_paying_out_from_the_end_of_acceleration() {
    let pp = PlantParams::default();
    let hoist = Hoist {
        start: HoistStart::OnStage(Stage::Cruise),
        to_m: 5.5,
        speed_mps: 0.3,
    };
    for seed in [1, 2, 3] {
        let r = hoisting_move(&pp, 0.0, 8.0, 4.0, hoist, seed);
        assert_lands(&r);
    }
}

/// The hoist starts with stage 3 (the 2→3 switch assumed a fixed rope): paying out
/// and hauling in at up to 0.5 m/s; stage 3 closes on the laser through the creep speed.
#[test]
fn positioning_8m_while_hoisting_through_the_deceleration() {
    let pp = PlantParams::default();
    for (to_m, speed) in [
        (5.5, 0.3),
        (5.5, 0.1),
        (4.5, 0.1),
        (2.5, 0.3),
        (3.0, 0.1),
        (6.0, 0.5),
    ] {
        let hoist = Hoist {
            start: HoistStart::OnStage(Stage::Decelerate),
            to_m,
            speed_mps: speed,
        };
        let r = hoisting_move(&pp, 0.0, 8.0, 4.0, hoist, 4);
        assert_lands(&r);
    }
}

/// The `direct` profile: the shaper follows the rope in cruise and the profile clock
/// runs in the pendulum's phase before the deceleration; through the deceleration the
/// laser comes first (docs/PLC.md).
#[test]
fn direct_profile_while_hoisting() {
    let pp = PlantParams::default();
    for (start, max_err, max_sway) in [
        (HoistStart::OnStage(Stage::Cruise), 0.008, 0.5),
        (HoistStart::OnStage(Stage::Decelerate), 0.008, 1.0),
    ] {
        for seed in [1, 2, 3] {
            let hoist = Hoist {
                start,
                to_m: 5.5,
                speed_mps: 0.3,
            };
            let mut planner =
                Planner::new(commission(&pp).with_profile(MotionProfile::Direct).unwrap());
            let mut plant = Plant::new(PlantParams { seed, ..pp.clone() }).unwrap();
            let opts = RunOptions {
                cycle_jitter_s: 0.001,
                jitter_seed: seed,
                hoist: Some(hoist),
                ..RunOptions::default()
            };
            let r = run_move(&mut planner, &mut plant, 8.0, 4.0, &opts).unwrap();
            eprintln!(
                "direct, hoist 4→5.5 m at 0.3 m/s from {start:?}: err {:+.4} m residual {:.3}°",
                r.final_error_m, r.residual_sway_deg
            );
            assert!(r.arrived);
            assert!(r.final_error_m.abs() <= max_err, "{}", r.final_error_m);
            assert!(r.residual_sway_deg <= max_sway, "{}", r.residual_sway_deg);
        }
    }
}
