//! Guided commissioning on the real crane (docs/PLC.md, "Commissioning", steps 4–5):
//! the runs an engineer used to build by hand in the PLC, run by the daemon on one
//! axis after the PLC's command 7, and the config snippet they yield.
//!
//! Pure: a state machine with time, the laser and the rope length in and a speed
//! reference out, once per control cycle ([`Commissioner::step`]). The sequence:
//! 1. **Direction check**: ramp to `v_min` at a0 and hold it until the laser has
//!    moved [`DIRECTION_PASS_M`] the way the reference says. Moving
//!    [`DIRECTION_FAIL_M`] the other way fails with [`Failure::SignWrong`] ("drive or
//!    laser sign wrong"); no such motion within `dead_time_s` + [`NO_MOTION_S`] fails
//!    with [`Failure::NoMotion`].
//! 2. **Delay runs** ([`CommissionParams::delay_runs`], alternating directions): ramp
//!    to `v1 = v_min`, cruise, ramp the reference up at a0 for [`DELAY_RAMP_S`] and
//!    fit the vertex of the laser's deviation from the cruise line ([`fit`]). The time
//!    axis is the daemon's: the reference's time is the cycle that published it, the
//!    laser's the stamp of its arrival, so the delay holds everything between the
//!    published reference and the value answering it — what `dead_time_s` means.
//! 3. **Brake runs**: for each `v_b` in [`BRAKE_SPEED_FACTORS`]·`v_min`, both ways:
//!    ramp to `v_b`, hold it for [`CommissionParams::hold_s`], brake `v_b → 0` at a0
//!    (one reference per cycle, as the planner's brake stage), and take `d_b` = the
//!    laser from the brake start (the value the daemon holds in that cycle) to
//!    standstill (the mean over [`STANDSTILL_MEAN_S`] once the axis has settled).
//!
//! Every reference is a ramp at a0 = `v_max / T(l)` (the planner's own stage-1 and
//! brake rate at the rope length `l` found at the start); the delay test's "step"
//! is that ramp, and the delay is fitted from it. Each run is planned towards the
//! side with room for it ([`CommissionParams::run_room_m`]); a run that fits neither
//! side fails with [`Failure::NoRoom`] before it moves, and a reference whose
//! predicted stopping point leaves `position_limits` is ramped down (the same
//! failure). [`Commissioner::abort`] (command 2, any fault) ramps down at a0.

pub mod fit;
mod report;
mod sequence;
#[cfg(test)]
mod tests;

pub use report::{BrakeRow, Report};
pub use sequence::{Commissioner, Sample, Step, StepEvent};

use crate::config::AxisConfig;
use crate::planner::sway_period_s;

/// Laser travel in the reference's direction that passes the direction check, m.
pub const DIRECTION_PASS_M: f64 = 0.02;
/// Laser travel against the reference that fails it (sign wrong), m.
pub const DIRECTION_FAIL_M: f64 = 0.02;
/// Time at `v_min`, beyond the configured dead time, for the laser to show motion, s.
pub const NO_MOTION_S: f64 = 2.0;
/// Length of the delay test's reference ramp, s (capped so it ends ≤ 0.6·v_max).
pub const DELAY_RAMP_S: f64 = 1.2;
/// Cruise samples fitted for the delay test's reference line, s (the last of the cruise).
pub const CRUISE_FIT_S: f64 = 1.0;
/// Braking speeds as multiples of `v_min`: the paper's Table 1 rows for v_min = 0.1
/// (0.08–0.15 m/s), so the table covers `v_min` with a row on either side.
pub const BRAKE_SPEED_FACTORS: [f64; 4] = [0.8, 1.0, 1.2, 1.5];
/// Laser samples averaged for a standstill position, s.
pub const STANDSTILL_MEAN_S: f64 = 0.2;
/// Room kept clear of `position_limits` beyond a run's predicted travel, m.
pub const ROOM_MARGIN_M: f64 = 0.1;
/// The rope may change this share during commissioning (the table is for one length).
pub const ROPE_TOLERANCE: f64 = 0.02;

/// Why a commissioning run ended without a snippet. The number is `fault_value` of
/// fault 12 (docs/PLC.md) and the console's `reason_code`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum Failure {
    /// The laser moved against the speed reference: drive or laser sign wrong.
    SignWrong = 1,
    /// The laser did not move while the reference asked for `v_min`.
    NoMotion = 2,
    /// Not enough room inside `position_limits` for the next run on either side.
    NoRoom = 3,
    /// A measurement gave no usable fit (delay vertex, brake distance).
    FitFailed = 4,
    /// The rope length changed during commissioning (or is out of range).
    RopeChanged = 5,
    /// Command 2: stopped by the PLC.
    Stopped = 6,
    /// Another fault latched (its code is in `fault`).
    Faulted = 7,
}

impl Failure {
    pub const fn code(self) -> u16 {
        self as u16
    }
    /// One line for the log, the console and `crane-planner commission`.
    pub const fn message(self) -> &'static str {
        match self {
            Failure::SignWrong => {
                "drive or laser sign wrong: the laser moved against the speed reference"
            }
            Failure::NoMotion => {
                "the axis did not move at v_min (drive not enabled? laser frozen?)"
            }
            Failure::NoRoom => {
                "not enough room inside position_limits for the next run on either side"
            }
            Failure::FitFailed => {
                "a measurement gave no usable fit (laser noise? drive at its limit?)"
            }
            Failure::RopeChanged => "the rope length changed during commissioning",
            Failure::Stopped => "stopped by command 2",
            Failure::Faulted => "aborted by a fault",
        }
    }
}

/// What one commissioning run needs from the axis's config.
#[derive(Debug, Clone, PartialEq)]
pub struct CommissionParams {
    pub v_min_mps: f64,
    pub v_max_mps: f64,
    /// The configured dead time: sizes cruise, settle and room margins, s.
    pub config_dead_time_s: f64,
    pub limits_m: (f64, f64),
    /// Delay runs, alternating directions (≥ 2).
    pub delay_runs: usize,
    /// Braking speeds, m/s, ascending.
    pub brake_speeds_mps: Vec<f64>,
}

impl CommissionParams {
    /// The daemon's sequence for one configured axis.
    pub fn for_axis(cfg: &AxisConfig) -> Self {
        let p = &cfg.planner;
        Self {
            v_min_mps: p.v_min_mps(),
            v_max_mps: p.v_max_mps(),
            config_dead_time_s: p.dead_time_s(),
            limits_m: (cfg.position_min_m, cfg.position_max_m),
            delay_runs: 4,
            brake_speeds_mps: BRAKE_SPEED_FACTORS
                .iter()
                .map(|f| f * p.v_min_mps())
                .collect(),
        }
    }

    /// The planner's ramp rate at rope length `rope_m`, m/s².
    pub fn a0_mps2(&self, rope_m: f64) -> f64 {
        self.v_max_mps / sway_period_s(rope_m)
    }

    /// A generous delay for margins: the config's, never below 0.2 s.
    fn margin_delay_s(&self) -> f64 {
        self.config_dead_time_s.max(0.2)
    }

    /// Cruise before the delay ramp, s: the drive's lag settled, then [`CRUISE_FIT_S`].
    pub fn cruise_s(&self) -> f64 {
        (1.0 + 5.0 * self.margin_delay_s()).max(2.0)
    }

    /// The delay test's ramp length, s.
    pub fn delay_ramp_s(&self, a0_mps2: f64) -> f64 {
        DELAY_RAMP_S.min(((0.6 * self.v_max_mps - self.v_min_mps) / a0_mps2).max(0.2))
    }

    /// Hold at `v_b` before braking, s: the drive steady, one sway period at least.
    pub fn hold_s(&self, rope_m: f64) -> f64 {
        (1.0 + 2.0 * self.margin_delay_s()).max(sway_period_s(rope_m))
    }

    /// At standstill before a position is taken, s.
    pub fn settle_s(&self) -> f64 {
        2.0 * self.margin_delay_s() + 0.5
    }

    /// Steps of the whole sequence: the direction check, the delay runs, two brake
    /// runs per speed.
    pub fn steps(&self) -> u16 {
        let n = 1 + self.delay_runs + 2 * self.brake_speeds_mps.len();
        u16::try_from(n).unwrap_or(u16::MAX)
    }

    /// Room one run needs ahead of the axis, m: the reference's travel plus the
    /// delay's worth at its top speed, plus [`ROOM_MARGIN_M`].
    pub fn run_room_m(&self, kind: RunKind, a0_mps2: f64, rope_m: f64) -> f64 {
        let ramp = |v: f64| v * v / (2.0 * a0_mps2);
        let (travel, top) = match kind {
            RunKind::Direction => {
                let v = self.v_min_mps;
                (
                    2.0 * ramp(v) + v * (self.config_dead_time_s + NO_MOTION_S),
                    v,
                )
            }
            RunKind::Delay => {
                let v1 = self.v_min_mps;
                let r = self.delay_ramp_s(a0_mps2);
                let top = v1 + a0_mps2 * r;
                (
                    ramp(v1) + v1 * self.cruise_s() + v1 * r + 0.5 * a0_mps2 * r * r + ramp(top),
                    top,
                )
            }
            RunKind::Brake(v) => (2.0 * ramp(v) + v * self.hold_s(rope_m), v),
        };
        travel + top * 2.0 * self.margin_delay_s() + ROOM_MARGIN_M
    }
}

/// One run of the sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunKind {
    Direction,
    Delay,
    /// A brake run from this speed, m/s.
    Brake(f64),
}

impl RunKind {
    pub const fn name(self) -> &'static str {
        match self {
            RunKind::Direction => "direction check",
            RunKind::Delay => "delay run",
            RunKind::Brake(_) => "brake run",
        }
    }
}

/// Where a commissioning run is (the console, `crane-planner commission`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// 1-based step now running.
    pub step: u16,
    pub of: u16,
    pub kind: RunKind,
    /// +1 or −1: the direction of the run.
    pub direction: f64,
}
