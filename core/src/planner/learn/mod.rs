//! Learning the crane: what one axis measures about its own drive from the laser it
//! already reads, used from the first move on and kept across restarts by the shell.
//!
//! - **Effective delay** (dead time + motor lag + reference hold + laser/PLC latency,
//!   as the laser shows them): fitted on the two ramps of every move where the
//!   reference changes at a known rate for about one period ([`super::estimate::ramp`]: a
//!   parabola through the laser's positions; the delay is where its speed line
//!   crosses the reference line's zero).
//!   - **A move teaches both ramps' fits, each weighted by its variance, and the
//!     delay in use weighs what all moves taught against the config** ([`super::estimate::delay`]):
//!     stage 3's fit (v_c down to v_min, taken at 3→4) is the very ramp whose delay
//!     the 2→3 switch compensates; stage 1's counts for less when its curvature
//!     shows a ramp at the drive's limit (below).
//!   - **The same move uses stage 1's fit only while nothing is learned yet**
//!     (the first move after commissioning or command 4), weighed against the
//!     config, from the 1→2 transition on, for its own 2→3 switch; with a learned
//!     value that value is used.
//!   - Why not stage 1 throughout: on a drive whose ramp generator is at its limit
//!     during stage 1 (a0 = v_max/t1 reaches a VFD's 0.5 m/s² ramp at rope 1 m),
//!     speed lost in the low-speed chatter band is not made up before the cruise;
//!     the acceleration then really is late by lost/a (20–45 ms measured), but the
//!     drive follows stage 3's ramp with its plain delay, and at rope 1 m 10 ms of
//!     error are 0.5° of sway. Stage 1's data cannot tell the two apart (a speed
//!     offset on a ramp is a time shift); stage 3's shows the delay that matters.
//!   - Detecting it on the first move as a hard fallback to the config was tried
//!     and dropped: stage 1's curvature then exceeds the cruise slope's ratio by
//!     0.2–3 % (the drive catching up), while a PLC clock drifting 0.1 % against
//!     the daemon's moved it by up to 1.7 % (then: the age steps that arrival
//!     stamps now remove): 2 of 10 healthy first moves fell back to the config and
//!     left 0.65–0.73°. The excess now only weighs stage 1 down in a lesson (where
//!     stage 3 is there too), and a first move without a slope-measured ratio
//!     weighs its stage 1 against the config ([`super::estimate::delay`]): a stage 1 that reads
//!     15 ms or more long on a right config can still bias that first move.
//!   - Without a trustworthy fit (short moves, outliers, noise) the last learned
//!     value is used, else the config's `dead_time_s`.
//! - **Speed ratio** (slip): [`super::estimate::SpeedRatio`], as before; what a
//!   completed move fitted becomes the learned value (the prior of later moves).
//! - **Braking distance**: measured after every completed move from the brake-stage
//!   start to standstill (watched for a bounded time after the reference reached 0,
//!   [`super::estimate::settle`]), fitted to a physically shaped model ([`super::estimate::braking`]).
//!
//! A learned value changes the plan only where the stage logic takes a decision
//! (move start, the 1→2 transition for the first move's delay, the next move for
//! everything a move taught): it moves a switch point, never the reference, so the
//! reference stays a ramp.
//!
//! Disturbed moves teach nothing: a stop (command, fault, lost laser, shutdown — all
//! go through `stop()`), or what the shell reports with `mark_disturbed` (target
//! change, stuck laser). Bounds (all checked per move and on restore):
//! - delay within [`delay_bounds_s`] of the configured `dead_time_s`:
//!   `[max(0, 0.5·cfg − 0.05), 2·cfg + 0.25]` s;
//! - speed ratio within [`super::estimate::RATIO_RANGE`];
//! - braking: the fit's parameters within [`super::estimate::braking::DELAY_RANGE_S`] and
//!   [`super::estimate::braking::SLIDE_RANGE_M`], and one measured distance within
//!   [`braking_bounds_m`] of the configured table's prediction (¼× to 4× + 5 cm).

mod brake_lesson;
mod events;
pub mod facts;
mod in_use;
mod persist;

pub(in crate::planner) use events::Drive;
pub use facts::{LearnedBraking, MeasuredCoast};
pub use in_use::{DelayInUse, DelaySource, LEARNED_BRAKING_MIN_MEASUREMENTS};

pub use super::estimate::BrakingFit;

use serde::{Deserialize, Serialize};

use super::estimate::delay::DelayFits;
use super::estimate::settle::{Settle, StandstillDetector};
use super::estimate::DelayFit;
use super::profile::BrakingModel;
use super::PlannerParams;

/// What one axis has learned about its crane; persisted by the shell (serde).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedState {
    /// Effective drive delay (dead time + lag as seen in the laser), s; None = not learned.
    pub delay_s: Option<f64>,
    /// Measured / commanded speed; None = not learned.
    pub speed_ratio: Option<f64>,
    /// The learned braking model, as facts ([`facts`]).
    pub braking: Option<LearnedBraking>,
    /// Completed moves learned from since the last reset.
    pub moves: u16,
}

/// One completed move's lesson (for the shell's log line and for persisting).
#[derive(Debug, Clone, PartialEq)]
pub struct Lesson {
    /// (old in use, new in use), s.
    pub delay_s: (f64, f64),
    pub speed_ratio: (f64, f64),
    /// Predicted d_b at v_min and the braking rope (a = v_max/t1): old, new, m.
    pub braking_distance_m: (f64, f64),
    /// What this move measured (None: it did not teach braking), m.
    pub measured_braking_m: Option<f64>,
    /// This move's stage-1 and stage-3 delay fits (None: no trustworthy fit), s;
    /// stage 3's teaches when there is one.
    pub measured_delay_s: (Option<f64>, Option<f64>),
    /// The same two fits with their quality (the delay less the half-cycle hold).
    pub delay_fits: (Option<DelayFit>, Option<DelayFit>),
    pub moves: u16,
}

/// Why a persisted state was refused (nothing is changed then).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    #[error("learned delay {0} s is outside [{1}, {2}] s for the configured dead time")]
    Delay(f64, f64, f64),
    #[error("learned speed ratio {0} is outside the plausible range")]
    SpeedRatio(f64),
    #[error("learned braking model is implausible or inconsistent: {0}")]
    Braking(&'static str),
    #[error("state can only be restored at standstill")]
    Moving,
}

pub use super::estimate::delay::delay_bounds_s;

/// The accepted range of one measured braking distance, given what the configured
/// table predicts for the same braking, m.
pub fn braking_bounds_m(table_prediction_m: f64) -> (f64, f64) {
    let p = table_prediction_m.max(0.0);
    (0.25 * p, 4.0 * p + 0.05)
}

/// Where the brake stage of the current move started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BrakeStart {
    /// Remaining distance along the move at the brake command, m.
    pub remaining_m: f64,
    pub v_b_mps: f64,
    pub a_mps2: f64,
    /// Speed ratio in use then.
    pub ratio: f64,
    /// That ratio was measured (this move's fit or a learned one), not the default 1:
    /// without it a measured distance cannot tell the coast from the ramp part.
    pub ratio_measured: bool,
    /// What this brake travels less than one from steady speed (a brake off an
    /// up-ramp), per unit speed ratio, m: added (× the ratio) to the measurement
    /// before it is fitted.
    pub ramp_in_per_ratio_m: f64,
    pub rope_m: f64,
    pub target_m: f64,
    pub direction: f64,
}

/// The values in use when a move started (the "old" side of its lesson).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct InUse {
    pub delay_s: f64,
    pub speed_ratio: f64,
}

/// What the current (or last) move gathers for its lesson.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct MoveRecord {
    pub before: InUse,
    /// The stage-1 delay fit accepted at the 1→2 transition.
    pub stage1_fit: Option<DelayFit>,
    /// The delay it puts in use from then on when nothing was learned before (the
    /// config weighed against it, [`delay::delay_in_use_s`]), s.
    pub stage1_in_use_s: Option<f64>,
    /// The stage-3 delay fit accepted at the 3→4 transition (what this move teaches).
    pub stage3_fit: Option<DelayFit>,
    pub disturbed: bool,
    pub brake: Option<BrakeStart>,
    pub settle: Option<StandstillDetector>,
}

/// The per-axis learner beside the planner: the motion state machine reports its
/// events (`events`: move started, ramp done, brake started, arrived, disturbed)
/// and the learner turns them into what the next move uses (`in_use`: the one
/// answer to "which delay, ratio and braking distance"). No allocation.
#[derive(Debug, Clone, PartialEq)]
pub(in crate::planner) struct Learner {
    /// Learning in effect (changes only at standstill or at a move start).
    pub enabled: bool,
    /// What `set_learning_enabled` asked for.
    pub requested: bool,
    /// The learned delay in use (the config weighed against `delay_fits`), s.
    pub delay_s: Option<f64>,
    /// Every delay fit learned from, summarised ([`delay`]).
    pub delay_fits: Option<DelayFits>,
    pub speed_ratio: Option<f64>,
    pub braking: Option<BrakingFit>,
    /// The same braking model as the facts the shell persists: set with `braking`
    /// (a restored state keeps the facts it was given, so a restart does not
    /// rewrite the file by rounding).
    pub braking_facts: Option<LearnedBraking>,
    /// A brake measured (m) before any speed ratio was known, taught once one is.
    pub pending_brake: Option<(BrakeStart, f64)>,
    pub moves: u16,
    pub current: Option<MoveRecord>,
    pub lesson: Option<Lesson>,
    /// The braking model the moves use: the configured table, and the learned fit
    /// while learning is on and one was taught.
    pub model: BrakingModel,
}

impl Learner {
    /// Nothing learned yet, learning on, the configured braking table.
    pub fn new(params: &PlannerParams) -> Self {
        Self {
            enabled: true,
            requested: true,
            delay_s: None,
            delay_fits: None,
            speed_ratio: None,
            braking: None,
            braking_facts: None,
            pending_brake: None,
            moves: 0,
            current: None,
            lesson: None,
            model: BrakingModel::from_params(params),
        }
    }

    /// The stage-1 delay of the move in progress, when accepted.
    pub fn move_delay_s(&self) -> Option<f64> {
        self.current.and_then(|m| m.stage1_in_use_s)
    }

    /// Forget everything learned (the move record too: it cannot teach any more).
    pub fn forget(&mut self) {
        self.delay_s = None;
        self.delay_fits = None;
        self.speed_ratio = None;
        self.braking = None;
        self.braking_facts = None;
        self.pending_brake = None;
        self.moves = 0;
        self.current = None;
        self.lesson = None;
        self.model.learned = None;
    }

    /// Fold one move's delay fits (each with its variance, s²) into the summary and
    /// weigh it against the configured `config_s`; false when there was none.
    pub fn teach_delay(&mut self, config_s: f64, fits: &[Option<(f64, f64)>]) -> bool {
        let summary = DelayFits::after_move(self.delay_fits, fits);
        if summary.is_some() {
            self.set_delay_fits(config_s, summary);
        }
        summary.is_some()
    }

    /// Replace the summary and the delay in use that follows from it.
    pub fn set_delay_fits(&mut self, config_s: f64, fits: Option<DelayFits>) {
        self.delay_fits = fits;
        self.delay_s = fits.map(|f| super::estimate::delay::delay_in_use_s(config_s, f));
    }

    /// Feed a reading while arrived; `Some` once the standstill watch has ended.
    pub fn watch_standstill(&mut self, now_s: f64, position_m: f64) -> Option<Settle> {
        let rec = self.current.as_mut()?;
        let settle = rec.settle.as_mut()?;
        if settle.state() != Settle::Watching {
            return None;
        }
        match settle.observe(now_s, position_m) {
            Settle::Watching => None,
            done => Some(done),
        }
    }
}

#[cfg(test)]
mod tests;
