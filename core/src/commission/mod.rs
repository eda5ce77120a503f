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
//!    to `v1 = v_min`, cruise, ramp the reference up over one sway period to
//!    [`CommissionParams::delay_top_mps`] and fit the vertex of the laser's deviation from the cruise line ([`crate::planner::estimate::vertex`]). The time
//!    axis is the daemon's: the reference's time is the cycle that published it, the
//!    laser's the stamp of its arrival, so the delay holds everything between the
//!    published reference and the value answering it — what `dead_time_s` means.
//! 3. **Brake runs**: for each `v_b` in [`BRAKE_SPEED_FACTORS`]·`v_min`, both ways:
//!    ramp to `v_b`, hold it for [`CommissionParams::hold_s`], brake `v_b → 0` at a0
//!    (one reference per cycle, as the planner's brake stage), and take `d_b` = the
//!    laser from the brake start (the value the daemon holds in that cycle) to
//!    standstill (the mean over [`STANDSTILL_MEAN_S`] once the axis has settled).
//!
//! Every reference is a ramp no faster than a0 = `v_max / T(l)` (the planner's own
//! stage-1 and brake rate at the rope length `l` found at the start); the delay
//! test's "step" is a ramp, and the delay is fitted from it. The delay runs change
//! speed over exactly one sway period ([`CommissionParams::ramp_rate_mps2`]): a
//! constant acceleration over one period leaves the load at rest; a brake run ramps
//! up at a0 and brakes whole periods after that ramp began, so the two ramps' sway
//! cancels. The runs do not pile sway up (with unaligned a0 ramps crane-sim's load
//! swung 19° by the end of the sequence; now 1–2.5°, sim/tests/commission_sequence.rs).
//! Each run is planned towards the side with room for it ([`CommissionParams::run_room_m`]); a run that fits neither
//! side fails with [`Failure::NoRoom`] before it moves, and a reference whose
//! predicted stopping point leaves `position_limits` is ramped down (the same
//! failure). [`Commissioner::abort`] (command 2, any fault) ramps down at a0.

mod report;
mod sequence;
#[cfg(test)]
mod tests;

pub use report::{BrakeRow, Report};
pub use sequence::{Commissioner, Sample, Step, StepEvent};

use crate::config::AxisConfig;
use crate::contract::codes::code_enum;
use crate::planner::sway_period_s;

/// Laser travel in the reference's direction that passes the direction check, m.
pub const DIRECTION_PASS_M: f64 = 0.02;
/// Laser travel against the reference that fails it (sign wrong), m.
pub const DIRECTION_FAIL_M: f64 = 0.02;
/// Time at `v_min`, beyond the configured dead time, for the laser to show motion, s.
pub const NO_MOTION_S: f64 = 2.0;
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

code_enum! {
    /// Why a commissioning run ended without a snippet. The number is `fault_value` of
    /// fault 12 (docs/PLC.md) and the console's `reason_code`.
    pub enum Failure {
        /// The laser moved against the speed reference: drive or laser sign wrong.
        SignWrong = 1 => "drive or laser sign wrong: the laser moved against the speed reference";
        /// The laser did not move while the reference asked for `v_min`.
        NoMotion = 2 => "the axis did not move at v_min (drive not enabled? laser frozen?)";
        /// Not enough room inside `position_limits` for the next run on either side.
        NoRoom = 3 => "not enough room inside position_limits for the next run on either side";
        /// A measurement gave no usable fit (delay vertex, brake distance).
        FitFailed = 4 => "a measurement gave no usable fit (laser noise? drive at its limit?)";
        /// The rope length changed during commissioning (or is out of range).
        RopeChanged = 5 => "the rope length changed during commissioning";
        /// Command 2: stopped by the PLC.
        Stopped = 6 => "stopped by command 2";
        /// Another fault latched (its code is in `fault`).
        Faulted = 7 => "aborted by a fault";
    }
    /// One line for the log, the console and `crane-planner commission`.
    message -> &'static str;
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

    /// The delay test's ramp: (length, rate): from `v1 = v_min` to
    /// [`Self::delay_top_mps`] over one sway period (sway-free), never faster than a0.
    pub fn delay_ramp(&self, a0_mps2: f64, rope_m: f64) -> (f64, f64) {
        let t = sway_period_s(rope_m);
        let rate = ((self.delay_top_mps() - self.v_min_mps) / t).min(a0_mps2);
        (t, rate)
    }

    /// The delay test's top speed: `v_min` + 0.3·v_max, at most 0.6·v_max (and
    /// above `v_min`), m/s.
    pub fn delay_top_mps(&self) -> f64 {
        let v1 = self.v_min_mps;
        (v1 + 0.3 * self.v_max_mps)
            .min(0.6 * self.v_max_mps)
            .max(1.5 * v1)
            .min(self.v_max_mps)
    }

    /// The rate of a run's speed changes other than the brake, m/s²: the direction
    /// check at a0 (short, and a wrong sign must stop soon); a brake run's ramp up at
    /// a0, the brake starting whole sway periods after it began (the two opposite
    /// ramps' sway cancels); every other change of `dv` over one sway period, which
    /// leaves no sway (a constant acceleration for exactly one period), never faster
    /// than a0.
    pub fn ramp_rate_mps2(&self, kind: RunKind, dv_mps: f64, a0_mps2: f64, rope_m: f64) -> f64 {
        match kind {
            // A brake run ramps up at a0 as it brakes, whole sway periods apart.
            RunKind::Direction | RunKind::Brake(_) => a0_mps2,
            _ => (dv_mps.abs() / sway_period_s(rope_m)).clamp(1e-3, a0_mps2),
        }
    }

    /// Least hold at `v_b` before braking, s: the drive's delay and lag settled (the
    /// hold is then stretched to whole sway periods from the ramp's start).
    pub fn hold_s(&self, _rope_m: f64) -> f64 {
        1.0 + 2.0 * self.margin_delay_s()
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
        // A sway-free change of v over one period travels v·T/2 (at least the a0 ramp).
        let period = sway_period_s(rope_m);
        let soft = |v: f64| (v * period / 2.0).max(ramp(v));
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
                let (r, rate) = self.delay_ramp(a0_mps2, rope_m);
                let top = v1 + rate * r;
                (
                    soft(v1) + v1 * self.cruise_s() + v1 * r + 0.5 * rate * r * r + soft(top),
                    top,
                )
            }
            RunKind::Brake(v) => (2.0 * ramp(v) + v * (self.hold_s(rope_m) + period), v),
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
