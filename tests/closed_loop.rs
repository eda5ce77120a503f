//! The online planner against the non-ideal plant (delay, lag, slip, noise, chatter,
//! brake slide), configured as on a crane: braking table and drive delay measured by
//! the commissioning helpers at the table rope length.

use crane_planner::planner::{BrakingTable, MotionProfile, Planner, PlannerParams};
use crane_planner::plant::commissioning::{measure_braking_table, measure_dead_time};
use crane_planner::plant::{Plant, PlantParams};
use crane_planner::runner::{run_move, RunOptions, RunResult};

const TABLE_ROPE_M: f64 = 4.0;
const TABLE_SPEEDS: [f64; 4] = [0.08, 0.10, 0.12, 0.15];

/// Drive variants spanning the brief: (dead time s, lag s, slip fraction, seed).
const DRIVES: [(f64, f64, f64, u64); 3] = [
    (0.10, 0.08, 0.01, 11),
    (0.15, 0.12, 0.02, 22),
    (0.20, 0.15, 0.03, 33),
];

fn plant_params(dead_s: f64, lag_s: f64, slip: f64, seed: u64, chatter: bool) -> PlantParams {
    PlantParams {
        dead_time_s: dead_s,
        lag_time_constant_s: lag_s,
        load_slip_fraction: slip,
        seed,
        chatter_amplitude_mps: if chatter {
            PlantParams::default().chatter_amplitude_mps
        } else {
            0.0
        },
        ..PlantParams::default()
    }
}

/// Commission the planner on the plant: measured table and equivalent delay.
fn commission(pp: &PlantParams) -> (PlannerParams, f64) {
    let table = measure_braking_table(pp, &TABLE_SPEEDS, TABLE_ROPE_M, 1.0).unwrap();
    let delay_s = measure_dead_time(pp).unwrap();
    let params = PlannerParams {
        v_max_mps: 1.0,
        v_min_mps: 0.1,
        dead_time_s: delay_s,
        braking_table: BrakingTable::new(table).unwrap(),
        braking_table_rope_length_m: TABLE_ROPE_M,
        profile: MotionProfile::Paper,
        a_max_mps2: None,
    };
    (params, delay_s)
}

/// The plant `pp` with the load at `from` on a rope of `rope` m, seeded.
fn plant_at(pp: &PlantParams, from: f64, rope: f64, seed: u64) -> Plant {
    Plant::new(PlantParams {
        initial_position_m: from,
        rope_length_m: rope,
        seed,
        ..pp.clone()
    })
    .unwrap()
}

fn one_move(
    planner: &mut Planner,
    pp: &PlantParams,
    from: f64,
    to: f64,
    rope: f64,
    seed: u64,
) -> RunResult {
    let mut plant = plant_at(pp, from, rope, seed);
    let opts = RunOptions {
        cycle_jitter_s: 0.001,
        jitter_seed: seed,
        ..RunOptions::default()
    };
    let r = run_move(planner, &mut plant, to, rope, &opts).unwrap();
    eprintln!(
        "l {rope:>4} {from:>5}->{to:>5}: err {:+.4} m residual {:.3}° max {:.2}° t {:.1} s k {:.4}",
        r.final_error_m,
        r.residual_sway_deg,
        r.max_sway_deg,
        r.move_time_s,
        planner.speed_ratio()
    );
    r
}

const MOVES: [(f64, f64); 10] = [
    (0.0, 0.5),
    (3.0, 2.5),
    (1.0, 3.0),
    (8.0, 6.0),
    (0.0, 8.0),
    (10.0, 2.0),
    (0.0, 20.0),
    (25.0, 5.0),
    (0.0, 40.0),
    (40.0, 0.0),
];

/// Runs the grid; returns the worst |error| and residual sway.
fn grid(chatter: bool, max_error_m: f64) -> (f64, f64) {
    let (mut worst_err, mut worst_sway) = (0.0f64, 0.0f64);
    for (i, &(dead, lag, slip, seed)) in DRIVES.iter().enumerate() {
        let pp = plant_params(dead, lag, slip, seed, chatter);
        let (params, delay) = commission(&pp);
        eprintln!(
            "drive {i}: τ {dead} lag {lag} slip {slip} → measured delay {delay:.4} s, table {:?}",
            params.braking_table.points()
        );
        // One planner per drive, as on the crane (it keeps its slip estimate between
        // moves). Every drive sees every rope length; the moves rotate over the grid.
        let mut planner = Planner::new(params.clone());
        for (j, rope) in [2.0, 4.0, 7.0, 10.0].into_iter().enumerate() {
            for (m, &(from, to)) in MOVES.iter().enumerate() {
                if (m + i + j) % 3 != 0 && !(i == 1 && j == 1) {
                    continue;
                }
                let r = one_move(&mut planner, &pp, from, to, rope, seed + m as u64);
                let case = format!("drive {i} rope {rope} {from}->{to}");
                assert!(r.arrived, "not arrived: {case}");
                worst_err = worst_err.max(r.final_error_m.abs());
                worst_sway = worst_sway.max(r.residual_sway_deg);
                let e = r.final_error_m;
                assert!(e.abs() <= max_error_m, "{case}: error {e}");
                let sway = r.residual_sway_deg;
                assert!(sway <= 0.5, "{case}: sway {sway}°");
            }
        }
    }
    eprintln!("worst: error {worst_err:.4} m, residual sway {worst_sway:.3}°");
    (worst_err, worst_sway)
}

/// The brief's figures on the plant with everything but the low-speed chatter.
#[test]
fn stops_within_5mm_and_half_a_degree_across_ropes_and_moves() {
    grid(false, 0.005);
}

/// With the plant's default chatter (stick-slip of 0.02 m/s at 2.5 Hz while the
/// delayed reference is inside (0, 0.08) m/s) the brake ramp crosses the band
/// after the last laser-based switch; the stop still holds 5 mm (measured worst
/// 3.9 mm, 0.26°).
#[test]
fn chattering_plant_still_stops_within_5mm() {
    grid(true, 0.005);
}

#[test]
fn dead_time_20_percent_off_stays_within_8mm() {
    let pp = plant_params(0.15, 0.12, 0.02, 44, true);
    let (params, delay) = commission(&pp);
    let (mut worst, mut worst_sway) = (0.0f64, 0.0f64);
    for factor in [0.8, 1.2] {
        let mut planner = Planner::new(PlannerParams {
            dead_time_s: delay * factor,
            ..params.clone()
        });
        let moves = [(0.0, 8.0), (25.0, 5.0), (3.0, 2.5), (1.0, 3.0)];
        for (m, &(from, to)) in moves.iter().enumerate() {
            for rope in [2.0, 10.0] {
                let r = one_move(&mut planner, &pp, from, to, rope, 100 + m as u64);
                assert!(r.arrived);
                worst = worst.max(r.final_error_m.abs());
                worst_sway = worst_sway.max(r.residual_sway_deg);
                let e = r.final_error_m;
                assert!(e.abs() <= 0.008, "×{factor} rope {rope} {from}->{to}: {e}");
            }
        }
    }
    eprintln!("dead time ±20 %: worst error {worst:.4} m, residual sway {worst_sway:.3}°");
}

/// Paper Table 2 and the PID comparison on the same plant: the offline planner
/// misses by centimetres, the PID sways, the online planner does neither.
#[test]
fn baselines_on_the_plant() {
    use crane_planner::planner::{OfflinePlanner, PidController, PidGains};
    let pp = plant_params(0.15, 0.12, 0.02, 55, true);
    let (params, _) = commission(&pp);
    let mut online = Planner::new(params);
    for d in [6.0, 8.0] {
        let on = one_move(&mut online, &pp, 0.0, d, 4.0, 7);
        let mut offline = OfflinePlanner::new(1.0);
        let off = one_move_with(&mut offline, &pp, 0.0, d, 4.0, 7);
        eprintln!(
            "{d} m: online {:+.4} m, offline {:+.4} m",
            on.final_error_m, off.final_error_m
        );
        assert!(on.final_error_m.abs() <= 0.010);
        assert!(off.final_error_m.abs() >= 0.05, "{}", off.final_error_m);
    }
    let on = one_move(&mut online, &pp, 0.0, 4.0, 4.0, 8);
    let mut pid = PidController::new(1.0, PidGains::default());
    let p = one_move_with(&mut pid, &pp, 0.0, 4.0, 4.0, 8);
    eprintln!(
        "4 m: online {:.1} s {:.3}°, PID {:.1} s {:.3}° (arrived {})",
        on.move_time_s, on.residual_sway_deg, p.move_time_s, p.residual_sway_deg, p.arrived
    );
    assert!(p.residual_sway_deg > 3.0 * on.residual_sway_deg);
}

fn one_move_with(
    c: &mut dyn crane_planner::planner::SpeedController,
    pp: &PlantParams,
    from: f64,
    to: f64,
    rope: f64,
    seed: u64,
) -> RunResult {
    let mut plant = plant_at(pp, from, rope, seed);
    run_move(c, &mut plant, to, rope, &RunOptions::default()).unwrap()
}

/// The paper's 8 m move at l = 4 m on the plant's ideal variant (nonlinear pendulum,
/// no delay/slip/noise): the profile itself leaves no sway.
#[test]
fn paper_move_on_the_ideal_plant() {
    let pp = PlantParams::ideal(4.0);
    let (params, delay) = commission(&pp);
    let mut planner = Planner::new(params);
    let r = one_move(&mut planner, &pp, 0.0, 8.0, 4.0, 1);
    eprintln!(
        "ideal plant: delay {delay:.4} s, error {:+.5} m, residual {:.4}°",
        r.final_error_m, r.residual_sway_deg
    );
    assert!(r.residual_sway_deg < 0.05, "{}", r.residual_sway_deg);
    assert!(r.final_error_m.abs() < 0.002);
}
