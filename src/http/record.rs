//! Move records and live figures, built on the control thread. Pure: time and
//! this cycle's values in, a [`LiveSnapshot`] and (once per move) a
//! [`FinishedMove`] out.
//!
//! No per-cycle allocation: every axis has a trace buffer preallocated for
//! [`TRACE_CAPACITY`] cycles; a move longer than that keeps its first
//! [`TRACE_CAPACITY`] samples and is marked `trace_truncated`. The one
//! allocation per move is the copy of the trace handed to the console.
//!
//! A move record starts when a move command (1) is accepted and its motion ends
//! when the planner stops commanding motion (arrived, stopped or faulted). The
//! record goes on for [`SETTLE_S`] so the drive's delay and lag have passed,
//! then the move is finished: `error_m` = target − the mean laser position of
//! the last [`ERROR_SAMPLES`] cycles; `residual_sway_deg` = the amplitude of the
//! model sway estimate, `sqrt(θ² + (θ'/ω)²)`, at that instant. A new move
//! accepted during the settle window finishes the previous record at once.
//!
//! The result is the one the move had when its motion ended: a fault latched
//! in the settle window after an arrival (the PLC's heartbeat lapsing once the
//! crane stands, say) is counted for the axis but does not turn the arrived
//! move into a faulted one — the move was not affected by it.

use crane_core::control::FaultCode;
use crane_core::planner::{MotionProfile, ProfileKind, Stage, G_MPS2};

/// Cycles of trace kept per move (5 min at 10 ms).
pub const TRACE_CAPACITY: usize = 30_000;
/// Time a record goes on after the motion ended, s.
pub const SETTLE_S: f64 = 1.5;
/// Cycles averaged for the final error.
pub const ERROR_SAMPLES: usize = 10;
/// Fault codes counted per axis (index = code; 0 unused): one past the highest code.
pub const FAULT_CODES: usize = 13;

/// Upper bounds of the cycle-lateness histogram buckets, s (`+Inf` implied).
pub const LATENESS_BUCKETS_S: [f64; 11] = [
    50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3, 50e-3, 100e-3,
];

/// One cycle of a move's trace.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceSample {
    /// Since the move was accepted, s.
    pub t_s: f32,
    /// The laser position the PLC wrote, m.
    pub position_m: f32,
    pub speed_ref_mps: f32,
    /// Model sway estimate, degrees.
    pub sway_deg: f32,
    pub stage: u16,
}

/// How a move ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveResult {
    Arrived,
    /// Stopped by command 2 or shutdown, no fault.
    Stopped,
    Faulted(FaultCode),
}

impl MoveResult {
    pub fn label(self) -> String {
        match self {
            Self::Arrived => "arrived".into(),
            Self::Stopped => "stopped".into(),
            Self::Faulted(c) => format!("fault {}", c.code()),
        }
    }
}

/// A finished move, handed to the console once.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedMove {
    /// 1, 2, … over all axes since start.
    pub id: u64,
    pub axis: usize,
    /// Daemon uptime when the move was accepted / its motion ended, s.
    pub start_s: f64,
    pub end_s: f64,
    pub from_m: f64,
    pub to_m: f64,
    /// target − laser position at standstill, m.
    pub error_m: f64,
    /// From acceptance to the end of motion, s.
    pub duration_s: f64,
    pub max_sway_deg: f64,
    pub residual_sway_deg: f64,
    /// The axis's motion profile when the move was accepted.
    pub motion: MotionProfile,
    /// The paper profile's plan shape (full, creep only, short).
    pub profile: Option<ProfileKind>,
    pub result: MoveResult,
    pub trace: Vec<TraceSample>,
    pub trace_truncated: bool,
}

/// The figures of an axis's last finished move (for the gauges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LastMove {
    pub id: u64,
    pub error_m: f64,
    pub duration_s: f64,
    pub max_sway_deg: f64,
    pub residual_sway_deg: f64,
}

/// Learned values the planner uses now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Learned {
    /// Drive delay compensated at the 2→3 switch, s.
    pub delay_s: f64,
    /// Measured/commanded speed ratio of the 2→3 switch.
    pub speed_ratio: f64,
    /// Moves the learned values come from.
    pub moves: u16,
    pub braking: BrakingPreview,
}

/// The speeds of [`BrakingPreview`], × v_min.
pub const BRAKING_SPEED_FACTORS: [f64; 3] = [1.0, 1.25, 1.5];

/// Braking distances as the next move would use them (`crane-planner learned
/// show` has more points): v_min × [`BRAKING_SPEED_FACTORS`] at the shortest,
/// the table's and the longest rope length.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakingPreview {
    pub speeds_mps: [f64; 3],
    pub ropes_m: [f64; 3],
    /// `[speed][rope]`, m.
    pub distance_m: [[f64; 3]; 3],
    /// The learned braking model is in use (else the configured table).
    pub learned: bool,
}

/// What the control cycle published for one axis: the registers' values as the
/// console shows them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisValues {
    pub position_m: f64,
    pub speed_ref_mps: f64,
    pub stage: u16,
    pub fault: u16,
    pub fault_value: f64,
    pub sway_deg: f64,
    pub remaining_m: f64,
    pub learned: Learned,
}

/// One axis, as of the last cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisLive {
    /// The last cycle's values.
    pub values: AxisValues,
    /// Target of the current or last move (NaN before the first).
    pub target_m: f64,
    pub moves_total: u64,
    pub faults_total: [u64; FAULT_CODES],
    pub last_move: Option<LastMove>,
    /// Daemon uptime when the learned values last changed in this run (a
    /// lesson or command 4), s; `None`: not since the start.
    pub learned_changed_s: Option<f64>,
}

/// Cycle lateness as Prometheus buckets (counts per bucket, not cumulative).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Lateness {
    pub counts: [u64; LATENESS_BUCKETS_S.len() + 1],
    pub sum_s: f64,
    pub count: u64,
}

impl Lateness {
    pub fn record(&mut self, late_s: f64) {
        let i = LATENESS_BUCKETS_S
            .iter()
            .position(|&b| late_s <= b)
            .unwrap_or(LATENESS_BUCKETS_S.len());
        self.counts[i] += 1;
        self.sum_s += late_s;
        self.count += 1;
    }

    /// `(upper bound, count in this bucket)`, `+Inf` last (the encoder sums).
    pub fn buckets(&self) -> Vec<(f64, u64)> {
        LATENESS_BUCKETS_S
            .iter()
            .copied()
            .chain(std::iter::once(f64::INFINITY))
            .zip(self.counts)
            .collect()
    }
}

/// The controller-wide live figures.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerLive {
    pub cycles: u64,
    pub uptime_s: f64,
    pub heartbeat: u16,
    pub status: u16,
    pub plc_alive: bool,
    pub shutting_down: bool,
    pub rope_length_m: f64,
    pub overruns: u32,
    pub cycle_max_us: u32,
    pub lateness: Lateness,
}

/// Everything the console shows live, copied out once per cycle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LiveSnapshot {
    pub controller: ControllerLive,
    pub axes: Vec<AxisLive>,
}

impl LiveSnapshot {
    /// Copy `self` into `dst`; no allocation once `dst` has room for the axes.
    pub fn copy_into(&self, dst: &mut LiveSnapshot) {
        dst.controller = self.controller;
        dst.axes.clear();
        dst.axes.extend_from_slice(&self.axes);
    }
}

/// This cycle's values of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisCycle {
    pub values: AxisValues,
    /// The planner commands (or may command) motion.
    pub moving: bool,
    /// The axis's motion profile (`[axes.X] profile`).
    pub motion: MotionProfile,
    /// The plan of the current or last move.
    pub profile: Option<ProfileKind>,
}

/// What happened to one axis this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisEvent {
    MoveAccepted { target_m: f64 },
    Faulted(FaultCode),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Moving,
    /// Motion ended at this uptime, s.
    Settling {
        end_s: f64,
    },
}

#[derive(Debug, Clone)]
struct Open {
    id: u64,
    start_s: f64,
    from_m: f64,
    to_m: f64,
    phase: Phase,
    max_sway_deg: f64,
    fault: Option<FaultCode>,
    end_stage: u16,
    motion: MotionProfile,
    profile: Option<ProfileKind>,
    truncated: bool,
}

#[derive(Debug, Clone)]
struct AxisRecorder {
    live: AxisLive,
    open: Option<Open>,
    trace: Vec<TraceSample>,
    /// `learned.moves` of the last cycle (`None` before the first).
    learned_moves: Option<u16>,
}

/// Per-axis move recording plus the live snapshot.
#[derive(Debug, Clone)]
pub struct Recorder {
    axes: Vec<AxisRecorder>,
    next_id: u64,
    live: LiveSnapshot,
    /// Last good rope length, m (for ω of the residual sway).
    rope_length_m: f64,
}

impl Recorder {
    pub fn new(axes: usize) -> Self {
        Self {
            axes: (0..axes)
                .map(|_| AxisRecorder {
                    live: AxisLive {
                        target_m: f64::NAN,
                        ..AxisLive::default()
                    },
                    open: None,
                    trace: Vec::with_capacity(TRACE_CAPACITY),
                    learned_moves: None,
                })
                .collect(),
            next_id: 1,
            live: LiveSnapshot {
                axes: vec![AxisLive::default(); axes],
                ..LiveSnapshot::default()
            },
            rope_length_m: 1.0,
        }
    }

    /// The controller-wide part of the snapshot, set by the shell each cycle.
    pub fn controller_mut(&mut self) -> &mut ControllerLive {
        &mut self.live.controller
    }

    pub fn live(&self) -> &LiveSnapshot {
        &self.live
    }

    /// Record one cycle at daemon uptime `now_s`; the rope length is for the
    /// residual sway. Calls `finished` for every move that finishes.
    pub fn record_cycle(
        &mut self,
        now_s: f64,
        rope_length_m: f64,
        axes: &[AxisCycle],
        events: &[(usize, AxisEvent)],
        mut finished: impl FnMut(FinishedMove),
    ) {
        if rope_length_m.is_finite() && rope_length_m > 0.0 {
            self.rope_length_m = rope_length_m;
        }
        let omega = (G_MPS2 / self.rope_length_m).sqrt();
        for &(i, e) in events {
            if let AxisEvent::Faulted(code) = e {
                if let Some(a) = self.axes.get_mut(i) {
                    let slot = usize::from(code.code()).min(FAULT_CODES - 1);
                    a.live.faults_total[slot] += 1;
                    // Only while the motion lasts (this cycle's end of motion
                    // included: the fault may be what ended it).
                    if let Some(open) = a.open.as_mut().filter(|o| o.phase == Phase::Moving) {
                        open.fault.get_or_insert(code);
                    }
                }
            }
        }
        for (i, (a, c)) in self.axes.iter_mut().zip(axes).enumerate() {
            let accepted = events.iter().find_map(|&(j, e)| match e {
                AxisEvent::MoveAccepted { target_m } if j == i => Some(target_m),
                _ => None,
            });
            if let Some(target_m) = accepted {
                if let Some(mut m) = a.finish(now_s, omega) {
                    m.axis = i;
                    finished(m);
                }
                a.trace.clear();
                a.live.target_m = target_m;
                a.open = Some(Open {
                    id: self.next_id,
                    start_s: now_s,
                    from_m: c.values.position_m,
                    to_m: target_m,
                    phase: Phase::Moving,
                    max_sway_deg: 0.0,
                    fault: None,
                    end_stage: c.values.stage,
                    motion: c.motion,
                    profile: c.profile,
                    truncated: false,
                });
                self.next_id += 1;
            }
            a.live.values = c.values;
            let moves = c.values.learned.moves;
            if a.learned_moves.is_some_and(|m| m != moves) {
                a.live.learned_changed_s = Some(now_s);
            }
            a.learned_moves = Some(moves);
            if let Some(mut m) = a.step(now_s, c, omega) {
                m.axis = i;
                finished(m);
            }
            if let Some(slot) = self.live.axes.get_mut(i) {
                *slot = a.live;
            }
        }
    }
}

impl AxisRecorder {
    /// Add this cycle to the open record; `Some` when it finished now.
    fn step(&mut self, now_s: f64, c: &AxisCycle, omega: f64) -> Option<FinishedMove> {
        let open = self.open.as_mut()?;
        if open.profile.is_none() {
            open.profile = c.profile;
        }
        let sample = TraceSample {
            t_s: (now_s - open.start_s) as f32,
            position_m: c.values.position_m as f32,
            speed_ref_mps: c.values.speed_ref_mps as f32,
            sway_deg: c.values.sway_deg as f32,
            stage: c.values.stage,
        };
        if self.trace.len() < TRACE_CAPACITY {
            self.trace.push(sample);
        } else {
            open.truncated = true;
        }
        if c.values.sway_deg.is_finite() {
            open.max_sway_deg = open.max_sway_deg.max(c.values.sway_deg.abs());
        }
        let phase = open.phase;
        match phase {
            Phase::Moving if !c.moving => {
                open.phase = Phase::Settling { end_s: now_s };
                open.end_stage = c.values.stage;
                None
            }
            Phase::Settling { end_s } if now_s - end_s >= SETTLE_S => self.finish(now_s, omega),
            _ => None,
        }
    }

    /// Close the open record (if any) now.
    fn finish(&mut self, now_s: f64, omega: f64) -> Option<FinishedMove> {
        let open = self.open.take()?;
        let end_s = match open.phase {
            Phase::Settling { end_s } => end_s,
            Phase::Moving => now_s,
        };
        let tail = &self.trace[self.trace.len().saturating_sub(ERROR_SAMPLES)..];
        let (sum, n) = tail
            .iter()
            .map(|s| f64::from(s.position_m))
            .filter(|p| p.is_finite())
            .fold((0.0, 0u32), |(s, n), p| (s + p, n + 1));
        let error_m = if n > 0 {
            open.to_m - sum / f64::from(n)
        } else {
            f64::NAN
        };
        let residual_sway_deg = match self.trace.as_slice() {
            [.., a, b] if b.t_s > a.t_s => {
                let theta = f64::from(b.sway_deg);
                let rate = (theta - f64::from(a.sway_deg)) / f64::from(b.t_s - a.t_s);
                (theta * theta + (rate / omega).powi(2)).sqrt()
            }
            [.., b] => f64::from(b.sway_deg).abs(),
            [] => f64::NAN,
        };
        let result = match open.fault {
            Some(code) => MoveResult::Faulted(code),
            None if open.end_stage == Stage::Arrived.code() => MoveResult::Arrived,
            None => MoveResult::Stopped,
        };
        let duration_s = end_s - open.start_s;
        self.live.moves_total += 1;
        self.live.last_move = Some(LastMove {
            id: open.id,
            error_m,
            duration_s,
            max_sway_deg: open.max_sway_deg,
            residual_sway_deg,
        });
        Some(FinishedMove {
            id: open.id,
            axis: 0,
            start_s: open.start_s,
            end_s,
            from_m: open.from_m,
            to_m: open.to_m,
            error_m,
            duration_s,
            max_sway_deg: open.max_sway_deg,
            residual_sway_deg,
            motion: open.motion,
            profile: open.profile,
            result,
            trace: self.trace.clone(),
            trace_truncated: open.truncated,
        })
    }
}

#[cfg(test)]
#[path = "record_tests.rs"]
mod tests;
