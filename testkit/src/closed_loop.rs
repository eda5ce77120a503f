//! Test harness for the closed-loop tests (pure, simulated time): a crane's
//! drive, a planner commissioned on it as on site (braking table and drive
//! delay measured by the commissioning helpers at the table rope length), and
//! moves run through the one closed-loop runner, `crane_sim::runner`. For the
//! closed-loop tests and table printers, which need neither the daemon nor
//! Modbus.

use crane_core::planner::{
    BrakingTable, MotionProfile, Planner, PlannerParams, PlannerSettings, SpeedController,
};
use crane_sim::plant::commissioning::{measure_braking_table, measure_dead_time};
use crane_sim::plant::{Plant, PlantParams};
use crane_sim::runner::{run_move, RunOptions, RunResult};

/// Rope length the braking table is measured at, m.
pub const TABLE_ROPE_M: f64 = 4.0;
/// Creep speeds of the braking table, m/s.
pub const TABLE_SPEEDS: [f64; 4] = [0.08, 0.10, 0.12, 0.15];

/// The default plant with this drive: dead time, lag, load slip and seed.
pub fn drive(dead_s: f64, lag_s: f64, slip: f64, seed: u64) -> PlantParams {
    PlantParams {
        dead_time_s: dead_s,
        lag_time_constant_s: lag_s,
        load_slip_fraction: slip,
        seed,
        ..PlantParams::default()
    }
}

/// Planner parameters with the braking table measured on `pp` and the given
/// dead time (v_max 1 m/s, v_min 0.1 m/s).
pub fn table_params(pp: &PlantParams, dead_time_s: f64, profile: MotionProfile) -> PlannerParams {
    let table = measure_braking_table(pp, &TABLE_SPEEDS, TABLE_ROPE_M, 1.0).unwrap();
    let settings = PlannerSettings::paper_defaults()
        .with_dead_time_s(dead_time_s)
        .with_braking_table_rope_length_m(TABLE_ROPE_M)
        .with_profile(profile);
    PlannerParams::new(settings, BrakingTable::new(table).unwrap()).unwrap()
}

/// A planner on `pp`'s crane configured with the table measured on it at 4 m but
/// `dead_time_s = configured_delay_s` (paper profile, learning on or off).
pub fn planner_with_table(pp: &PlantParams, configured_delay_s: f64, learning: bool) -> Planner {
    let mut p = Planner::new(table_params(pp, configured_delay_s, MotionProfile::Paper));
    p.set_learning_enabled(learning);
    p
}

/// Commission the planner on the plant: measured table and equivalent delay
/// (returned too).
pub fn commission(pp: &PlantParams, profile: MotionProfile) -> (PlannerParams, f64) {
    let delay_s = measure_dead_time(pp).unwrap();
    (table_params(pp, delay_s, profile), delay_s)
}

/// The plant `pp` with the load at `from` on a rope of `rope` m, seeded.
pub fn plant_at(pp: &PlantParams, from: f64, rope: f64, seed: u64) -> Plant {
    Plant::new(PlantParams {
        initial_position_m: from,
        rope_length_m: rope,
        seed,
        ..pp.clone()
    })
    .unwrap()
}

/// 10 ms control cycles with ±1 ms of jitter, seeded.
pub fn jittered(seed: u64) -> RunOptions {
    RunOptions {
        cycle_jitter_s: 0.001,
        jitter_seed: seed,
        ..RunOptions::default()
    }
}

/// One move `from` → `to` at `rope` on a fresh plant `pp` (seeded), run by
/// any controller with `opts`.
pub fn run_with(
    c: &mut dyn SpeedController,
    pp: &PlantParams,
    (from, to): (f64, f64),
    rope: f64,
    seed: u64,
    opts: &RunOptions,
) -> RunResult {
    let mut plant = plant_at(pp, from, rope, seed);
    run_move(c, &mut plant, to, rope, opts).unwrap()
}

/// One jittered move by the planner, logged with its figures.
pub fn one_move(
    planner: &mut Planner,
    pp: &PlantParams,
    from: f64,
    to: f64,
    rope: f64,
    seed: u64,
) -> RunResult {
    let r = run_with(planner, pp, (from, to), rope, seed, &jittered(seed));
    eprintln!(
        "l {rope:>4} {from:>5}->{to:>5}: err {:+.4} m residual {:.3}° max {:.2}° t {:.2} s k {:.4}",
        r.final_error_m,
        r.residual_sway_deg,
        r.max_sway_deg,
        r.move_time_s,
        planner.speed_ratio()
    );
    r
}
