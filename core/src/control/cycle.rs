//! One control cycle over every axis: snapshot in, all outputs out. Pure.

use super::axis::{AxisController, AxisIn, AxisOut, Event, Shared};
use super::route::Router;
use super::routed::Route;
use super::watchdog::{HeartbeatWatchdog, PlcLink};
use crate::config::Config;
use crate::planner::learn::{LearnError, LearnedState};
use crate::registers::{AxisOutputs, ControllerOutputs, PlcInputs};

/// Why [`ControlCycle::restore_learned`] did not load a state.
#[derive(Debug, thiserror::Error)]
pub enum RestoreError {
    #[error("no axis {0}")]
    NoSuchAxis(usize),
    #[error("the axis is moving")]
    Moving,
    #[error("implausible for this config: {0}")]
    Refused(LearnError),
}

/// `controller.status` bits ([`crate::contract::StatusBit`]).
pub use crate::contract::status;

/// A position stamp older than this is not trusted: the cycle's time is used, s.
pub const POSITION_STAMP_MAX_AGE_S: f64 = 1.0;

/// The time sample of a position value stamped `stamp_s` (its arrival; `None`:
/// unknown) read at `now_s`: the stamp when it is finite, not after `now_s` and
/// at most [`POSITION_STAMP_MAX_AGE_S`] old, else `now_s` (docs/PLC.md).
pub fn position_stamp_s(stamp_s: Option<f64>, now_s: f64) -> f64 {
    match stamp_s {
        Some(s) if s.is_finite() && s <= now_s && now_s - s <= POSITION_STAMP_MAX_AGE_S => s,
        _ => now_s,
    }
}

/// Figures the shell measures and the cycle only publishes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Diagnostics {
    pub overruns: u32,
    pub cycle_max_us: u32,
    pub connections: u16,
    pub uptime_s: u32,
}

/// Every axis plus the shared PLC link state.
#[derive(Debug, Clone)]
pub struct ControlCycle {
    axes: Vec<AxisController>,
    watchdog: HeartbeatWatchdog,
    rope_limits_m: (f64, f64),
    heartbeat: u16,
    shutting_down: bool,
    link: PlcLink,
    /// Reused per cycle so the loop does not allocate for events.
    scratch: Vec<Event>,
    /// Destinations and protected zones across the axes.
    router: Router,
    /// This cycle's per-axis inputs, reused (no allocation once grown).
    inputs: Vec<AxisIn>,
}

impl ControlCycle {
    pub fn new(cfg: &Config) -> Self {
        let rope0 = cfg
            .axes
            .first()
            .map_or(4.0, |a| a.planner.braking_table_rope_length_m());
        Self {
            axes: cfg
                .axes
                .iter()
                .map(|a| {
                    AxisController::new(
                        a,
                        rope0,
                        cfg.hoist.rope_length_max_m,
                        cfg.control.cycle.as_secs_f64(),
                        cfg.learning.enabled,
                    )
                })
                .collect(),
            watchdog: HeartbeatWatchdog::new(cfg.control.heartbeat_timeout.as_secs_f64()),
            rope_limits_m: (cfg.hoist.rope_length_min_m, cfg.hoist.rope_length_max_m),
            heartbeat: 0,
            shutting_down: false,
            link: PlcLink::NotYetSeen,
            // Room for every event one axis can raise in a cycle: never grows.
            scratch: Vec::with_capacity(8),
            router: Router::new(cfg),
            inputs: Vec::with_capacity(cfg.axes.len()),
        }
    }

    pub fn axes(&self) -> &[AxisController] {
        &self.axes
    }

    /// Load a persisted learned state into axis `i` (start-up, before the
    /// first cycle). Refused whole when the planner finds it implausible.
    pub fn restore_learned(&mut self, i: usize, s: LearnedState) -> Result<(), RestoreError> {
        let axis = self.axes.get_mut(i).ok_or(RestoreError::NoSuchAxis(i))?;
        if axis.is_moving() {
            return Err(RestoreError::Moving);
        }
        axis.restore_learned(s).map_err(RestoreError::Refused)
    }

    /// The PLC link as of the last cycle.
    pub fn plc_link(&self) -> PlcLink {
        self.link
    }

    /// Ramp every moving axis to standstill (SIGTERM). New moves are refused
    /// from now on.
    pub fn begin_shutdown(&mut self, now_s: f64) {
        self.shutting_down = true;
        for axis in &mut self.axes {
            axis.stop(now_s);
        }
    }

    /// True when no axis is moving.
    pub fn at_standstill(&self) -> bool {
        self.axes.iter().all(|a| !a.is_moving())
    }

    /// Run one cycle at monotonic time `now_s`. `events` gets one entry per
    /// axis per change, tagged with the axis index.
    pub fn run(
        &mut self,
        now_s: f64,
        inputs: &PlcInputs,
        diag: Diagnostics,
        events: &mut Vec<(usize, Event)>,
    ) -> ControllerOutputs {
        let mut out = ControllerOutputs::default();
        self.run_into(now_s, inputs, diag, events, &mut out);
        out
    }

    /// As [`run`](Self::run), into `out`, reusing its axis vector (the
    /// control thread's way: no allocation once it has grown).
    pub fn run_into(
        &mut self,
        now_s: f64,
        inputs: &PlcInputs,
        diag: Diagnostics,
        events: &mut Vec<(usize, Event)>,
        out: &mut ControllerOutputs,
    ) {
        let before = self.link;
        self.link = self.watchdog.observe(now_s, inputs.heartbeat);
        let rope_length_m = f64::from(inputs.rope_length_m);
        let rope_ok = rope_length_m.is_finite()
            && rope_length_m >= self.rope_limits_m.0
            && rope_length_m <= self.rope_limits_m.1;
        let shared = Shared {
            now_s,
            rope_length_m,
            rope_ok,
            plc_lost: self.link == PlcLink::Lost,
            plc_alive: self.link == PlcLink::Alive,
            plc_link_up: self.link == PlcLink::Alive && before != PlcLink::Alive,
            accept_moves: !self.shutting_down,
        };
        self.heartbeat = self.heartbeat.wrapping_add(1);
        let mut axes_out = std::mem::take(&mut out.axes);
        axes_out.clear();
        self.inputs.clear();
        for i in 0..self.axes.len() {
            let input = inputs.axes.get(i).map_or(
                AxisIn {
                    position_m: f64::NAN,
                    position_stamp_s: now_s,
                    target_m: f64::NAN,
                    command: 0,
                    command_seq: 0,
                    mode: 0,
                    manual_speed_mps: 0.0,
                    destination: 0,
                    route: Route::AsWritten,
                    sway_sensor_m: f64::NAN,
                    sway_sensor_seq: 0,
                },
                |a| AxisIn {
                    position_m: f64::from(a.position_m),
                    position_stamp_s: position_stamp_s(a.position_stamp_s, now_s),
                    target_m: f64::from(a.target_m),
                    command: a.command,
                    command_seq: a.command_seq,
                    mode: a.mode,
                    manual_speed_mps: f64::from(a.manual_speed_mps),
                    destination: a.destination,
                    route: Route::AsWritten,
                    sway_sensor_m: f64::from(a.sway_sensor_m),
                    sway_sensor_seq: a.sway_sensor_seq,
                },
            );
            self.inputs.push(input);
        }
        self.router.route(&shared, &mut self.axes, &mut self.inputs);
        for (i, axis) in self.axes.iter_mut().enumerate() {
            let input = self.inputs[i];
            let out = axis.step(&shared, &input, &mut self.scratch);
            events.extend(self.scratch.drain(..).map(|e| (i, e)));
            let mut regs = to_registers(&out);
            regs.sway_source = axis.sway_source().code();
            axes_out.push(regs);
        }
        let mut status_bits = status::RUNNING;
        if self.link == PlcLink::Alive {
            status_bits |= status::PLC_ALIVE;
        }
        if self.axes.iter().any(|a| a.fault().is_some()) {
            status_bits |= status::ANY_FAULT;
        }
        if self.shutting_down {
            status_bits |= status::SHUTTING_DOWN;
        }
        *out = ControllerOutputs {
            heartbeat: self.heartbeat,
            status: status_bits,
            overruns: diag.overruns,
            cycle_max_us: diag.cycle_max_us,
            connections: diag.connections,
            uptime_s: diag.uptime_s,
            axes: axes_out,
        };
    }
}

fn to_registers(out: &AxisOut) -> AxisOutputs {
    AxisOutputs {
        command_ack: out.command_ack,
        command_result: out.command_result,
        speed_ref_mps: out.speed_ref_mps as f32,
        stage: out.stage.code(),
        fault: out.fault,
        remaining_m: out.remaining_m as f32,
        sway_deg: out.sway_deg as f32,
        fault_value: out.fault_value as f32,
        learned_delay_s: out.learned_delay_s as f32,
        learned_speed_ratio: out.learned_speed_ratio as f32,
        learned_moves: out.learned_moves,
        sway_source: 0,
    }
}
