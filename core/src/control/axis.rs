//! One axis: the command handshake, supervision, fault latching and the
//! planner, driven once per control cycle. Pure: time and measurements in,
//! register values out.
//!
//! Behaviour the PLC engineer relies on (docs/PLC.md repeats it):
//! - A command is taken when `command_seq` changes. The value found at
//!   start-up, and a change that arrives in the very cycle the PLC link comes
//!   up (the first `plc.heartbeat` change after start-up or after a lost
//!   link), are only baselines: command words a PLC re-writes with its first
//!   heartbeat after a daemon restart are never executed. They are
//!   acknowledged with `command_result` = 7 so a PLC waiting for them does not
//!   take them as run. Moves sent while the link is not alive are refused (1).
//! - Every taken command is acknowledged (`command_ack` = its seq) and answered
//!   in `command_result`: 0 accepted, else the fault code of the refusal.
//! - A refused command never changes a moving axis. At standstill a refused
//!   move also latches its code in `fault` (the PLC must see and reset it).
//! - Supervision (positions, rope length) runs while the axis moves; at
//!   standstill inputs are checked when a move is commanded.
//! - Any fault latches, starts a stop (a ramp, never a step) and shows stage 8
//!   until command 3 resets it; a reset is refused (result = the fault code)
//!   while the axis still moves or the cause persists. A fault about an input
//!   (1, 2, 3, 5, 6) starts the planner's sway-free controlled stop, as command
//!   2 does; a fault about the motion itself (11, or a stop predicted past a
//!   limit) ramps straight to 0 at the fault deceleration ([`super::stopping`]).
//! - While the daemon commands the axis (any mode), the laser must follow the
//!   reference's sign and speed ([`super::motion`], fault 11), and the stop
//!   predicted at the fault deceleration must lie within `position_limits`: a
//!   reference that would pass them is held down to the speed that stops at
//!   the limit, and a laser running towards one against the reference latches
//!   fault 3 with the predicted point as its value ([`super::stopping::LimitGuard`]).
//! - Command 4 forgets what the planner learned about this axis (at
//!   standstill; refused with 6 while moving). A move that is disturbed — a
//!   stop, a fault, a refused command or a changed `target` while it runs, a
//!   laser that stops changing — does not teach.
//! - Manual mode (`<axis>.mode` = 1, [`manual`]): the axis follows `manual_speed`
//!   through the joystick follower; mode changes at standstill only.

use super::fault::{Fault, FaultCode};
use super::motion::MotionCheck;
use super::stopping::FaultRamp;
use super::supervision::PositionSupervisor;
use crate::config::AxisConfig;
use crate::contract::CommandResult;
use crate::planner::learn::{LearnError, LearnedState, Lesson};
use crate::planner::manual::{Joystick, ManualParams};
use crate::planner::{sway_period_s, LaserSample, MoveRequest, Planner, SpeedController, Stage};

mod commission;
mod damping;
mod guard;
mod hold;
mod manual;
mod sway;
pub use crate::contract::Mode;
pub use commission::{CommissionState, CommissionStatus};
use guard::StoppingParams;
use hold::Refusal;

/// A laser unchanged this long while the reference asks for motion is taken
/// as stuck for learning (the move will not teach), well before fault 3.
pub const STUCK_LASER_DISTURBS_S: f64 = 0.2;

/// `command_result` after a (re)start (see [`CommandResult::NotRunAfterRestart`]).
pub const RESULT_NOT_RUN_AFTER_RESTART: u16 = CommandResult::NotRunAfterRestart.code();

/// PLC commands (`<axis>.command`), as raw register values.
pub use crate::contract::command;

/// This cycle's PLC-written values for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisIn {
    pub position_m: f64,
    /// When `position_m` arrived, s on `now_s`'s clock, checked by the cycle
    /// ([`super::cycle::position_stamp_s`]): the planner's time sample.
    pub position_stamp_s: f64,
    pub target_m: f64,
    pub command: u16,
    pub command_seq: u16,
    /// `<axis>.mode` as written (0 positioning, 1 manual; anything else is refused).
    pub mode: u16,
    /// `<axis>.manual_speed`, m/s (signed; used in manual mode).
    pub manual_speed_mps: f64,
    /// `<axis>.destination`: the id command 6 takes.
    pub destination: u16,
    /// What the router decided for a command 1 or 6 taken this cycle
    /// ([`super::route`]); not a register.
    pub route: super::routed::Route,
    /// `<axis>.sway_sensor`, m (NaN: no valid reading) and its sample counter.
    pub sway_sensor_m: f64,
    pub sway_sensor_seq: u16,
}

/// What all axes share this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shared {
    pub now_s: f64,
    pub rope_length_m: f64,
    /// Rope length finite and inside the configured range.
    pub rope_ok: bool,
    /// The PLC heartbeat was alive and is now lost (fault 1 on every axis).
    pub plc_lost: bool,
    /// The PLC heartbeat is alive right now (needed to start a move).
    pub plc_alive: bool,
    /// The PLC link came up this cycle (first heartbeat change after start-up
    /// or after it was lost): `command_seq` is re-synchronised, not executed.
    pub plc_link_up: bool,
    /// False during shutdown: new moves are refused (fault code 6).
    pub accept_moves: bool,
}

/// Register values one axis publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisOut {
    pub command_ack: u16,
    pub command_result: u16,
    pub speed_ref_mps: f64,
    pub stage: Stage,
    pub fault: u16,
    pub remaining_m: f64,
    pub sway_deg: f64,
    pub fault_value: f64,
    /// Effective drive delay in use, s.
    pub learned_delay_s: f64,
    /// Measured / commanded speed in use.
    pub learned_speed_ratio: f64,
    pub learned_moves: u16,
}

/// A change worth one log line (the shell logs these; nothing per cycle).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Accepted {
        seq: u16,
        command: u16,
        target_m: f64,
    },
    Rejected {
        seq: u16,
        command: u16,
        code: FaultCode,
    },
    /// Refused with a result that is no fault (9 no clear path, 10 unknown
    /// destination): nothing moved, nothing latched.
    Refused {
        seq: u16,
        command: u16,
        result: CommandResult,
    },
    Faulted(Fault),
    Arrived {
        error_m: f64,
    },
    /// A completed move taught something: log it, persist `state`.
    Learned {
        lesson: Lesson,
        state: LearnedState,
    },
    /// Command 4 forgot everything learned: persist `state` (the empty one).
    Forgotten {
        state: LearnedState,
    },
    /// Guided commissioning measured every run: write the snippet.
    Commissioned(std::sync::Arc<crate::commission::Report>),
    /// Guided commissioning ended without a snippet.
    CommissionFailed(crate::commission::Failure),
}

#[derive(Debug, Clone)]
pub struct AxisController {
    name: String,
    limits_m: (f64, f64),
    planner: Planner,
    supervisor: PositionSupervisor,
    last_seq: Option<u16>,
    ack: u16,
    result: u16,
    fault: Option<Fault>,
    target_m: Option<f64>,
    last_good_position_m: f64,
    /// The stamp of `last_good_position_m`, s.
    last_good_stamp_s: f64,
    last_good_rope_m: f64,
    last_ref_mps: f64,
    last_stage: Stage,
    mode: Mode,
    /// The manual-mode follower (`None` only if the config could not build one).
    joystick: Option<Joystick>,
    /// Direction and runaway supervision.
    motion: MotionCheck,
    /// The ramp to 0 after a fault, while it runs.
    fault_ramp: Option<FaultRamp>,
    /// What the fault ramp and the limit guard need of the config.
    stopping: StoppingParams,
    /// Guided commissioning (command 7).
    commission: commission::CommissionSlot,
    /// An accepted move held for a protected zone (stage 12): its target, m.
    held_target_m: Option<f64>,
    /// `<axis>.target` as it was when the move was accepted (command 6 moves
    /// to the destination, not to this register; a change still disturbs).
    target_register_m: f64,
    /// The sway estimate, the start refusal and damping (command 5).
    sway: sway::AxisSway,
}

impl AxisController {
    /// `cycle_s` is the control cycle (the supervision's sampling slack).
    /// `learning_enabled` is `learning.enabled`; `max_rope_m` the longest accepted rope
    /// length (sizes the manual shaper's history).
    pub fn new(
        cfg: &AxisConfig,
        initial_rope_length_m: f64,
        max_rope_m: f64,
        cycle_s: f64,
        learning_enabled: bool,
    ) -> Self {
        let p = &cfg.planner;
        let manual = ManualParams {
            v_max_mps: p.v_max_mps(),
            accel_mps2: p
                .a_max_mps2()
                .unwrap_or(p.v_max_mps() / sway_period_s(p.braking_table_rope_length_m())),
            limits_m: (cfg.position_min_m, cfg.position_max_m),
            delay_s: p.dead_time_s(),
        };
        Self {
            name: cfg.name.clone(),
            limits_m: (cfg.position_min_m, cfg.position_max_m),
            planner: {
                let mut planner = Planner::new(p.clone());
                planner.set_learning_enabled(learning_enabled);
                planner
            },
            supervisor: PositionSupervisor::new(
                (cfg.position_min_m, cfg.position_max_m),
                p.v_max_mps(),
                p.v_min_mps(),
                cfg.position_noise_m,
                cfg.position_frozen_timeout.as_secs_f64(),
                (2.0 * cycle_s).max(super::supervision::MIN_SAMPLE_SLACK_S),
            ),
            last_seq: None,
            ack: 0,
            result: CommandResult::ACCEPTED,
            fault: None,
            target_m: None,
            last_good_position_m: 0.0,
            last_good_stamp_s: 0.0,
            last_good_rope_m: initial_rope_length_m,
            last_ref_mps: 0.0,
            last_stage: Stage::Idle,
            mode: Mode::default(),
            joystick: Joystick::new(manual, initial_rope_length_m, max_rope_m, 0.5 * cycle_s),
            motion: MotionCheck::new(p.v_min_mps(), p.dead_time_s(), cfg.position_noise_m),
            fault_ramp: None,
            stopping: StoppingParams {
                decel_mps2: cfg.fault_decel_mps2,
                v_max_mps: p.v_max_mps(),
                v_min_mps: p.v_min_mps(),
                a_max_mps2: p.a_max_mps2(),
            },
            commission: commission::CommissionSlot::new(cfg),
            held_target_m: None,
            target_register_m: f64::NAN,
            sway: sway::AxisSway::new(cfg, initial_rope_length_m, cycle_s),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The planner (read-only: plan, sway, learned values for diagnostics).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// True while the reference is (or may become) non-zero.
    pub fn is_moving(&self) -> bool {
        self.planner.stage().is_moving()
            || self.manual_moving()
            || self.commission.is_active()
            || self.fault_ramp.is_some()
            || self.held_target_m.is_some()
            || self.damping_active()
    }

    /// What the planner has learned (to persist).
    pub fn learned_state(&self) -> LearnedState {
        self.planner.learned_state()
    }

    /// Load a persisted state (start-up, at standstill). Refused whole when implausible.
    pub fn restore_learned(&mut self, s: LearnedState) -> Result<(), LearnError> {
        self.planner.restore_learned(s)
    }

    /// Begin a controlled stop without a fault (shutdown).
    pub fn stop(&mut self, now_s: f64) {
        self.held_target_m = None;
        self.stop_damping(now_s, false);
        self.planner.stop(now_s);
        self.abort_commission(crate::commission::Failure::Stopped);
        if let Some(j) = self.joystick.as_mut() {
            j.release();
        }
    }

    /// One control cycle. `events` collects what is worth logging.
    pub fn step(&mut self, shared: &Shared, input: &AxisIn, events: &mut Vec<Event>) -> AxisOut {
        let now_s = shared.now_s;
        let moving = self.is_moving();

        // Supervision first: a bad measurement stops the axis before anything else.
        if moving && self.fault.is_none() {
            let check = if shared.plc_lost {
                Err(Fault {
                    code: FaultCode::HeartbeatLost,
                    value: f64::NAN,
                })
            } else if !shared.rope_ok {
                Err(Fault {
                    code: FaultCode::RopeLength,
                    value: shared.rope_length_m,
                })
            } else {
                self.supervisor
                    .check(now_s, input.position_m, self.last_ref_mps, true)
            };
            if let Err(f) = check {
                self.latch(now_s, f, events);
            }
        } else if !moving {
            let _ = self.supervisor.check(now_s, input.position_m, 0.0, false);
        }
        if shared.plc_lost && self.fault.is_none() {
            self.latch(
                now_s,
                Fault {
                    code: FaultCode::HeartbeatLost,
                    value: f64::NAN,
                },
                events,
            );
        }
        if self.supervisor.in_range(input.position_m) {
            self.last_good_position_m = input.position_m;
            self.last_good_stamp_s = input.position_stamp_s;
        }
        if shared.rope_ok {
            self.last_good_rope_m = shared.rope_length_m;
        }

        self.take_command(shared, input, events);
        self.update_mode(shared, input, events);

        if self.is_moving() {
            // The PLC changed its mind (target register no longer what was
            // accepted), or the laser stopped changing: not a move to learn from.
            let target_changed = self.target_m.is_some()
                && self.target_register_m.to_bits() != input.target_m.to_bits();
            if target_changed || self.supervisor.frozen_s(now_s) > STUCK_LASER_DISTURBS_S {
                self.planner.mark_disturbed();
            }
        }

        let laser = LaserSample {
            position_m: self.last_good_position_m,
            stamp_s: self.last_good_stamp_s,
        };
        self.hand_over_measured_sway(now_s);
        let mut out = self
            .planner
            .step_sampled(now_s, laser, self.last_good_rope_m);
        if self.mode == Mode::Manual {
            if let Some(m) = self.manual_step(shared, input, events) {
                out.speed_ref_mps = m.speed_ref_mps;
                out.stage = m.stage;
                out.sway_rad = m.sway_rad;
                out.remaining_m = 0.0;
            }
        }
        if let Some(c) = self.commission_step(shared, events) {
            out.speed_ref_mps = c.speed_ref_mps;
            out.stage = c.stage;
        }
        if self.held_target_m.is_some() {
            out.speed_ref_mps = 0.0;
            out.stage = Stage::Waiting;
        }
        self.apply_damping(shared, input, &mut out);
        if self.fault.is_none() && self.is_moving() {
            out.speed_ref_mps = self.supervise_motion(now_s, input, out.speed_ref_mps, events);
        } else if !self.is_moving() {
            self.motion.reset();
        }
        if let Some(ramp) = self.fault_ramp {
            out.speed_ref_mps = ramp.speed_at(now_s);
            if ramp.is_done(now_s) {
                self.fault_ramp = None;
            }
        }
        if let Some(lesson) = self.planner.take_lesson() {
            events.push(Event::Learned {
                lesson,
                state: self.planner.learned_state(),
            });
        }
        if out.stage == Stage::Arrived && self.last_stage != Stage::Arrived {
            events.push(Event::Arrived {
                error_m: out.remaining_m,
            });
        }
        self.last_stage = out.stage;
        self.last_ref_mps = out.speed_ref_mps;
        self.observe_sway(now_s, out.speed_ref_mps, input);

        let remaining_m = if self.mode == Mode::Manual || self.commission.is_active() {
            0.0
        } else {
            self.target_m.unwrap_or(input.target_m) - self.last_good_position_m
        };
        AxisOut {
            command_ack: self.ack,
            command_result: self.result,
            speed_ref_mps: finite_or_zero(out.speed_ref_mps),
            stage: if self.fault.is_some() {
                Stage::Faulted
            } else {
                out.stage
            },
            fault: self.fault.map_or(0, |f| f.code.code()),
            remaining_m: finite_or_zero(remaining_m),
            sway_deg: finite_or_zero(self.sway.est.swing().theta_rad.to_degrees()),
            fault_value: finite_or_zero(self.fault.map_or(0.0, |f| f.value)),
            learned_delay_s: finite_or_zero(self.planner.delay_in_use_s()),
            learned_speed_ratio: finite_or_zero(self.planner.speed_ratio_in_use()),
            learned_moves: self.planner.learned_moves(),
        }
    }

    fn latch(&mut self, now_s: f64, fault: Fault, events: &mut Vec<Event>) {
        if self.fault.is_none() {
            self.fault = Some(fault);
            self.held_target_m = None;
            self.planner.mark_disturbed();
            self.stop_damping(now_s, true);
            self.planner.stop(now_s);
            if let Some(j) = self.joystick.as_mut() {
                j.release();
            }
            self.abort_commission(crate::commission::Failure::Faulted);
            events.push(Event::Faulted(fault));
        }
    }

    fn take_command(&mut self, shared: &Shared, input: &AxisIn, events: &mut Vec<Event>) {
        let seq = input.command_seq;
        let resync = shared.plc_link_up && self.last_seq != Some(seq);
        let Some(last) = self.last_seq.filter(|_| !resync) else {
            // Baseline: the first cycle after start-up, and a `command_seq` that
            // changes in the very cycle the PLC link comes up (a PLC re-writing
            // its whole block, stale command words included, after a daemon
            // restart). Acknowledged as "not run", never executed.
            self.last_seq = Some(seq);
            self.ack = seq;
            self.result = RESULT_NOT_RUN_AFTER_RESTART;
            return;
        };
        if seq == last {
            return;
        }
        self.last_seq = Some(seq);
        self.ack = seq;
        let verdict = self.decide(shared, input);
        match verdict {
            Ok(()) => {
                self.result = CommandResult::Accepted.code();
                events.push(Event::Accepted {
                    seq,
                    command: input.command,
                    target_m: match input.command {
                        command::MOVE | command::DESTINATION => {
                            self.target_m.unwrap_or(input.target_m)
                        }
                        _ => input.target_m,
                    },
                });
                if input.command == command::FORGET {
                    events.push(Event::Forgotten {
                        state: self.planner.learned_state(),
                    });
                }
            }
            Err(Refusal::Result(result)) => {
                // Nothing moved and nothing latches (9, 10): the PLC picks
                // another destination or clears the way.
                self.result = result.code();
                events.push(Event::Refused {
                    seq,
                    command: input.command,
                    result,
                });
            }
            Err(Refusal::Fault(code)) => {
                if self.is_moving() {
                    // E.g. a new move while this one runs: the PLC wanted
                    // something else, so this move does not teach.
                    self.planner.mark_disturbed();
                }
                self.result = code.code();
                events.push(Event::Rejected {
                    seq,
                    command: input.command,
                    code,
                });
                let value = if code == FaultCode::NotAllowed {
                    f64::from(input.command)
                } else if code == FaultCode::TargetOutOfLimits {
                    input.target_m
                } else if code == FaultCode::RopeLength {
                    shared.rope_length_m
                } else if code == FaultCode::SwayTooLarge {
                    self.sway_amplitude_rad().to_degrees()
                } else if code == FaultCode::CommissioningFailed {
                    f64::from(crate::commission::Failure::NoRoom.code())
                } else {
                    input.position_m
                };
                if !self.is_moving() && self.fault.is_none() {
                    self.latch(shared.now_s, Fault { code, value }, events);
                }
            }
        }
    }

    /// Execute the command if allowed; `Err` leaves the axis as it was.
    fn decide(&mut self, shared: &Shared, input: &AxisIn) -> Result<(), Refusal> {
        let now_s = shared.now_s;
        match input.command {
            command::NONE => Ok(()),
            command::STOP => {
                self.stop(now_s);
                Ok(())
            }
            command::RESET => Ok(self.reset(shared, input)?),
            command::FORGET => {
                if self.is_moving() {
                    return Err(FaultCode::NotAllowed.into());
                }
                self.planner
                    .forget_learned()
                    .map_err(|_| FaultCode::NotAllowed)?;
                Ok(())
            }
            command::MOVE | command::DESTINATION => self.start_routed(shared, input),
            command::COMMISSION => Ok(self.start_commission(shared, input)?),
            command::DAMP_SWAY => Ok(self.damp_command(shared, input)?),
            _ => Err(FaultCode::NotAllowed.into()),
        }
    }

    fn reset(&mut self, shared: &Shared, input: &AxisIn) -> Result<(), FaultCode> {
        let Some(fault) = self.fault else {
            return Ok(());
        };
        if self.is_moving() {
            return Err(fault.code);
        }
        let cause_present = match fault.code {
            FaultCode::HeartbeatLost => !shared.plc_alive,
            FaultCode::RopeLength => !shared.rope_ok,
            FaultCode::PositionImplausible
            | FaultCode::PositionStale
            | FaultCode::MotionAgainstReference => !self.supervisor.in_range(input.position_m),
            FaultCode::TargetOutOfLimits
            | FaultCode::NotAllowed
            | FaultCode::SwayTooLarge
            | FaultCode::CommissioningFailed => false,
        };
        if cause_present {
            return Err(fault.code);
        }
        self.fault = None;
        self.target_m = None;
        Ok(())
    }
}

pub(super) fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}
