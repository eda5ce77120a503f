//! The control thread's side of the console: feed the [`Recorder`] and publish.
//!
//! The control thread never waits for the console: the live snapshot is
//! published with `try_lock` (if an HTTP request is copying it right now, this
//! cycle's publish is skipped and the next cycle publishes), and finished moves
//! go through a bounded channel with `try_send` (a full channel drops the
//! move's record and counts it). Nothing here allocates per cycle: the event
//! and axis buffers are preallocated, the snapshot copy reuses its vector.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError, TryLockError};

use tokio::sync::mpsc;

use super::record::{
    AxisCycle, AxisEvent, AxisValues, BrakingPreview, FinishedMove, Learned, LiveSnapshot,
    Recorder, BRAKING_SPEED_FACTORS,
};
use crane_core::control::axis::{command, Event};
use crane_core::control::cycle::status;
use crane_core::control::ControlCycle;
use crane_core::planner::Planner;
use crane_core::registers::{ControllerOutputs, PlcInputs};

/// Finished moves in flight between the control thread and the console.
pub const MOVE_CHANNEL: usize = 32;

/// The live snapshot, shared by the control thread (writer, `try_lock` only)
/// and the HTTP handlers (readers, who copy it out and let go).
#[derive(Debug, Default)]
pub struct LiveCell {
    snapshot: Mutex<LiveSnapshot>,
    /// `controller.cycles` of the published snapshot: readers check it
    /// without the lock (the console renders once per published cycle).
    cycles: AtomicU64,
}

impl LiveCell {
    /// A copy of the last published snapshot.
    pub fn read(&self) -> LiveSnapshot {
        self.snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// The cycle count of the last published snapshot, lock-free.
    pub fn published_cycles(&self) -> u64 {
        self.cycles.load(Ordering::Acquire)
    }

    /// Publish unless a reader holds the lock right now; `false` if skipped.
    pub(crate) fn try_publish(&self, live: &LiveSnapshot) -> bool {
        let done = match self.snapshot.try_lock() {
            Ok(mut g) => {
                live.copy_into(&mut g);
                true
            }
            Err(TryLockError::Poisoned(p)) => {
                live.copy_into(&mut p.into_inner());
                true
            }
            Err(TryLockError::WouldBlock) => false,
        };
        if done {
            self.cycles.store(live.controller.cycles, Ordering::Release);
        }
        done
    }
}

/// Owned by the control loop when the console is enabled.
pub struct Publisher {
    recorder: Recorder,
    cell: Arc<LiveCell>,
    moves: mpsc::Sender<FinishedMove>,
    events: Vec<(usize, AxisEvent)>,
    axes: Vec<AxisCycle>,
    dropped_moves: u64,
    skipped_publishes: u64,
    /// `hoist.rope_length_limits`, m: the braking preview's shortest and longest rope.
    rope_limits_m: (f64, f64),
    /// Guided commissioning's statuses for the console (`None` in unit tests).
    pub commission: Option<super::commission::Feed>,
}

impl Publisher {
    pub fn new(axes: usize, cell: Arc<LiveCell>, moves: mpsc::Sender<FinishedMove>) -> Self {
        Self {
            recorder: Recorder::new(axes),
            cell,
            moves,
            events: Vec::with_capacity(4 * axes.max(1)),
            axes: Vec::with_capacity(axes),
            dropped_moves: 0,
            skipped_publishes: 0,
            rope_limits_m: (1.0, 1.0),
            commission: None,
        }
    }

    /// The rope lengths the braking preview shows besides the table's, m.
    pub fn with_rope_limits(mut self, min_m: f64, max_m: f64) -> Self {
        self.rope_limits_m = (min_m, max_m);
        self
    }

    /// Cycles whose publish was skipped because a reader held the snapshot.
    pub fn skipped_publishes(&self) -> u64 {
        self.skipped_publishes
    }

    /// After a cycle has run and published its registers.
    #[allow(clippy::too_many_arguments)]
    pub fn after_cycle(
        &mut self,
        now_s: f64,
        late_s: f64,
        inputs: &PlcInputs,
        outputs: &ControllerOutputs,
        cycle: &ControlCycle,
        events: &[(usize, Event)],
        cycles: u64,
    ) {
        self.events.clear();
        for (i, e) in events {
            match e {
                Event::Accepted {
                    command: command::MOVE | command::DESTINATION,
                    target_m,
                    ..
                } => self.events.push((
                    *i,
                    AxisEvent::MoveAccepted {
                        target_m: *target_m,
                    },
                )),
                Event::Faulted(f) => self.events.push((*i, AxisEvent::Faulted(f.code))),
                _ => {}
            }
        }
        self.axes.clear();
        for (i, (axis, out)) in cycle.axes().iter().zip(&outputs.axes).enumerate() {
            let position_m = inputs.axes.get(i).map_or(f64::NAN, |a| a.position_m.into());
            self.axes.push(AxisCycle {
                values: AxisValues {
                    position_m,
                    speed_ref_mps: out.speed_ref_mps.into(),
                    stage: out.stage,
                    fault: out.fault,
                    fault_value: out.fault_value.into(),
                    sway_deg: out.sway_deg.into(),
                    remaining_m: out.remaining_m.into(),
                    learned: learned(axis.planner(), self.rope_limits_m),
                },
                moving: axis.is_moving(),
                motion: axis.planner().params().profile(),
                profile: axis.planner().plan().map(|p| p.kind),
            });
        }
        let c = self.recorder.controller_mut();
        c.cycles = cycles;
        c.uptime_s = now_s;
        c.heartbeat = outputs.heartbeat;
        c.status = outputs.status;
        c.plc_alive = outputs.status & status::PLC_ALIVE != 0;
        c.shutting_down = outputs.status & status::SHUTTING_DOWN != 0;
        c.rope_length_m = inputs.rope_length_m.into();
        c.overruns = outputs.overruns;
        c.cycle_max_us = outputs.cycle_max_us;
        c.lateness.record(late_s);
        let rope = c.rope_length_m;

        let moves = &self.moves;
        let dropped = &mut self.dropped_moves;
        self.recorder
            .record_cycle(now_s, rope, &self.axes, &self.events, |m| {
                if moves.try_send(m).is_err() {
                    *dropped += 1;
                    tracing::warn!(
                        dropped = *dropped,
                        "console busy: a finished move's record was dropped"
                    );
                }
            });
        if let Some(f) = self.commission.as_mut() {
            f.observe(cycle);
        }
        if !self.cell.try_publish(self.recorder.live()) {
            self.skipped_publishes += 1;
        }
    }
}

fn learned(p: &Planner, (rope_min_m, rope_max_m): (f64, f64)) -> Learned {
    let v_min = p.params().v_min_mps();
    let speeds_mps = BRAKING_SPEED_FACTORS.map(|k| k * v_min);
    let ropes_m = [
        rope_min_m,
        p.params().braking_table_rope_length_m(),
        rope_max_m,
    ];
    Learned {
        delay_s: p.delay_in_use_s(),
        speed_ratio: p.speed_ratio_in_use(),
        moves: p.learned_moves(),
        braking: BrakingPreview {
            speeds_mps,
            ropes_m,
            distance_m: speeds_mps.map(|v| ropes_m.map(|r| p.braking_distance_in_use_m(v, r))),
            learned: p.braking_learned(),
        },
    }
}
