//! The online five-stage planner (He, Fang et al.) for one axis.
//!
//! Pure and deterministic: the caller passes the monotonic time, the laser
//! position and the rope length every control cycle; the planner returns the
//! speed reference. Stage durations come from timestamps, never from counting
//! cycles.
//!
//! # Layout
//! The dependency order, each module using only those above it (checked with the
//! rest of the workspace by `tests/module_graph`):
//! - [`estimate`]: every fit over laser samples (least squares with one SPD solve,
//!   line/parabola/vertex, the ramp delay fits, the speed ratio, the braking model,
//!   delay fusion, standstill, the fresh-sample rule), pure and ignorant of stages.
//! - [`braking`]: the validated braking-distance table; `params`: [`PlannerParams`],
//!   every planner rule checked once by [`PlannerParams::new`].
//! - [`profile`]: the paper's stage arithmetic, the braking model the moves use
//!   (table, or the learned fit), the profile choice for short moves.
//! - [`sway`]: the model sway estimate; [`shaper`]: ZV/ZVD input shapers.
//! - [`learn`]: the [`learn`]ing beside the planner: the state machine reports its
//!   events (move started, ramp done, brake started, arrived, disturbed) and the
//!   learner turns them into what the next move uses; `learn::in_use` is the one
//!   answer to "which delay and braking distance does this move use, and why";
//!   `learn::facts` what the shell persists.
//! - [`online`]: [`Planner`], the motion state machine: its inputs checked once per
//!   cycle (`online::inputs`), the motion state and its transition table
//!   (`online::motion`), the paper profile's stages and stops, the `direct` profile
//!   (`online::direct`, its move as a value in `online::direct_move`).
//! - [`manual`]: manual mode, the joystick follower (ZVD on the live rope, rate
//!   limit, soft limits, sway-free release); [`baseline`]: the offline three-stage
//!   planner and a tuned PID.
//!
//! API CONTRACT (used by control/, runner, sim): keep these signatures.

pub mod baseline;
pub mod braking;
pub mod damping;
pub mod estimate;
pub mod learn;
pub mod manual;
pub mod online;
mod params;
pub mod profile;
pub mod shaper;
pub mod sway;

pub use baseline::{OfflinePlanner, PidController, PidGains};
pub use braking::{BrakingTable, BrakingTableError};
pub use learn::{BrakingFit, LearnError, LearnedState, Lesson};
pub use online::Planner;
pub use params::{PlannerParams, PlannerParamsError, PlannerSettings, DEAD_TIME_MAX_S};
pub use profile::{steepest_ramp_mps2, stopping_distance_m, sway_period_s, Plan, ProfileKind};
pub use shaper::{Shaper, ShaperKind, StreamingShaper};

/// Standard gravity used by the pendulum model, m/s².
pub const G_MPS2: f64 = 9.81;

/// The stage codes are the PLC contract ([`crate::contract::Stage`]).
pub use crate::contract::Stage;

/// Which motion profile an axis uses (`[axes.X] profile`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MotionProfile {
    /// The paper's five stages with the creep (1–5).
    #[default]
    Paper,
    /// A ZV-shaped minimum-time move decelerating straight onto the target, closed
    /// on the laser (stages 1, 2, 3, 5).
    Direct,
}

impl MotionProfile {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            MotionProfile::Paper => "paper",
            MotionProfile::Direct => "direct",
        }
    }
}

/// What the planner decided this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Speed reference for the drive, m/s, + towards larger positions.
    pub speed_ref_mps: f64,
    pub stage: Stage,
    /// target − position, m (0 when idle).
    pub remaining_m: f64,
    /// Model sway estimate θ, rad (linearised pendulum driven by the commanded acceleration).
    pub sway_rad: f64,
}

/// Why a command was refused. Nothing changes when an error is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("a non-finite input")]
    NonFinite,
    #[error("rope length must be positive")]
    BadRopeLength,
    #[error("command not allowed in this state")]
    NotAllowed,
}

/// A move to start: the command's target with the time and measurements of the
/// cycle that takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveRequest {
    /// When the move starts, s.
    pub now_s: f64,
    /// Where the load is (the laser), m.
    pub position_m: f64,
    /// Where to go, m.
    pub target_m: f64,
    /// The rope length at the start, m.
    pub rope_length_m: f64,
}

impl MoveRequest {
    /// The input checks every controller's `start_move` shares: finite time and
    /// positions, a finite positive rope length.
    pub fn check(&self) -> Result<(), PlanError> {
        if !(self.now_s.is_finite() && self.position_m.is_finite() && self.target_m.is_finite()) {
            return Err(PlanError::NonFinite);
        }
        if !(self.rope_length_m.is_finite() && self.rope_length_m > 0.0) {
            return Err(PlanError::BadRopeLength);
        }
        Ok(())
    }
}

/// One laser value as the controller has it: the position and when it arrived, s on
/// the controller's clock (the clock of `now_s`).
///
/// The daemon stamps `<axis>.position` with the arrival of the Modbus write that
/// brought it (docs/PLC.md, "Laser value stamps"), an in-process runner with the
/// instant its simulated PLC link delivers it; without either it is the reading
/// cycle's `now_s` ([`Self::read_at`]). The planner keeps a value's *first* stamp
/// when it is read again unchanged (a repeat is not a new sample) and treats a
/// non-finite stamp or one after `now_s` as `now_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserSample {
    pub position_m: f64,
    pub stamp_s: f64,
}

impl LaserSample {
    /// A value stamped with the cycle that reads it.
    pub fn read_at(position_m: f64, now_s: f64) -> Self {
        Self {
            position_m,
            stamp_s: now_s,
        }
    }
}

/// What the closed-loop runner, the control cycle and the baselines share: a
/// per-axis speed controller driven once per control cycle with time and measurements.
pub trait SpeedController {
    /// Start a move from standstill. `Err` changes nothing.
    fn start_move(&mut self, request: MoveRequest) -> Result<(), PlanError>;
    /// Controlled stop: ramp the reference to 0 (sway-free where possible). No-op at standstill.
    fn stop(&mut self, now_s: f64);
    /// One control cycle with the laser value read now. Never returns a non-finite value.
    fn step(&mut self, now_s: f64, position_m: f64, rope_length_m: f64) -> StepOutput;
    /// One control cycle with a laser value stamped when it arrived. A controller that
    /// fits nothing over time (the baselines) takes the value as read: the default.
    fn step_sampled(&mut self, now_s: f64, laser: LaserSample, rope_length_m: f64) -> StepOutput {
        self.step(now_s, laser.position_m, rope_length_m)
    }
    /// The current stage.
    fn stage(&self) -> Stage;
}
#[cfg(test)]
mod online_tests;
#[cfg(test)]
mod testsim;

/// The clock as the controllers see it: time never runs backwards, and a
/// non-finite reading means no time passes.
pub(crate) fn monotonic_now(last_s: Option<f64>, now_s: f64) -> f64 {
    match last_s {
        Some(l) if !now_s.is_finite() || now_s < l => l,
        None if !now_s.is_finite() => 0.0,
        _ => now_s,
    }
}

/// A baseline controller may start a move only at standstill and with a usable
/// v_max, and only with inputs that pass [`MoveRequest::check`].
pub(crate) fn check_baseline_start(
    stage: Stage,
    v_max_mps: f64,
    request: &MoveRequest,
) -> Result<(), PlanError> {
    if !(matches!(stage, Stage::Idle | Stage::Arrived) && v_max_mps > 0.0) {
        return Err(PlanError::NotAllowed);
    }
    request.check()
}
