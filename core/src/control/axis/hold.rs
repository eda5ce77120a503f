//! Commands 1 and 6 as the router decided them ([`crate::control::route`]):
//! go now, be held (stage 12) until another axis has taken the load past a
//! protected zone, or be refused with a result that is no fault (9, 10).
//! A held move counts as moving: a new move is refused with 6, command 2
//! drops it (stage 0 at once: nothing was moving), a fault drops it. Also
//! what every start needs (`may_start_motion`, `start_move_now`).

use super::{AxisController, AxisIn, Mode, MoveRequest, Shared};
use crate::contract::{command, CommandResult};
use crate::control::fault::FaultCode;
use crate::control::routed::Route;
use crate::planner::SpeedController;

/// Why a command was not executed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Refusal {
    /// A fault code (latched at standstill, as every refused move).
    Fault(FaultCode),
    /// A result only (9, 10): nothing latches.
    Result(CommandResult),
}

impl From<FaultCode> for Refusal {
    fn from(c: FaultCode) -> Self {
        Refusal::Fault(c)
    }
}

impl AxisController {
    /// True if this cycle's `command_seq` will be taken as a command (not a
    /// baseline after start-up or a link coming up, not unchanged).
    pub fn takes_command(&self, shared: &Shared, input: &AxisIn) -> bool {
        let seq = input.command_seq;
        let resync = shared.plc_link_up && self.last_seq != Some(seq);
        !resync && self.last_seq.is_some_and(|last| last != seq)
    }

    /// Where a positioning move under way (running or held) ends, m.
    pub fn path_end_m(&self) -> Option<f64> {
        let positioning = self.planner.stage().is_moving() || self.held_target_m.is_some();
        positioning
            .then_some(self.held_target_m.or(self.target_m))
            .flatten()
    }

    /// In manual mode, the joystick's soft limits: `position_limits` narrowed
    /// to `zone_limits_m` (a protected zone's edges), or restored with `None`.
    pub fn set_zone_limits(&mut self, zone_limits_m: Option<(f64, f64)>) {
        let (lo, hi) = self.limits_m;
        let limits = zone_limits_m.map_or((lo, hi), |(a, b)| (a.max(lo), b.min(hi)));
        if let Some(j) = self.joystick.as_mut() {
            j.set_limits_m(limits);
        }
    }

    /// Where a manual-mode axis would stop if the joystick were released now, m.
    pub fn manual_stop_m(&self, position_m: f64) -> Option<f64> {
        (self.mode == crate::contract::Mode::Manual)
            .then(|| {
                self.joystick
                    .as_ref()
                    .map(|j| j.predicted_stop_m(position_m))
            })
            .flatten()
    }

    /// True while an accepted move waits for its gate (stage 12).
    pub fn is_held(&self) -> bool {
        self.held_target_m.is_some()
    }

    /// Start the held move now (its gate is passed). A start the planner
    /// refuses latches 6 like any refused move at standstill.
    pub fn release_held(&mut self, shared: &Shared, input: &AxisIn) {
        let Some(t) = self.held_target_m.take() else {
            return;
        };
        if let Err(code) = self.start_move_now(shared, input, t) {
            self.fault = Some(crate::control::fault::Fault { code, value: t });
        }
    }

    /// Drop the held move: the leader stopped with the way still blocked.
    pub fn drop_held(&mut self) {
        self.held_target_m = None;
        self.target_m = None;
    }

    /// Commands 1 and 6: refused, held or started as routed.
    pub(super) fn start_routed(&mut self, shared: &Shared, input: &AxisIn) -> Result<(), Refusal> {
        let (t, hold) = match input.route {
            Route::Refuse(r) => return Err(Refusal::Result(r)),
            Route::Go { target_m } => (target_m, false),
            Route::Hold { target_m } => (target_m, true),
            Route::AsWritten if input.command == command::MOVE => (input.target_m, false),
            // Command 6 is always routed; refused like an unknown id if not.
            Route::AsWritten => {
                return Err(Refusal::Result(CommandResult::UnknownDestination));
            }
        };
        self.may_start_motion(shared, input)?;
        if !(t.is_finite() && t >= self.limits_m.0 && t <= self.limits_m.1) {
            return Err(FaultCode::TargetOutOfLimits.into());
        }
        self.check_start_sway()?;
        self.target_register_m = input.target_m;
        if hold {
            self.held_target_m = Some(t);
            self.target_m = Some(t);
            return Ok(());
        }
        Ok(self.start_move_now(shared, input, t)?)
    }

    /// A move to `t` now (commands 1 and 6, and a held move released).
    pub(super) fn start_move_now(
        &mut self,
        shared: &Shared,
        input: &AxisIn,
        t: f64,
    ) -> Result<(), FaultCode> {
        let now_s = shared.now_s;
        self.hand_over_start_sway(now_s);
        self.planner
            .start_move(MoveRequest {
                now_s,
                position_m: input.position_m,
                target_m: t,
                rope_length_m: shared.rope_length_m,
            })
            .map_err(|_| FaultCode::NotAllowed)?;
        self.target_m = Some(t);
        let _ = self.supervisor.check(now_s, input.position_m, 0.0, false);
        Ok(())
    }

    /// What a move and a guided commissioning (command 7) both need to start:
    /// at standstill in positioning mode without a fault, moves accepted, the
    /// PLC link alive, the rope length and the position good.
    pub(super) fn may_start_motion(
        &self,
        shared: &Shared,
        input: &AxisIn,
    ) -> Result<(), FaultCode> {
        if self.fault.is_some()
            || self.is_moving()
            || !shared.accept_moves
            || self.mode != Mode::Positioning
        {
            return Err(FaultCode::NotAllowed);
        }
        if !shared.plc_alive {
            return Err(FaultCode::HeartbeatLost);
        }
        if !shared.rope_ok {
            return Err(FaultCode::RopeLength);
        }
        if !self.supervisor.in_range(input.position_m) {
            return Err(FaultCode::PositionStale);
        }
        Ok(())
    }
}
