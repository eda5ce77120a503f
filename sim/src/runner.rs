//! Closed-loop runs: a [`SpeedController`] against a simulated [`Plant`], in simulated
//! time (pure: no sockets, no clocks); manual mode's scripted joystick in [`run_manual`].
//!
//! Every control cycle the controller sees what the PLC would give it — the laser
//! position and the rope length — and its speed reference is held on the drive until the
//! next cycle, as a PLC output is.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::plant::{Plant, PlantError};
use crane_core::planner::{LaserSample, MoveRequest, PlanError, SpeedController, Stage};

mod link;
mod manual;
use link::LinkState;
pub use link::{PlcLink, PlcStall};
pub use manual::{run_manual, JoystickScript, ManualRunResult, ManualTraceRow};

/// How a closed-loop run is driven and measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Control cycle, s.
    pub cycle_s: f64,
    /// Each cycle lasts `cycle_s + U(−jitter, +jitter)`, s (0 = exact cycles).
    pub cycle_jitter_s: f64,
    /// Seed of the cycle jitter.
    pub jitter_seed: u64,
    /// Give up when the move has not arrived after this long, s.
    pub timeout_s: f64,
    /// Time after arrival before the residual sway and final error are taken, s.
    pub settle_s: f64,
    /// Keep one [`TraceRow`] per cycle.
    pub record_trace: bool,
    /// Deliver the laser through a PLC link (sampled at the PLC's own cycle and phase,
    /// delivered late) instead of reading it directly; `None` = direct.
    pub plc_link: Option<PlcLink>,
    /// Hoist during the move (the controller sees the live rope length); `None` = fixed rope.
    pub hoist: Option<Hoist>,
}

/// A rope-length change during a run: from `start` on, the plant hoists to `to_m` at
/// `speed_mps` (the `2 l' θ'` pendulum of [`crate::plant::pendulum`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hoist {
    pub start: HoistStart,
    /// Rope length to reach, m (> 0).
    pub to_m: f64,
    /// Rope speed magnitude, m/s (> 0).
    pub speed_mps: f64,
}

/// When a [`Hoist`] starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HoistStart {
    /// This long after the move command, s.
    AfterS(f64),
    /// The first cycle the controller reports this stage (e.g. `Cruise`: the end of
    /// the acceleration).
    OnStage(Stage),
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            cycle_s: 0.01,
            cycle_jitter_s: 0.0,
            jitter_seed: 0,
            timeout_s: 120.0,
            settle_s: 2.0,
            record_trace: false,
            plc_link: None,
            hoist: None,
        }
    }
}

/// One control cycle of a run, taken when the controller was stepped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub t_s: f64,
    pub speed_ref_mps: f64,
    pub speed_mps: f64,
    /// True trolley position, m.
    pub position_m: f64,
    /// Laser reading the controller saw, m.
    pub laser_m: f64,
    pub remaining_m: f64,
    /// True sway angle, degrees.
    pub sway_deg: f64,
    /// The controller's own sway estimate, degrees.
    pub model_sway_deg: f64,
    pub stage: u16,
}

/// What a run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// target − true position after standstill + settle, m (signed).
    pub final_error_m: f64,
    /// sqrt(θ² + (θ'/ω)²) after settle, degrees.
    pub residual_sway_deg: f64,
    /// Largest |θ| over the move and the settle time, degrees.
    pub max_sway_deg: f64,
    /// From the move command to arrival (controller arrived and trolley at standstill), s;
    /// the elapsed time at the end when not arrived.
    pub move_time_s: f64,
    pub arrived: bool,
    /// Controller stage at the end of the run.
    pub final_stage: Stage,
    pub trace: Option<Vec<TraceRow>>,
}

/// Why a run could not be made.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error("the controller refused the move: {0}")]
    Plan(#[from] PlanError),
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("invalid run option `{0}`")]
    BadOption(&'static str),
}

fn validate(opts: &RunOptions) -> Result<(), RunError> {
    if !(opts.cycle_s.is_finite() && opts.cycle_s > 0.0) {
        return Err(RunError::BadOption("cycle_s"));
    }
    if !(opts.cycle_jitter_s.is_finite()
        && opts.cycle_jitter_s >= 0.0
        && opts.cycle_jitter_s < 0.9 * opts.cycle_s)
    {
        return Err(RunError::BadOption("cycle_jitter_s"));
    }
    if !(opts.timeout_s.is_finite() && opts.timeout_s > 0.0) {
        return Err(RunError::BadOption("timeout_s"));
    }
    if !(opts.settle_s.is_finite() && opts.settle_s >= 0.0) {
        return Err(RunError::BadOption("settle_s"));
    }
    if let Some(l) = opts.plc_link {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !(l.period_s.is_finite() && l.period_s > 1e-4) {
            return Err(RunError::BadOption("plc_link.period_s"));
        }
        if !(ok(l.phase_s) && ok(l.latency_s) && ok(l.jitter_s)) {
            return Err(RunError::BadOption("plc_link"));
        }
        if l.stall
            .is_some_and(|st| !(ok(st.at_s) && ok(st.len_s) && ok(st.every_s)))
        {
            return Err(RunError::BadOption("plc_link.stall"));
        }
    }
    if let Some(h) = opts.hoist {
        let start_ok = match h.start {
            HoistStart::AfterS(s) => s.is_finite() && s >= 0.0,
            HoistStart::OnStage(_) => true,
        };
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !(start_ok && pos(h.to_m) && pos(h.speed_mps)) {
            return Err(RunError::BadOption("hoist"));
        }
    }
    Ok(())
}

/// Run one move from the plant's current state to `target_m` at `rope_length_m`.
///
/// Arrival: the controller reports `Arrived` (or `Idle`) and the trolley stands still.
/// The run ends at arrival, at timeout, or when the controller faults; then the plant
/// keeps running under the controller for `settle_s` before the final error and residual
/// sway are measured.
pub fn run_move(
    controller: &mut dyn SpeedController,
    plant: &mut Plant,
    target_m: f64,
    rope_length_m: f64,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    validate(opts)?;
    plant.set_rope_length_m(rope_length_m)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.jitter_seed);
    let t_start = plant.time_s();
    controller.start_move(MoveRequest {
        now_s: t_start,
        position_m: plant.laser_position_m(),
        target_m,
        rope_length_m,
    })?;

    let mut trace = opts.record_trace.then(Vec::new);
    let mut max_sway_rad = plant.sway_rad().abs();
    let mut arrived_at = None;
    let next_cycle = |rng: &mut ChaCha8Rng| {
        if opts.cycle_jitter_s > 0.0 {
            opts.cycle_s + rng.random_range(-opts.cycle_jitter_s..=opts.cycle_jitter_s)
        } else {
            opts.cycle_s
        }
    };
    let mut link = opts
        .plc_link
        .map(|l| LinkState::new(l, t_start, plant.laser_position_m()));
    let mut hoist = opts.hoist;
    let mut last_stage = controller.stage();
    let mut cycle = |plant: &mut Plant,
                     controller: &mut dyn SpeedController,
                     rng: &mut ChaCha8Rng,
                     trace: &mut Option<Vec<TraceRow>>|
     -> Stage {
        let now_s = plant.time_s();
        if let Some(h) = hoist {
            let due = match h.start {
                HoistStart::AfterS(s) => now_s - t_start >= s,
                HoistStart::OnStage(st) => last_stage == st,
            };
            if due {
                // Validated above: cannot fail.
                let _ = plant.hoist_to(h.to_m, h.speed_mps);
                hoist = None;
            }
        }
        // Through a PLC link a value is stamped with when it landed; read directly,
        // with the reading cycle.
        let laser = match link.as_mut() {
            Some(l) => l.seen_at(now_s),
            None => LaserSample::read_at(plant.laser_position_m(), now_s),
        };
        let laser_m = laser.position_m;
        let out = controller.step_sampled(now_s, laser, plant.rope_length_m());
        last_stage = out.stage;
        if let Some(rows) = trace.as_mut() {
            rows.push(TraceRow {
                t_s: now_s - t_start,
                speed_ref_mps: out.speed_ref_mps,
                speed_mps: plant.trolley_speed_mps(),
                position_m: plant.true_position_m(),
                laser_m,
                remaining_m: out.remaining_m,
                sway_deg: plant.sway_rad().to_degrees(),
                model_sway_deg: out.sway_rad.to_degrees(),
                stage: out.stage.code(),
            });
        }
        let ref_mps = if out.speed_ref_mps.is_finite() {
            out.speed_ref_mps
        } else {
            0.0
        };
        let dt = next_cycle(rng);
        match link.as_mut() {
            Some(l) => l.step(plant, dt, ref_mps),
            None => plant.step(dt, ref_mps),
        }
        out.stage
    };

    let mut stage = controller.stage();
    while plant.time_s() - t_start < opts.timeout_s {
        stage = cycle(plant, controller, &mut rng, &mut trace);
        max_sway_rad = max_sway_rad.max(plant.sway_rad().abs());
        if matches!(stage, Stage::Arrived | Stage::Idle) && plant.at_standstill() {
            arrived_at = Some(plant.time_s());
            break;
        }
        if stage == Stage::Faulted {
            break;
        }
    }
    let end_of_move = plant.time_s();
    while plant.time_s() - end_of_move < opts.settle_s {
        stage = cycle(plant, controller, &mut rng, &mut trace);
        max_sway_rad = max_sway_rad.max(plant.sway_rad().abs());
    }
    Ok(RunResult {
        final_error_m: target_m - plant.true_position_m(),
        residual_sway_deg: plant.residual_sway_rad().to_degrees(),
        max_sway_deg: max_sway_rad.to_degrees(),
        move_time_s: arrived_at.unwrap_or(end_of_move) - t_start,
        arrived: arrived_at.is_some(),
        final_stage: stage,
        trace,
    })
}

/// CSV of a trace, one header line then one line per row.
pub fn trace_to_csv(rows: &[TraceRow]) -> String {
    use std::fmt::Write;
    let mut s = String::from(
        "t_s,speed_ref_mps,speed_mps,position_m,laser_m,remaining_m,sway_deg,model_sway_deg,stage\n",
    );
    for r in rows {
        // Writing to a String cannot fail.
        let _ = writeln!(
            s,
            "{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4},{}",
            r.t_s,
            r.speed_ref_mps,
            r.speed_mps,
            r.position_m,
            r.laser_m,
            r.remaining_m,
            r.sway_deg,
            r.model_sway_deg,
            r.stage
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::PlantParams;
    use crane_core::planner::StepOutput;

    /// Constant speed until a fixed braking distance remains, then a 0.5 m/s² ramp to 0;
    /// arrived 0.5 s after the reference reached 0. Records what it was shown.
    struct ConstThenZero {
        speed_mps: f64,
        brake_at_m: f64,
        target_m: f64,
        stage: Stage,
        brake_start: Option<(f64, f64)>,
        zero_since: Option<f64>,
        seen_positions: Vec<f64>,
    }

    impl ConstThenZero {
        fn new(speed_mps: f64, brake_at_m: f64) -> Self {
            Self {
                speed_mps,
                brake_at_m,
                target_m: 0.0,
                stage: Stage::Idle,
                brake_start: None,
                zero_since: None,
                seen_positions: Vec::new(),
            }
        }
    }

    impl SpeedController for ConstThenZero {
        fn start_move(&mut self, request: MoveRequest) -> Result<(), PlanError> {
            if request.rope_length_m <= 0.0 {
                return Err(PlanError::BadRopeLength);
            }
            self.target_m = request.target_m;
            self.stage = Stage::Cruise;
            Ok(())
        }
        fn stop(&mut self, _: f64) {}
        fn step(&mut self, now_s: f64, position_m: f64, _: f64) -> StepOutput {
            self.seen_positions.push(position_m);
            let remaining_m = self.target_m - position_m;
            let dir = remaining_m.signum();
            let speed_ref_mps = match self.stage {
                Stage::Cruise if remaining_m.abs() > self.brake_at_m => dir * self.speed_mps,
                Stage::Cruise | Stage::Brake => {
                    let (t0, v0) = *self
                        .brake_start
                        .get_or_insert((now_s, dir * self.speed_mps));
                    self.stage = Stage::Brake;
                    let v = (v0.abs() - 0.5 * (now_s - t0)).max(0.0) * v0.signum();
                    if v == 0.0 {
                        let z = *self.zero_since.get_or_insert(now_s);
                        if now_s - z > 0.5 {
                            self.stage = Stage::Arrived;
                        }
                    }
                    v
                }
                _ => 0.0,
            };
            StepOutput {
                speed_ref_mps,
                stage: self.stage,
                remaining_m,
                sway_rad: 0.0,
            }
        }
        fn stage(&self) -> Stage {
            self.stage
        }
    }

    fn opts_trace() -> RunOptions {
        RunOptions {
            record_trace: true,
            ..RunOptions::default()
        }
    }

    #[test]
    fn ideal_plant_stops_where_the_ramp_says() {
        let mut plant = Plant::new(PlantParams::ideal(4.0)).expect("plant");
        // 0.2 m/s braked at 0.5 m/s²: 0.04 m (+ ≤ one cycle of detection, 2 mm).
        let mut c = ConstThenZero::new(0.2, 0.04);
        let r = run_move(&mut c, &mut plant, 2.0, 4.0, &opts_trace()).expect("run");
        assert!(r.arrived);
        assert_eq!(r.final_stage, Stage::Arrived);
        assert!(r.final_error_m.abs() < 0.003, "{}", r.final_error_m);
        assert!(
            r.move_time_s > 10.0 && r.move_time_s < 11.5,
            "{}",
            r.move_time_s
        );
        assert!(r.max_sway_deg > 0.0);
        let trace = r.trace.expect("trace");
        // One row per 10 ms cycle over move + settle.
        let expected = ((r.move_time_s + 2.0) / 0.01).round() as i64;
        assert!(
            (trace.len() as i64 - expected).abs() <= 2,
            "{} rows",
            trace.len()
        );
        // The controller saw exactly the laser readings.
        let seen: Vec<f64> = trace.iter().map(|r| r.laser_m).collect();
        assert_eq!(seen, c.seen_positions);
    }

    #[test]
    fn negative_direction_works() {
        let mut plant = Plant::new(PlantParams {
            initial_position_m: 3.0,
            ..PlantParams::ideal(4.0)
        })
        .expect("plant");
        let mut c = ConstThenZero::new(0.2, 0.04);
        let r = run_move(&mut c, &mut plant, 1.0, 4.0, &RunOptions::default()).expect("run");
        assert!(r.arrived);
        assert!(r.final_error_m.abs() < 0.003, "{}", r.final_error_m);
    }

    #[test]
    fn drive_delay_makes_a_naive_controller_overshoot() {
        let mut plant = Plant::new(PlantParams::default()).expect("plant");
        let mut c = ConstThenZero::new(0.2, 0.04);
        let r = run_move(&mut c, &mut plant, 2.0, 4.0, &RunOptions::default()).expect("run");
        assert!(r.arrived);
        // Delay ≈ 0.27 s at 0.2 m/s ≈ 5 cm of overshoot.
        assert!(r.final_error_m < -0.03, "{}", r.final_error_m);
    }

    #[test]
    fn same_seeds_same_trace_and_jitter_changes_it() {
        let run = |jitter_s: f64, seed: u64| {
            let mut plant = Plant::new(PlantParams::default()).expect("plant");
            let mut c = ConstThenZero::new(0.3, 0.1);
            let opts = RunOptions {
                cycle_jitter_s: jitter_s,
                jitter_seed: seed,
                ..opts_trace()
            };
            run_move(&mut c, &mut plant, 3.0, 4.0, &opts).expect("run")
        };
        assert_eq!(run(0.0, 0), run(0.0, 0));
        assert_eq!(run(0.002, 5), run(0.002, 5));
        assert_ne!(run(0.002, 5).trace, run(0.002, 6).trace);
    }

    /// The ideal plant and a naive controller at 0.1 m/s braking 0.02 m early.
    fn slow_naive_move() -> (Plant, ConstThenZero) {
        let plant = Plant::new(PlantParams::ideal(4.0)).expect("plant");
        (plant, ConstThenZero::new(0.1, 0.02))
    }

    #[test]
    fn timeout_reports_not_arrived() {
        let (mut plant, mut c) = slow_naive_move();
        let opts = RunOptions {
            timeout_s: 2.0,
            settle_s: 0.0,
            ..RunOptions::default()
        };
        let r = run_move(&mut c, &mut plant, 10.0, 4.0, &opts).expect("run");
        assert!(!r.arrived);
        assert!((r.move_time_s - 2.0).abs() < 0.011);
    }

    #[test]
    fn refusals_are_errors() {
        let (mut plant, mut c) = slow_naive_move();
        let bad = RunOptions {
            cycle_s: 0.0,
            ..RunOptions::default()
        };
        assert_eq!(
            run_move(&mut c, &mut plant, 1.0, 4.0, &bad),
            Err(RunError::BadOption("cycle_s"))
        );
        assert!(matches!(
            run_move(&mut c, &mut plant, 1.0, -4.0, &RunOptions::default()),
            Err(RunError::Plant(_))
        ));
    }

    #[test]
    fn csv_has_header_and_one_line_per_row() {
        let mut plant = Plant::new(PlantParams::ideal(4.0)).expect("plant");
        let mut c = ConstThenZero::new(0.2, 0.04);
        let r = run_move(&mut c, &mut plant, 0.5, 4.0, &opts_trace()).expect("run");
        let rows = r.trace.expect("trace");
        let csv = trace_to_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), rows.len() + 1);
        assert!(lines[0].starts_with("t_s,speed_ref_mps"));
        assert_eq!(lines[1].split(',').count(), 9);
    }

    #[test]
    fn a_plc_link_delivers_late_and_bad_link_options_are_refused() {
        let link = PlcLink {
            period_s: 0.01,
            phase_s: 0.003,
            latency_s: 0.05,
            jitter_s: 0.0,
            seed: 1,
            reference_at_scan: false,
            stall: None,
        };
        let mut plant = Plant::new(PlantParams::ideal(4.0)).expect("plant");
        let mut c = ConstThenZero::new(0.2, 0.04);
        let opts = RunOptions {
            plc_link: Some(link),
            ..opts_trace()
        };
        let r = run_move(&mut c, &mut plant, 2.0, 4.0, &opts).expect("run");
        let trace = r.trace.expect("trace");
        // Cruising at 0.2 m/s: the value seen is 50–60 ms of travel old.
        let row = trace.iter().find(|r| r.t_s > 3.0).expect("row");
        let lag_m = row.position_m - row.laser_m;
        assert!(lag_m > 0.2 * 0.049 && lag_m < 0.2 * 0.061, "{lag_m}");
        let bad = RunOptions {
            plc_link: Some(PlcLink {
                period_s: 0.0,
                ..link
            }),
            ..RunOptions::default()
        };
        assert_eq!(
            run_move(&mut c, &mut plant, 1.0, 4.0, &bad),
            Err(RunError::BadOption("plc_link.period_s"))
        );
    }
}
