//! Manual mode on one axis (`<axis>.mode` = 1): the mode switch and the joystick
//! follower's place in the axis cycle. The rules (docs/PLC.md, "Manual mode"):
//! - `<axis>.mode` is read every cycle; a change is taken only at standstill (no
//!   positioning move running, the manual reference at rest). Until then the axis
//!   goes on in the old mode. A value other than 0 and 1 latches fault 6 (value = the
//!   mode) with a controlled stop, and is not taken.
//! - Entering or leaving manual mode, command 2, a latched fault, a lost or not yet
//!   alive PLC link and a shutdown *release* the joystick: the reference ramps to 0
//!   sway-free, and `manual_speed` counts as 0 until it has read 0 (the operator lets
//!   go) — a joystick held through a fault or a mode switch never starts the crane.
//! - In manual mode command 1 is refused with 6 (latched at standstill, as any refused
//!   move); commands 2, 3 and 4 and every fault work as in positioning.
//! - A deflected joystick at standstill with an input the axis cannot move on latches
//!   the fault a move would get: rope length bad (5), position out of range or not
//!   finite (3); `manual_speed` not finite latches 6 (its value shown as 0).
//! - Supervision runs while the manual reference is non-zero, as during a move.

use super::{AxisController, AxisIn, Event, Shared};
use crate::contract::Mode;
use crate::control::fault::{Fault, FaultCode};
use crate::planner::manual::ZERO_REQUEST_MPS;
use crate::planner::Stage;

/// This cycle's manual output.
pub(super) struct ManualOut {
    pub speed_ref_mps: f64,
    pub stage: Stage,
    pub sway_rad: f64,
}

impl AxisController {
    /// The mode in effect.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// True while the manual reference is or will become non-zero.
    pub(super) fn manual_moving(&self) -> bool {
        self.joystick.as_ref().is_some_and(|j| j.is_moving())
    }

    /// Take a requested mode change (at standstill only); latch 6 on a bad value.
    pub(super) fn update_mode(&mut self, shared: &Shared, input: &AxisIn, events: &mut Vec<Event>) {
        let Some(requested) = Mode::from_code(input.mode) else {
            self.refuse_mode(shared.now_s, input.mode, events);
            return;
        };
        if requested == self.mode || self.is_moving() {
            return;
        }
        if requested == Mode::Manual && self.joystick.is_none() {
            // Cannot happen with a validated config; refuse rather than guess.
            self.refuse_mode(shared.now_s, input.mode, events);
            return;
        }
        // A finished positioning move's settle watch must not see manual motion.
        self.planner.mark_disturbed();
        if let Some(j) = self.joystick.as_mut() {
            j.release();
        }
        self.mode = requested;
    }

    /// A mode that cannot be taken: fault 6 with the mode as its value (`latch` keeps
    /// a fault already latched).
    fn refuse_mode(&mut self, now_s: f64, mode: u16, events: &mut Vec<Event>) {
        let fault = Fault {
            code: FaultCode::NotAllowed,
            value: f64::from(mode),
        };
        self.latch(now_s, fault, events);
    }

    /// One manual cycle (mode is manual): release when the axis may not follow the
    /// joystick, latch the fault a deflected joystick at standstill earns, then step.
    pub(super) fn manual_step(
        &mut self,
        shared: &Shared,
        input: &AxisIn,
        events: &mut Vec<Event>,
    ) -> Option<ManualOut> {
        let request = input.manual_speed_mps;
        let deflected = !(request.is_finite() && request.abs() < ZERO_REQUEST_MPS);
        let standstill = !self.is_moving();
        let held_off = self.joystick.as_ref().is_none_or(|j| j.is_held_off());
        if self.fault.is_none() && (!request.is_finite() || (deflected && !held_off)) {
            let fault = if !request.is_finite() {
                Some(Fault {
                    code: FaultCode::NotAllowed,
                    value: f64::NAN,
                })
            } else if standstill && !shared.rope_ok {
                Some(Fault {
                    code: FaultCode::RopeLength,
                    value: shared.rope_length_m,
                })
            } else if standstill && !self.supervisor.in_range(input.position_m) {
                Some(Fault {
                    code: FaultCode::PositionStale,
                    value: input.position_m,
                })
            } else {
                None
            };
            if let Some(f) = fault {
                self.latch(shared.now_s, f, events);
            }
        }
        let may_follow = self.fault.is_none() && shared.plc_alive && shared.accept_moves;
        let position_m = self.last_good_position_m;
        let rope_m = self.last_good_rope_m;
        let j = self.joystick.as_mut()?;
        if !may_follow {
            j.release();
        }
        let out = j.step(shared.now_s, request, position_m, rope_m);
        let stage = if j.is_held_off() && out.moving {
            Stage::Stopping
        } else {
            Stage::Manual
        };
        Some(ManualOut {
            speed_ref_mps: out.speed_ref_mps,
            stage,
            sway_rad: j.sway_rad(),
        })
    }
}
