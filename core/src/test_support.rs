//! Fixtures the workspace's tests share: this crate's unit tests, its
//! integration tests, the daemon's and crane-sim's tests. Compiled for tests
//! only (`cfg(test)` here, the `test-support` feature for the other crates'
//! dev-dependencies), never in the daemon's or crane-sim's build.

use crate::config::Config;
use crate::control::axis::Event;
use crate::control::cycle::{ControlCycle, Diagnostics};
use crate::planner::MoveRequest;
use crate::registers::{AxisInputs, AxisOutputs, ControllerOutputs, PlcInputs};
use proptest::test_runner::{Config as ProptestConfig, RngSeed};

/// A property test's runner settings: `cases` cases from the fixed `seed` (the
/// same cases every run) and no failure files written into the tree.
pub fn proptest_config(cases: u32, seed: u64) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A move to `target_m` from standstill at 0 m, at time 0, on a `rope_length_m` rope
/// (a test sets other fields with `MoveRequest { now_s: .., ..move_to(..) }`).
pub fn move_to(target_m: f64, rope_length_m: f64) -> MoveRequest {
    MoveRequest {
        now_s: 0.0,
        position_m: 0.0,
        target_m,
        rope_length_m,
    }
}

/// A control cycle on `cfg` after its first run, every axis at `position_m`
/// with `target_m` and no command, rope 4 m: the cycle, the PLC inputs, the outputs.
pub fn first_cycle(
    cfg: &Config,
    position_m: f32,
    target_m: f32,
) -> (ControlCycle, PlcInputs, ControllerOutputs) {
    let mut cycle = ControlCycle::new(cfg);
    let inputs = PlcInputs {
        heartbeat: 0,
        rope_length_m: 4.0,
        axes: vec![
            AxisInputs {
                position_m,
                target_m,
                command: 0,
                command_seq: 0,
                ..Default::default()
            };
            cfg.axes.len()
        ],
    };
    let out = cycle.run(0.0, &inputs, Diagnostics::default(), &mut Vec::new());
    (cycle, inputs, out)
}

/// A control cycle with the PLC inputs it reads and its last outputs, at a
/// simulated time: the part every rig that plays the PLC around a
/// [`ControlCycle`] holds (the rig adds its crane and what it watches).
pub struct CycleRig {
    pub cycle: ControlCycle,
    /// What the PLC wrote, as the next cycle reads it.
    pub inputs: PlcInputs,
    /// The last cycle's outputs.
    pub out: ControllerOutputs,
    /// Simulated time, s; the rig advances it.
    pub t_s: f64,
}

impl CycleRig {
    /// [`first_cycle`] on `cfg` (every axis at `position_m` with `target_m`), at time 0.
    pub fn new(cfg: &Config, position_m: f32, target_m: f32) -> Self {
        let (cycle, inputs, out) = first_cycle(cfg, position_m, target_m);
        Self {
            cycle,
            inputs,
            out,
            t_s: 0.0,
        }
    }

    /// One cycle at [`Self::t_s`] on [`Self::inputs`]; its events are appended to `events`.
    pub fn run(&mut self, events: &mut Vec<(usize, Event)>) {
        self.out = self
            .cycle
            .run(self.t_s, &self.inputs, Diagnostics::default(), events);
    }

    /// The PLC writes `command` with `target_m` for `axis` and the next
    /// `command_seq` (taken by the next cycle).
    pub fn write_command(&mut self, axis: usize, command: u16, target_m: f32) {
        let a = &mut self.inputs.axes[axis];
        a.command = command;
        a.target_m = target_m;
        a.command_seq = a.command_seq.wrapping_add(1);
    }
}

/// A [`CycleRig`] whose axis `axis` is kinematic: its position integrates the
/// speed reference (times `sign`: −1 is a drive wired with the wrong sign) and
/// is written as the laser position every cycle; the PLC's heartbeat counts
/// while `heartbeat` is set. Keeps the largest reference step and the span of
/// positions. Steps of 10 ms ([`SimulatedTime`]); derefs to its [`CycleRig`].
pub struct KinematicAxis {
    pub control: CycleRig,
    /// The axis that moves (the others stand where they started).
    pub axis: usize,
    /// Its true position, m.
    pub x_m: f64,
    /// +1 healthy, −1 the drive's sign wired wrong.
    pub sign: f64,
    /// Whether the PLC counts its heartbeat up each cycle.
    pub heartbeat: bool,
    /// Largest speed-reference change between two cycles seen, m/s.
    pub max_step_mps: f64,
    /// Smallest and largest position seen, m.
    pub min_x_m: f64,
    pub max_x_m: f64,
}

impl KinematicAxis {
    /// On `cfg` with `axis` at `x_m` (every axis's target 0) and a drive of
    /// `sign`, after 0.1 s of cycles.
    pub fn new(cfg: &Config, axis: usize, x_m: f64, sign: f64) -> Self {
        let mut r = Self {
            control: CycleRig::new(cfg, x_m as f32, 0.0),
            axis,
            x_m,
            sign,
            heartbeat: true,
            max_step_mps: 0.0,
            min_x_m: x_m,
            max_x_m: x_m,
        };
        r.run_for(0.1);
        r
    }

    /// The axis's outputs of the last cycle.
    pub fn o(&self) -> AxisOutputs {
        self.control.out.axes[self.axis]
    }

    /// The PLC writes `command` for the axis (its target as it stands) and
    /// the next `command_seq`; one cycle.
    pub fn command(&mut self, command: u16) {
        let target_m = self.control.inputs.axes[self.axis].target_m;
        self.control.write_command(self.axis, command, target_m);
        self.step();
    }
}

impl SimulatedTime for KinematicAxis {
    const DT_S: f64 = 0.01;

    fn step(&mut self) {
        let c = &mut self.control;
        c.t_s += Self::DT_S;
        if self.heartbeat {
            c.inputs.heartbeat = c.inputs.heartbeat.wrapping_add(1);
        }
        c.inputs.axes[self.axis].position_m = self.x_m as f32;
        let before = c.out.axes[self.axis].speed_ref_mps;
        c.run(&mut Vec::new());
        let r = f64::from(c.out.axes[self.axis].speed_ref_mps);
        self.max_step_mps = self.max_step_mps.max((r - f64::from(before)).abs());
        self.x_m += self.sign * r * Self::DT_S;
        self.min_x_m = self.min_x_m.min(self.x_m);
        self.max_x_m = self.max_x_m.max(self.x_m);
    }
}

impl std::ops::Deref for KinematicAxis {
    type Target = CycleRig;
    fn deref(&self) -> &CycleRig {
        &self.control
    }
}

impl std::ops::DerefMut for KinematicAxis {
    fn deref_mut(&mut self) -> &mut CycleRig {
        &mut self.control
    }
}

/// A test rig that advances in simulated time, one control cycle of `DT_S` a step.
pub trait SimulatedTime {
    /// One step, s.
    const DT_S: f64;

    /// Advance one step.
    fn step(&mut self);

    /// Advance `s` seconds.
    fn run_for(&mut self, s: f64) {
        for _ in 0..(s / Self::DT_S).round() as usize {
            self.step();
        }
    }

    /// Advance until `pred` holds (true) or `s` seconds pass (false).
    fn run_until(&mut self, s: f64, pred: impl Fn(&Self) -> bool) -> bool {
        for _ in 0..(s / Self::DT_S).round() as usize {
            self.step();
            if pred(self) {
                return true;
            }
        }
        false
    }
}

/// Issue 24's press as config TOML: zone "press" (bridge 10–14 m × trolley
/// 3–6 m, clearance 0.2 m); destination 1 "far corner" (19, 8) across it,
/// 2 "press bridge line" (bridge 12 only: inside with the trolley in its
/// span), 3 "bay 3" (trolley 2 only).
pub const PRESS_TOML: &str = r#"
[[destinations]]
id = 1
name = "far corner"
bridge = 19.0
trolley = 8.0

[[destinations]]
id = 2
name = "press bridge line"
bridge = 12.0

[[destinations]]
id = 3
name = "bay 3"
trolley = 2.0

[[zones]]
name = "press"
bridge = [10.0, 14.0]
trolley = [3.0, 6.0]
clearance_m = 0.2
"#;
