//! The numeric codes of the PLC contract: commands, command results, stages,
//! fault codes and `controller.status` bits. Each code is defined here once;
//! the register map's descriptions, docs/PLC.md's tables, the daemon and
//! crane-sim all read it from here. Never renumber a code (PLC programs
//! hard-code them); add new ones at the end.

/// A `#[repr(u16)]` code enum written once as a table, a row a code:
/// `Variant = code => column, column;`. It gives the enum, `ALL` (every value in
/// code order), `code()`, `from_code()` and one `const fn` a column (declared
/// after the table as `name -> type;` with its doc comment) that answers each
/// value's entry of its row. Further attributes (a `derive`, `#[default]`) pass
/// through.
macro_rules! code_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $ty:ident {
            $( $(#[$vmeta:meta])* $v:ident = $code:literal => $c1:expr, $c2:expr; )+
        }
        $(#[$m1:meta])* $f1:ident -> $t1:ty;
        $(#[$m2:meta])* $f2:ident -> $t2:ty;
    ) => {
        $crate::contract::codes::code_enum! {
            $(#[$meta])*
            $vis enum $ty {
                $( $(#[$vmeta])* $v = $code => $c1; )+
            }
            $(#[$m1])* $f1 -> $t1;
        }
        $crate::contract::codes::code_enum!(@column $ty, $(#[$m2])* $f2 -> $t2, $( $v => $c2 ),+);
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $ty:ident {
            $( $(#[$vmeta:meta])* $v:ident = $code:literal => $c1:expr; )+
        }
        $(#[$m1:meta])* $f1:ident -> $t1:ty;
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u16)]
        $vis enum $ty {
            $( $(#[$vmeta])* $v = $code, )+
        }

        impl $ty {
            /// Every value, in code order.
            pub const ALL: [$ty; [$($code),+].len()] = [$($ty::$v),+];
            /// Register value.
            pub const fn code(self) -> u16 {
                self as u16
            }
            /// The value of a register value; `None` for an unknown number.
            pub fn from_code(code: u16) -> Option<$ty> {
                Self::ALL.into_iter().find(|c| c.code() == code)
            }
        }
        $crate::contract::codes::code_enum!(@column $ty, $(#[$m1])* $f1 -> $t1, $( $v => $c1 ),+);
    };
    (@column $ty:ident, $(#[$m:meta])* $f:ident -> $t:ty, $( $v:ident => $c:expr ),+) => {
        impl $ty {
            $(#[$m])*
            pub const fn $f(self) -> $t {
                match self {
                    $( $ty::$v => $c, )+
                }
            }
        }
    };
}
pub(crate) use code_enum;

code_enum! {
    /// `<axis>.command`: what the PLC asks for, taken when `<axis>.command_seq` changes.
    pub enum Command {
        /// Do nothing (a seq change with command 0 is acknowledged, result 0).
        None = 0 => "none", "nothing; the seq is acknowledged with result 0";
        /// Move to `<axis>.target` (refused while moving, faulted or shutting down).
        Move = 1 => "move to target", "plan and run a move to `target`; refused (result = fault code) while moving, faulted or shutting down, in manual mode (6), or when an input is bad";
        /// Controlled stop: a moving axis ramps its reference to 0 (always accepted).
        Stop = 2 => "controlled stop", "always accepted: a moving axis ramps to 0 (stage 7), then stage 0; at standstill nothing happens";
        /// Clear a latched fault (refused while moving or while the cause is there).
        Reset = 3 => "reset fault", "clears a latched fault at standstill once its cause is gone; refused with the fault code otherwise; without a fault accepted and does nothing";
        /// Forget what was learned about this axis (at standstill only).
        Forget = 4 => "forget what was learned", "at standstill: forget what was learned about this axis (back to the config); refused with 6 while moving";
        /// Sway damping at standstill: the trolley moves under the load until the
        /// sway rests, then returns sway-free to where it was (needs the sway sensor).
        DampSway = 5 => "damp sway", "at standstill in positioning mode with a trusted sway sensor (`sway_source` = 1): move under the load until its sway rests (stage 10), then return sway-free to the position held before (stage 6); refused like a move (1, 3, 5, 6), or 6 without the sensor or without room in `position_limits`; command 2 lets a running pulse end and skips the return";
        /// Move to the configured destination `<axis>.destination` (`[[destinations]]`);
        /// the same id with a `command_seq` change on several axes in one write moves
        /// them together, sequenced around the protected zones.
        Destination = 6 => "move to destination", "as command 1 with the coordinate of destination `destination` as the target; the same id on several axes in one write moves them together; sequenced around `[[zones]]` (docs/ZONES.md); refused with 10 for an unknown id or one without a coordinate for this axis, 9 when no path keeps the load clear";
        /// Guided commissioning (docs/PLC.md, "Commissioning"): the daemon runs the
        /// direction check, the delay runs and the brake runs on this axis.
        Commission = 7 => "guided commissioning", "at standstill in positioning mode, no fault, heartbeat alive: run the direction check, delay runs and brake runs inside `position_limits` (stage 11) and write the measured config snippet; refused like a move (1, 3, 5, 6), or 12 when the axis has no room; command 2 or any fault aborts it with a ramp to 0";
    }
    /// Short name as in the register map.
    name -> &'static str;
    /// What the daemon does with it (docs/PLC.md).
    doc -> &'static str;
}

/// The raw command numbers, for code that compares register values.
pub mod command {
    use super::Command;
    pub const NONE: u16 = Command::None.code();
    pub const MOVE: u16 = Command::Move.code();
    pub const STOP: u16 = Command::Stop.code();
    pub const RESET: u16 = Command::Reset.code();
    pub const FORGET: u16 = Command::Forget.code();
    pub const COMMISSION: u16 = Command::Commission.code();
    pub const DAMP_SWAY: u16 = Command::DampSway.code();
    pub const DESTINATION: u16 = Command::Destination.code();
}

code_enum! {
    /// Why an axis stopped or a command was refused (`<axis>.fault`,
    /// `<axis>.command_result`).
    pub enum FaultCode {
        /// No change of `plc.heartbeat` for `control.heartbeat_timeout_ms`.
        HeartbeatLost = 1 => FaultInfo {
            name: "PLC heartbeat lost",
            meaning: "PLC heartbeat lost",
            raised_when: "`plc.heartbeat` unchanged for `heartbeat_timeout_ms` (armed by its first change), on every axis; or a move while the heartbeat is not alive",
            crane_does: "every moving axis ramps to 0",
            to_clear: "heartbeat changing again, then command 3",
        };
        /// A position jump or a speed the axis cannot have.
        PositionImplausible = 2 => FaultInfo {
            name: "position implausible",
            meaning: "position implausible",
            raised_when: "while moving, the position jumps more than 1.5·v_max·(Δt + max(2 control cycles, 0.1 s)) + `position_noise_m`, Δt measured from the cycle before the previous value was first seen (the slack absorbs the jitter of the laser value's age: MB_CLIENT requests take several PLC cycles; decimetre-to-metre jumps still trip it); after a stall of the daemon's own cycle (cycles more than 50 ms apart) Δt is measured from before the stall for as long again, so a write that was in flight during the stall and lands after it does not look like a jump",
            crane_does: "ramp to 0, hold",
            to_clear: "position plausible again (in range), command 3",
        };
        /// Position not finite, outside the axis range, or frozen while moving.
        PositionStale = 3 => FaultInfo {
            name: "position stale or out of range",
            meaning: "position stale or out of range",
            raised_when: "while moving: not finite, more than 1 m outside `position_limits`, or unchanged for `position_frozen_timeout_ms` while the reference is ≥ v_min/2; the laser moving towards a limit against the reference with its stop predicted at `fault_decel_mps2` beyond `position_limits` (fault_value = that point, m; this one ramps straight to 0 at `fault_decel_mps2`: docs/PLC.md \"Stopping after a fault\"); or a move commanded with such a position (or, in manual mode, the joystick deflected at standstill with it)",
            crane_does: "ramp to 0, hold",
            to_clear: "laser reading again and in range, command 3",
        };
        /// Target not finite or outside `position_limits`.
        TargetOutOfLimits = 4 => FaultInfo {
            name: "target outside limits",
            meaning: "target outside the axis limits",
            raised_when: "a move with a target outside `position_limits` (or NaN)",
            crane_does: "nothing moves (refused; latched at standstill)",
            to_clear: "command 3, then a valid target",
        };
        /// Rope length not finite or outside `hoist.rope_length_limits`.
        RopeLength = 5 => FaultInfo {
            name: "rope length",
            meaning: "rope length missing or out of range",
            raised_when: "while moving, `hoist.rope_length` outside `hoist.rope_length_limits` or NaN; or a move commanded then (or, in manual mode, the joystick deflected at standstill then)",
            crane_does: "ramp to 0, hold",
            to_clear: "rope length in range, command 3",
        };
        /// Command unknown or not allowed in this state.
        NotAllowed = 6 => FaultInfo {
            name: "command not allowed",
            meaning: "command not allowed in this state",
            raised_when: "a move while moving, faulted or shutting down, or in manual mode; command 4 while moving; an unknown command number; an unknown `mode` value (fault_value = the mode); `manual_speed` not finite in manual mode",
            crane_does: "nothing changes (a moving axis keeps moving)",
            to_clear: "command 3 at standstill",
        };
        /// The load swings more than `max_start_sway_deg` when a move is commanded:
        /// not started (an automatic start is refused, as Siemens' E62 does).
        SwayTooLarge = 8 => FaultInfo {
            name: "sway too large to start",
            meaning: "sway above `max_start_sway_deg`: the move was not started",
            raised_when: "command 1 while the sway amplitude (`sway` as fused or modelled: the swing's phase-plane radius) is above `max_start_sway_deg`; fault_value = that amplitude in degrees",
            crane_does: "nothing moves (refused; latched at standstill)",
            to_clear: "command 3 (always accepted: only damping removes the cause), then command 5 or wait for the sway to fall",
        };
        /// The laser moves against the speed reference (a drive or laser wired with
        /// the wrong sign) or faster than the reference allows (setpoint scaling,
        /// a runaway drive). 7 is a command result, not a fault; 9 and 10 are reserved.
        MotionAgainstReference = 11 => FaultInfo {
            name: "motion against reference",
            meaning: "the axis moves against its speed reference or faster than it allows",
            raised_when: "while the daemon commands the axis (any mode, any profile): the laser moves more than 0.1 m against the sign of `speed_ref` (drive or laser wired with the wrong sign), or its speed over 0.2 s exceeds 1.25 × the largest speed_ref magnitude of the last second (plus twice the delay) + 0.05 m/s (setpoint scaling, runaway); fault_value = the laser's measured speed, m/s, signed",
            crane_does: "ramp straight to 0 at `fault_decel_mps2` (the shortest stop, not sway-free), hold",
            to_clear: "at standstill, command 3; fix the drive's or the laser's sign (or the setpoint scaling) first",
        };
        /// Guided commissioning failed (`fault_value` = the reason,
        /// [`crate::commission::Failure`]). 7–11 are taken (7 a result, 8 the sway refusal,
        /// 9–10 reserved, 11 direction).
        CommissioningFailed = 12 => FaultInfo {
            name: "commissioning failed",
            meaning: "guided commissioning failed",
            raised_when: "during command 7: `fault_value` 1 the laser moved 2 cm against the reference (drive or laser sign wrong), 2 no motion at v_min, 3 no room inside `position_limits` for the next run (also command 7 refused at start), 4 a measurement gave no usable fit, 5 the rope length changed",
            crane_does: "ramp to 0, hold; no snippet is written",
            to_clear: "fix the cause (sign, enable, room), command 3",
        };
    }
    /// The documentation of the code (docs/PLC.md's fault table).
    info -> FaultInfo;
}

impl FaultCode {
    /// Short name as in the register map.
    pub const fn name(self) -> &'static str {
        self.info().name
    }
}

/// docs/PLC.md's row of one fault code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultInfo {
    /// Short name as in the register map's description.
    pub name: &'static str,
    pub meaning: &'static str,
    pub raised_when: &'static str,
    pub crane_does: &'static str,
    pub to_clear: &'static str,
}

/// `<axis>.command_result`: the daemon's answer to the last command taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandResult {
    /// 0: the command was accepted.
    Accepted,
    /// The fault code why the command was refused (1–6).
    Refused(FaultCode),
    /// 7: the `command_seq` found after a (re)start was not executed. Not a
    /// fault code; never latched.
    NotRunAfterRestart,
    /// 9: no order of the axes keeps the load out of every protected zone
    /// (or the target is inside one); nothing moved. Not latched.
    NoClearPath,
    /// 10: command 6 with an unknown destination id, or one without a
    /// coordinate for this axis; nothing moved. Not latched.
    UnknownDestination,
}

impl CommandResult {
    /// Register value of [`CommandResult::Accepted`].
    pub const ACCEPTED: u16 = 0;
    /// Register value of [`CommandResult::NotRunAfterRestart`].
    pub const NOT_RUN_AFTER_RESTART: u16 = 7;
    /// Register value of [`CommandResult::NoClearPath`].
    pub const NO_CLEAR_PATH: u16 = 9;
    /// Register value of [`CommandResult::UnknownDestination`].
    pub const UNKNOWN_DESTINATION: u16 = 10;

    /// Register value.
    pub const fn code(self) -> u16 {
        match self {
            CommandResult::Accepted => Self::ACCEPTED,
            CommandResult::Refused(f) => f.code(),
            CommandResult::NotRunAfterRestart => Self::NOT_RUN_AFTER_RESTART,
            CommandResult::NoClearPath => Self::NO_CLEAR_PATH,
            CommandResult::UnknownDestination => Self::UNKNOWN_DESTINATION,
        }
    }
    /// The result of a register value; `None` for unknown numbers.
    pub fn from_code(code: u16) -> Option<CommandResult> {
        match code {
            Self::ACCEPTED => Some(CommandResult::Accepted),
            Self::NOT_RUN_AFTER_RESTART => Some(CommandResult::NotRunAfterRestart),
            Self::NO_CLEAR_PATH => Some(CommandResult::NoClearPath),
            Self::UNKNOWN_DESTINATION => Some(CommandResult::UnknownDestination),
            c => FaultCode::from_code(c).map(CommandResult::Refused),
        }
    }
}

code_enum! {
    /// `<axis>.stage`: what the axis is doing.
    pub enum Stage {
        /// Standstill, no move active.
        Idle = 0 => "idle", ("standstill, no move active, `speed_ref` = 0", "send a move when needed; drive may be disabled/braked");
        /// Ramping up towards `v_max`.
        Accelerate = 1 => "accelerate", ("ramping up towards `v_max` (anti-sway acceleration profile)", "enable the drive, forward `speed_ref` every cycle");
        /// Constant speed.
        Cruise = 2 => "cruise", ("constant speed", "forward `speed_ref`");
        /// Ramping down to the creep speed (`direct`: towards the target).
        Decelerate = 3 => "decelerate", ("ramping down to the creep speed `v_min` (`direct`: towards the target)", "forward `speed_ref`");
        /// Approaching the brake point at `v_min` (`paper` only).
        Creep = 4 => "creep", ("approaching the brake point at `v_min` (`paper` only)", "forward `speed_ref`");
        /// Reference ramping from v_b to 0.
        Brake = 5 => "brake", ("reference ramping from v_b to 0 at a0 = v_max/t1 (`direct`: the last part of the deceleration below `v_min`)", "forward `speed_ref`");
        /// Standstill at the target.
        Arrived = 6 => "arrived", ("standstill at the target, `speed_ref` = 0 (`remaining` = final error)", "apply the brake / next command");
        /// Controlled stop (command 2 or shutdown): ramp to 0.
        Stopping = 7 => "stopping", ("controlled stop after command 2 or daemon shutdown: ramp to 0", "forward `speed_ref`; then stage 0");
        /// A fault latched: the reference ramps to 0 and holds 0.
        Faulted = 8 => "faulted", ("a fault latched: the reference ramps to 0 (never a step) and holds 0", "forward `speed_ref` until it is 0; read `fault` and `fault_value`; fix the cause; send command 3 at standstill");
        /// Manual mode: following `<axis>.manual_speed` (moving or at rest).
        Manual = 9 => "manual", ("manual mode (`mode` = 1): `speed_ref` follows `manual_speed`, shaped sway-free, within `v_max` and the soft limits; 0 when the joystick rests (a stop after command 2 or a fault shows 7 or 8)", "forward `speed_ref` every cycle; write `manual_speed` from the joystick");
        /// Sway damping at standstill (command 5) runs.
        Damping = 10 => "damping", ("sway damping (command 5): the trolley moves under the load until its sway rests, then returns sway-free to where it was; then stage 6", "forward `speed_ref` every cycle; keep the sway sensor and the laser going; command 2 ends it");
        /// Guided commissioning (command 7) runs.
        Commissioning = 11 => "commissioning", ("guided commissioning (command 7): the daemon's test runs, ramped at a0, inside `position_limits`; progress on the console (`/api/commission/<axis>`)", "forward `speed_ref` every cycle; keep the heartbeat and the laser going; command 2 aborts");
        /// An accepted move (1 or 6) held until another axis has taken the load
        /// past a protected zone (docs/ZONES.md).
        Waiting = 12 => "waiting", ("accepted move held until the other axis has taken the load past a protected zone; `speed_ref` = 0; then it starts by itself (stage 1)", "keep the drive ready; command 2 cancels it");
    }
    /// Name as in the register map, the console and crane-sim.
    name -> &'static str;
    /// `(meaning, what the PLC should do)` (docs/PLC.md's stage table).
    doc -> (&'static str, &'static str);
}

impl Stage {
    /// True while the planner commands (or may command) a non-zero speed.
    pub fn is_moving(self) -> bool {
        matches!(
            self,
            Stage::Accelerate
                | Stage::Cruise
                | Stage::Decelerate
                | Stage::Creep
                | Stage::Brake
                | Stage::Stopping
                | Stage::Damping
                | Stage::Commissioning
                | Stage::Waiting
        )
    }
}

code_enum! {
    /// `<axis>.mode`: how the axis is driven.
    #[derive(Default)]
    pub enum Mode {
        /// Moves to `target` on command 1 (the default).
        #[default]
        Positioning = 0 => "positioning";
        /// Assisted anti-sway manual mode: follows `manual_speed`.
        Manual = 1 => "manual (assisted anti-sway)";
    }
    /// Short name as in the register map.
    name -> &'static str;
}

code_enum! {
    /// `<axis>.sway_source`: where `<axis>.sway` comes from.
    #[derive(Default)]
    pub enum SwaySource {
        /// No sway sensor configured: the planner's model alone.
        #[default]
        Model = 0 => "model only";
        /// The sensor's samples correct the model (an observer).
        Fused = 1 => "sensor fused";
        /// The sensor is configured but lost (no new sample within
        /// `sway_sensor_timeout_ms`, NaN, or implausible jumps): the model goes on.
        Lost = 2 => "sensor lost (model only)";
    }
    /// Short name as in the register map.
    name -> &'static str;
}

code_enum! {
    /// The bits of `controller.status`.
    pub enum StatusBit {
        /// The control cycle runs.
        Running = 0 => "running", "the control cycle runs";
        /// `plc.heartbeat` changes (the watchdog is armed and not expired).
        PlcAlive = 1 => "PLC heartbeat alive", "`plc.heartbeat` changes (armed by its first change, within `control.heartbeat_timeout_ms`); moves are refused with 1 while clear";
        /// Some axis has a latched fault.
        AnyFault = 2 => "any axis faulted", "some axis has a latched fault (stage 8)";
        /// A shutdown is in progress (axes ramping to standstill, moves refused).
        ShuttingDown = 3 => "shutting down", "SIGTERM received: axes ramping to standstill, new moves refused (6)";
    }
    /// Short name as in the register map.
    name -> &'static str;
    /// When it is set (docs/PLC.md).
    doc -> &'static str;
}

impl StatusBit {
    /// Bit number (0 = least significant).
    pub const fn bit(self) -> u16 {
        self.code()
    }
    /// The bit as a mask of `controller.status`.
    pub const fn mask(self) -> u16 {
        1 << self.bit()
    }
}

/// The `controller.status` masks, for code that tests register values.
pub mod status {
    use super::StatusBit;
    pub const RUNNING: u16 = StatusBit::Running.mask();
    pub const PLC_ALIVE: u16 = StatusBit::PlcAlive.mask();
    pub const ANY_FAULT: u16 = StatusBit::AnyFault.mask();
    pub const SHUTTING_DOWN: u16 = StatusBit::ShuttingDown.mask();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_are_unique() {
        for c in Command::ALL {
            assert_eq!(Command::from_code(c.code()), Some(c));
        }
        for f in FaultCode::ALL {
            assert_eq!(FaultCode::from_code(f.code()), Some(f));
            let r = CommandResult::Refused(f);
            assert_eq!(CommandResult::from_code(r.code()), Some(r));
        }
        for r in [
            CommandResult::Accepted,
            CommandResult::NotRunAfterRestart,
            CommandResult::NoClearPath,
            CommandResult::UnknownDestination,
        ] {
            assert_eq!(CommandResult::from_code(r.code()), Some(r));
            assert!(FaultCode::from_code(r.code()).is_none());
        }
        for (i, s) in Stage::ALL.into_iter().enumerate() {
            // 0–12 in order.
            assert_eq!(usize::from(s.code()), i);
            assert_eq!(Stage::from_code(s.code()), Some(s));
        }
        for (i, b) in StatusBit::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(b.bit()), i);
        }
        assert_eq!(Command::from_code(5), Some(Command::DampSway));
        assert_eq!(Command::from_code(6), Some(Command::Destination));
        assert_eq!(FaultCode::from_code(0), None);
        assert_eq!(
            CommandResult::from_code(8),
            Some(CommandResult::Refused(FaultCode::SwayTooLarge))
        );
        assert_eq!(
            CommandResult::from_code(9),
            Some(CommandResult::NoClearPath)
        );
        assert_eq!(Stage::from_code(9), Some(Stage::Manual));
        assert_eq!(Stage::from_code(10), Some(Stage::Damping));
        assert_eq!(Stage::from_code(11), Some(Stage::Commissioning));
        assert_eq!(Command::from_code(7), Some(Command::Commission));
        assert_eq!(
            FaultCode::from_code(12),
            Some(FaultCode::CommissioningFailed)
        );
        for (i, m) in Mode::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(m.code()), i);
            assert_eq!(Mode::from_code(m.code()), Some(m));
        }
        assert_eq!(Mode::from_code(2), None);
        assert_eq!(status::SHUTTING_DOWN, 8);
    }
}
