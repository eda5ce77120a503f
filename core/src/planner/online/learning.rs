//! The planner's learning API for the shell (on/off, snapshot, restore, reset, the
//! lesson) and the values in use for the status: each forwards to the [`Learner`]
//! (`planner::learn`) with the planner's own state as the learner's [`Drive`].

use super::Planner;
use crate::planner::learn::{LearnError, LearnedState, Lesson};
use crate::planner::profile::sway_period_s;
use crate::planner::{PlanError, Stage};

impl Planner {
    /// Turn learning on/off (config `learning.enabled`); off = configured values only
    /// (dead time, braking table; the within-move slip estimate that predates learning
    /// stays). Takes effect at once at standstill, else at the next move start.
    pub fn set_learning_enabled(&mut self, on: bool) {
        self.learn.requested = on;
        if !self.motion.stage.is_moving() {
            self.learn.apply_switch(&mut self.speed_ratio);
        }
    }

    /// True when learning is in effect.
    pub fn learning_enabled(&self) -> bool {
        self.learn.enabled
    }

    /// The effective drive delay in use right now, s (the config's until learned):
    /// the learner's best estimate ([`crate::planner::learn::DelayInUse`]).
    pub fn delay_in_use_s(&self) -> f64 {
        self.learn.drive_delay(self.params.dead_time_s()).delay_s
    }

    /// The speed ratio in use right now (1 until measured).
    pub fn speed_ratio_in_use(&self) -> f64 {
        self.speed_ratio.ratio()
    }

    /// Completed moves learned from since the last reset.
    pub fn learned_moves(&self) -> u16 {
        self.learn.moves
    }

    /// The braking distance the next move would use for a brake from `v_mps` at
    /// rope length `rope_m` (the rope's nominal ramp a0 = v_max/t1(rope)) and the
    /// speed ratio in use, m: the learned braking model once there is one (and
    /// learning is on), else the configured table. Read-only: for `crane-planner
    /// learned show` and the console.
    pub fn braking_distance_in_use_m(&self, v_mps: f64, rope_m: f64) -> f64 {
        let a0 = self.params.v_max_mps() / sway_period_s(rope_m);
        self.learn
            .model
            .distance_with_ratio_m(v_mps, a0, self.speed_ratio.ratio())
    }

    /// True when the learned braking model replaces the configured table.
    pub fn braking_learned(&self) -> bool {
        self.learn.model.learned.is_some()
    }

    /// Snapshot to persist.
    pub fn learned_state(&self) -> LearnedState {
        self.learn.state()
    }

    /// Load persisted state (at standstill, at start-up). Implausible values (outside
    /// the documented bounds relative to the config, see [`crate::planner::learn`])
    /// are refused whole.
    pub fn restore_learned(&mut self, s: LearnedState) -> Result<(), LearnError> {
        if self.motion.stage.is_moving() {
            return Err(LearnError::Moving);
        }
        self.learn.restore(&self.params, s, &mut self.speed_ratio)
    }

    /// Command 4: forget everything learned (`PlanError::NotAllowed` while moving).
    pub fn forget_learned(&mut self) -> Result<(), PlanError> {
        if self.motion.stage.is_moving() {
            return Err(PlanError::NotAllowed);
        }
        self.learn.reset(&mut self.speed_ratio);
        Ok(())
    }

    /// `Some(lesson)` once, after a move that taught something (poll every cycle; cheap).
    pub fn take_lesson(&mut self) -> Option<Lesson> {
        self.learn.lesson.take()
    }

    /// The shell tells the planner a move was disturbed (target change, stuck laser,
    /// fault): it will not teach. (Stops and faults through `stop()` already count.)
    pub fn mark_disturbed(&mut self) {
        self.learn.disturbed();
    }

    /// True while arrived and still watching for the standstill that ends the braking
    /// measurement (for tests and diagnostics).
    pub fn learning_watch_pending(&self) -> bool {
        self.motion.stage == Stage::Arrived && self.learn.watch_pending()
    }
}
