//! The motion state of one axis: the current (or last) move's plan, its stage and
//! speed piece, and which profile runs it (`Run`). The contract's [`Stage`] is the
//! stage of this state.
//!
//! Transitions (`Planner::advance` for the paper profile, `online::direct` for
//! `direct`; `online::stop` / `direct_stop` for the stops), one test per row in
//! `motion_tests` (`transition_*`):
//!
//! | from | event | to |
//! |---|---|---|
//! | Idle, Arrived | `start_move`, distance < [`super::MIN_MOVE_M`] | Arrived |
//! | Idle, Arrived | `start_move` | Accelerate (1) |
//! | Accelerate, full profile | ramp done, remaining > 2→3 threshold | Cruise (2) |
//! | Accelerate, full profile | ramp done, remaining ≤ threshold | Decelerate (3) |
//! | Accelerate, creep-only | ramp done | Creep (4) |
//! | Accelerate, short (paper) | ramp done (the peak) | Brake (5) |
//! | Cruise | remaining ≤ 2→3 threshold (paper) / decelerate-now travel (direct) | Decelerate (3) |
//! | Decelerate (paper) | ramp done | Creep (4) |
//! | Decelerate (direct) | brake point reached | Brake (5) |
//! | Creep | remaining ≤ 4→5 threshold | Brake (5) |
//! | Brake | reference at 0 | Arrived (6) |
//! | any moving stage | `stop`, laser lost [`super::POSITION_LOSS_STOP_S`] | Stopping (7) |
//! | Stopping | ramp to 0 done | Idle (0) |
//! | any moving stage | `halt` (a latched fault) | Idle (0) |
//! | Idle, Arrived | `stop`, `halt` | unchanged |

use super::direct_move::DirectMove;
use super::{Plan, Segment, Stage};

/// The profile running the current (or last) move.
// One per axis, held inline: boxing the direct move would allocate at every move start.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Run {
    /// The paper's five stages (also a move too short to run, arrived at once), with
    /// the ramp to zero queued behind the running piece while stopping from stage 1.
    Paper { queued: Option<Segment> },
    /// The `direct` profile's shaped move.
    Direct(DirectMove),
}

/// See the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Motion {
    pub stage: Stage,
    /// The plan of the current (or last) move; `None` before the first.
    pub plan: Option<Plan>,
    /// The current piece of the speed magnitude (along `plan.direction`).
    pub seg: Segment,
    pub run: Run,
}

impl Default for Motion {
    fn default() -> Self {
        Self {
            stage: Stage::Idle,
            plan: None,
            seg: Segment::constant(0.0, 0.0),
            run: Run::Paper { queued: None },
        }
    }
}

impl Motion {
    /// The direct move in progress (or last), if the last move ran `direct`.
    pub fn direct(&self) -> Option<&DirectMove> {
        match &self.run {
            Run::Direct(d) => Some(d),
            Run::Paper { .. } => None,
        }
    }
}

#[cfg(test)]
#[path = "motion_tests.rs"]
mod tests;
