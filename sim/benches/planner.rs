//! Benchmarks: ns per planner step (stage 1 with the delay fit, the step that ends
//! stage 1 and solves that fit, without and with PLC stalls in the ramp, cruise,
//! creep, arrived with the standstill watch of the braking measurement), ns per 10 ms
//! plant step, and the
//! closed-loop 8 m move of the paper (simulated seconds per wall second = simulated
//! move time / time per iteration; the simulated time is printed once).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};

use crane_core::planner::{
    MotionProfile, MoveRequest, Planner, PlannerParams, SpeedController, Stage,
};
use crane_sim::compare::commissioned_planner_params;
use crane_sim::plant::{Plant, PlantParams};
use crane_sim::runner::{run_move, RunOptions, RunResult};

const CYCLE_S: f64 = 0.01;

/// Start the benches' move: from the plant's laser position to 8 m.
fn start_8m(planner: &mut Planner, plant: &Plant, rope_m: f64) {
    start_to(planner, plant, rope_m, 8.0);
}

/// Start a move from the plant's laser position to `target_m`.
fn start_to(planner: &mut Planner, plant: &Plant, rope_m: f64, target_m: f64) {
    planner
        .start_move(MoveRequest {
            now_s: plant.time_s(),
            position_m: plant.laser_position_m(),
            target_m,
            rope_length_m: rope_m,
        })
        .expect("start");
}

/// Drive planner + plant in closed loop from standstill towards 8 m until the planner
/// reaches `stage`; returns both and the time.
/// `Accelerate` is taken 3 s into stage 1 (inside the delay fit's window), `Arrived`
/// right after the reference reached 0 (the standstill watch of the braking
/// measurement running).
fn until_stage(planner: &mut Planner, plant: &mut Plant, stage: Stage) -> f64 {
    let from_s = if stage == Stage::Accelerate { 3.0 } else { 0.0 };
    until_stage_of(planner, plant, stage, 8.0, from_s)
}

/// [`until_stage`] for a move to `target_m`, in `stage` no earlier than `from_s`.
fn until_stage_of(
    planner: &mut Planner,
    plant: &mut Plant,
    stage: Stage,
    target_m: f64,
    from_s: f64,
) -> f64 {
    let rope = 4.0;
    start_to(planner, plant, rope, target_m);
    let reached = |p: &Planner, t: f64| p.stage() == stage && t >= from_s;
    while !reached(planner, plant.time_s()) && plant.time_s() < 60.0 {
        let out = planner.step(plant.time_s(), plant.laser_position_m(), rope);
        plant.step(CYCLE_S, out.speed_ref_mps);
    }
    assert_eq!(planner.stage(), stage);
    if stage == Stage::Arrived && planner.learning_enabled() {
        assert!(planner.learning_watch_pending());
    }
    plant.time_s()
}

/// ns per planner step at `stage` (reached in closed loop from standstill).
fn bench_step(c: &mut Criterion, name: &str, params: &PlannerParams, stage: Stage, learning: bool) {
    let mut planner = Planner::new(params.clone());
    planner.set_learning_enabled(learning);
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    let t = until_stage(&mut planner, &mut plant, stage);
    bench_from(c, name, planner, &plant, t);
}

/// ns per planner step of `planner` at `t`, the plant as it is then.
fn bench_from(c: &mut Criterion, name: &str, planner: Planner, plant: &Plant, t: f64) {
    let x = plant.laser_position_m();
    let v = plant.trolley_speed_mps();
    c.bench_function(name, |b| {
        b.iter_batched_ref(
            || planner.clone(),
            |p| {
                black_box(p.step(
                    black_box(t + CYCLE_S),
                    black_box(x + v * CYCLE_S),
                    black_box(4.0),
                ))
            },
            BatchSize::SmallInput,
        )
    });
}

/// The laser value a controller reads from a PLC whose cycle stalls for
/// [`STALL_S`] at each of `stalls_s` (s after the move start), as `PlcLink.stall`
/// makes it: frozen during the stall, then one cycle older for the rest of the ramp
/// (the PLC resumes at a new phase: timed by the reading cycle, the value's age steps).
struct StallingLaser {
    stalls_s: &'static [f64],
    /// The plant's laser values of the last cycles, newest last.
    history: Vec<f64>,
    held: f64,
}

/// How long each stall of [`StallingLaser`] lasts, s.
const STALL_S: f64 = 0.03;

impl StallingLaser {
    fn read(&mut self, since_start_s: f64, plant_x: f64) -> f64 {
        self.history.push(plant_x);
        let stalled = self
            .stalls_s
            .iter()
            .any(|&at| (at..at + STALL_S).contains(&since_start_s));
        if !stalled {
            let past = self
                .stalls_s
                .iter()
                .filter(|&&at| since_start_s >= at)
                .count();
            let i = self.history.len().saturating_sub(1 + past);
            self.held = self.history[i];
        }
        self.held
    }
}

/// ns for the one step that ends stage 1 (the 1→2 switch, where the stage-1 delay fit
/// runs; until session 6 with an age-step search, gone with the arrival stamps): the
/// planner as it stood one cycle before, stepped across the ramp's end. With
/// `stalls_s`, the laser comes through a PLC that stalls inside the ramp
/// ([`StallingLaser`]): one stall was one age step, the search's usual hard case, and
/// two its longest path; the cases are kept to show the fit's cost does not depend on it.
fn bench_ramp_end(c: &mut Criterion, params: &PlannerParams, name: &str, stalls_s: &'static [f64]) {
    let rope = 4.0;
    let mut planner = Planner::new(params.clone());
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    start_8m(&mut planner, &plant, rope);
    let t0 = plant.time_s();
    let mut laser = StallingLaser {
        stalls_s,
        history: Vec::new(),
        held: plant.laser_position_m(),
    };
    let before = loop {
        let t = plant.time_s();
        let x = laser.read(t - t0, plant.laser_position_m());
        let was = planner.clone();
        let out = planner.step(t, x, rope);
        if planner.stage() != Stage::Accelerate {
            break (was, t, x);
        }
        assert!(t < 60.0, "stage 1 never ended");
        plant.step(CYCLE_S, out.speed_ref_mps);
    };
    let (planner, t, x) = before;
    c.bench_function(name, |b| {
        b.iter_batched_ref(
            || planner.clone(),
            |p| black_box(p.step(black_box(t), black_box(x), black_box(rope))),
            BatchSize::SmallInput,
        )
    });
}

/// The paper's 8 m move at l = 4 m in closed loop (no settle time).
fn move_8m(params: &PlannerParams) -> RunResult {
    let mut planner = Planner::new(params.clone());
    let mut plant = Plant::new(PlantParams::default()).expect("plant");
    let opts = RunOptions {
        settle_s: 0.0,
        ..RunOptions::default()
    };
    run_move(&mut planner, &mut plant, 8.0, 4.0, &opts).expect("run")
}

fn benches(c: &mut Criterion) {
    let nominal = PlantParams::default();
    let (params, _) = commissioned_planner_params(&nominal, 4.0, 1.0, 0.1).expect("commission");
    // The direct profile: cruise (the decelerate-now prediction every cycle) and
    // decelerate (the warp fit every cycle).
    let direct = params
        .clone()
        .with_profile(MotionProfile::Direct)
        .expect("direct params");

    for (name, p, stage, learning) in [
        (
            "planner_step_accelerate_fitting",
            &params,
            Stage::Accelerate,
            true,
        ),
        (
            "planner_step_accelerate_learning_off",
            &params,
            Stage::Accelerate,
            false,
        ),
        ("planner_step_cruise", &params, Stage::Cruise, true),
        (
            "planner_step_cruise_learning_off",
            &params,
            Stage::Cruise,
            false,
        ),
        ("planner_step_creep", &params, Stage::Creep, true),
        (
            "planner_step_arrived_watching",
            &params,
            Stage::Arrived,
            true,
        ),
        ("planner_step_direct_cruise", &direct, Stage::Cruise, true),
        (
            "planner_step_direct_decelerate",
            &direct,
            Stage::Decelerate,
            true,
        ),
    ] {
        bench_step(c, name, p, stage, learning);
    }
    // A 0.5 m direct move 1.8 s in: its second pulse is being trimmed (the short
    // travel fit and one more stop prediction every cycle).
    let mut planner = Planner::new(direct.clone());
    let mut plant = Plant::new(nominal.clone()).expect("plant");
    let target_m = plant.laser_position_m() + 0.5;
    let t = until_stage_of(&mut planner, &mut plant, Stage::Decelerate, target_m, 1.8);
    bench_from(c, "planner_step_direct_short_trim", planner, &plant, t);

    for (name, stalls_s) in [
        ("planner_step_stage_1_end", &[][..]),
        ("planner_step_stage_1_end_one_stall", &[2.6][..]),
        ("planner_step_stage_1_end_two_stalls", &[2.0, 3.1][..]),
    ] {
        bench_ramp_end(c, &params, name, stalls_s);
    }

    let mut plant = Plant::new(nominal.clone()).expect("plant");
    for _ in 0..500 {
        plant.step(CYCLE_S, 0.5);
    }
    c.bench_function("plant_step_10ms_cruise", |b| {
        b.iter_batched(
            || plant.clone(),
            |mut p| {
                p.step(black_box(CYCLE_S), black_box(0.5));
                black_box(p.true_position_m())
            },
            BatchSize::SmallInput,
        )
    });

    let r = move_8m(&params);
    eprintln!(
        "closed_loop_8m: simulated move time {:.2} s, error {:.4} m",
        r.move_time_s, r.final_error_m
    );
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    g.bench_function("move_8m_paper", |b| b.iter(|| black_box(move_8m(&params))));
    g.bench_function("move_8m_direct", |b| b.iter(|| black_box(move_8m(&direct))));
    g.finish();
}

criterion_group!(planner_benches, benches);
criterion_main!(planner_benches);
