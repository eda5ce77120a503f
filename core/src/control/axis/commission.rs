//! Guided commissioning on one axis (command 7, [`crate::commission`]): taking the
//! command, the sequence's place in the axis cycle, and what the console shows.
//! The rules (docs/PLC.md, "Commissioning"):
//! - Command 7 is taken at standstill in positioning mode, with no fault latched,
//!   the PLC heartbeat alive, the rope length and the position good; else refused
//!   like a move (6, 1, 5, 3; latched at standstill). An axis without room for the
//!   sequence's largest run on either side is refused with 12 (`fault_value` 3).
//! - While it runs the axis shows stage 11 and is moving: supervision runs, a mode
//!   change waits, a move is refused with 6.
//! - Command 2 (and a shutdown) ends it with a ramp to 0 at a0 (stage 7), any fault
//!   with the same ramp (stage 8); the sequence's own failures latch fault 12.

use std::sync::Arc;

use super::{AxisController, AxisIn, Event, Shared};
use crate::commission::{
    CommissionParams, Commissioner, Failure, Progress, Report, Sample, StepEvent,
};
use crate::config::AxisConfig;
use crate::control::fault::{Fault, FaultCode};
use crate::planner::Stage;

/// What the console shows of an axis's commissioning.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum CommissionState {
    /// Never run since the daemon started.
    #[default]
    Idle,
    Running(Progress),
    /// Ramping down after command 2, a fault or a failure.
    Ending {
        progress: Progress,
        why: Failure,
    },
    Finished(Arc<Report>),
    /// Ended without a snippet.
    Failed {
        progress: Progress,
        why: Failure,
    },
}

/// [`CommissionState`] with a counter that changes whenever it does (the console
/// copies it only then).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CommissionStatus {
    pub generation: u32,
    pub state: CommissionState,
}

/// The axis's commissioning: its parameters, the running sequence, the status.
#[derive(Debug, Clone)]
pub(super) struct CommissionSlot {
    params: CommissionParams,
    running: Option<Commissioner>,
    status: CommissionStatus,
}

impl CommissionSlot {
    pub(super) fn new(cfg: &AxisConfig) -> Self {
        Self {
            params: CommissionParams::for_axis(cfg),
            running: None,
            status: CommissionStatus::default(),
        }
    }

    pub(super) fn is_active(&self) -> bool {
        self.running.is_some()
    }

    fn set(&mut self, state: CommissionState) {
        if self.status.state != state {
            self.status.state = state;
            self.status.generation = self.status.generation.wrapping_add(1);
        }
    }
}

/// This cycle's commissioning output.
pub(super) struct CommissionOut {
    pub speed_ref_mps: f64,
    pub stage: Stage,
}

impl AxisController {
    /// The axis's commissioning as the console shows it.
    pub fn commission_status(&self) -> &CommissionStatus {
        &self.commission.status
    }

    /// Command 7 (called from the handshake with the checks a move gets).
    pub(super) fn start_commission(
        &mut self,
        shared: &Shared,
        input: &AxisIn,
    ) -> Result<(), FaultCode> {
        self.may_start_motion(shared, input)?;
        let c = Commissioner::start(
            &self.name,
            self.commission.params.clone(),
            shared.now_s,
            input.position_m,
            shared.rope_length_m,
        )
        .map_err(|_| FaultCode::CommissioningFailed)?;
        // A finished move's settle watch must not see the test runs.
        self.planner.mark_disturbed();
        self.target_m = None;
        let progress = c.progress();
        self.commission.running = Some(c);
        self.commission.set(CommissionState::Running(progress));
        let _ = self
            .supervisor
            .check(shared.now_s, input.position_m, 0.0, false);
        Ok(())
    }

    /// End a running sequence with a ramp to 0 (command 2, shutdown, a fault).
    pub(super) fn abort_commission(&mut self, why: Failure) {
        if let Some(c) = self.commission.running.as_mut() {
            c.abort(why);
        }
    }

    /// One cycle of a running sequence; `None` when none runs.
    pub(super) fn commission_step(
        &mut self,
        shared: &Shared,
        events: &mut Vec<Event>,
    ) -> Option<CommissionOut> {
        let c = self.commission.running.as_mut()?;
        let step = c.step(&Sample {
            now_s: shared.now_s,
            position_m: self.last_good_position_m,
            stamp_s: self.last_good_stamp_s,
            rope_length_m: shared.rope_length_m,
            rope_ok: shared.rope_ok,
        });
        let progress = c.progress();
        let ending = c.ending();
        let moving = c.is_moving();
        let stage = if ending == Some(Failure::Stopped) {
            Stage::Stopping
        } else {
            Stage::Commissioning
        };
        match step.event {
            Some(StepEvent::Failed(why)) => {
                events.push(Event::CommissionFailed(why));
                let fault = Fault {
                    code: FaultCode::CommissioningFailed,
                    value: f64::from(why.code()),
                };
                self.latch(shared.now_s, fault, events);
            }
            Some(StepEvent::Finished(report)) => {
                let report: Arc<Report> = Arc::from(report);
                events.push(Event::Commissioned(report.clone()));
                self.commission.set(CommissionState::Finished(report));
            }
            None => {}
        }
        let state = match (ending, moving) {
            (Some(why), true) => CommissionState::Ending { progress, why },
            (Some(why), false) => CommissionState::Failed { progress, why },
            (None, true) => CommissionState::Running(progress),
            (None, false) => self.commission.status.state.clone(),
        };
        if ending.is_some() && !moving {
            if let Some(why) = ending.filter(|w| matches!(w, Failure::Stopped | Failure::Faulted)) {
                events.push(Event::CommissionFailed(why));
            }
        }
        self.commission.set(state);
        if !moving {
            self.commission.running = None;
        }
        Some(CommissionOut {
            speed_ref_mps: step.speed_ref_mps,
            stage,
        })
    }
}
