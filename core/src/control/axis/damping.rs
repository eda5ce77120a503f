//! Sway damping at standstill on one axis (command 5, [`crate::planner::damping`]).
//! The rules (docs/PLC.md, "Sway sensor"):
//! - Command 5 is taken at standstill in positioning mode, with no fault latched, the
//!   PLC heartbeat alive, the rope length and the position good, and the sway sensor
//!   trusted (`sway_source` = 1); else refused with 6 (or 1, 5, 3 as a move).
//! - The axis shows stage 10 and is moving: a pulse under the load (at most
//!   [`MAX_PULSES`], each planned from the fused estimate after the last one settled),
//!   then a direct move back to where the command found it; stage 6 when back.
//! - Command 2 lets a pulse that runs end (it is what takes the swing out, a ramp to
//!   0 within one period) and skips the return; during the return it is the move's
//!   sway-free stop. A fault ends a rising pulse with a ramp to 0 at its rate.

use super::{AxisController, AxisIn, Shared};
use crate::control::fault::FaultCode;
use crate::planner::damping::{plan_pulse, Pulse, PulseInputs};
use crate::planner::estimate::SwaySource;
use crate::planner::{MoveRequest, SpeedController, Stage, StepOutput};

/// Pulses at most per command 5.
pub const MAX_PULSES: u32 = 3;
/// After a pulse: wait for the drive (its delay) and this long before judging, s.
pub const SETTLE_S: f64 = 0.3;
/// A swing below this is at rest: the axis returns, rad (0.1°).
pub const DAMPED_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The pulse begins at `t0_s` (reference time).
    Pulse { t0_s: f64, pulse: Pulse },
    /// A fault during a rising pulse: from `v0` at `t0_s` down at `decel`.
    Ramp {
        t0_s: f64,
        v0_mps: f64,
        decel_mps2: f64,
    },
    /// Waiting for the drive and the estimate until `until_s`.
    Settle { until_s: f64 },
    /// The planner's move back runs.
    Return,
}

/// A command 5 that runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Damping {
    origin_m: f64,
    phase: Phase,
    pulses: u32,
    /// Command 2 or a fault: no further pulse, no return.
    ending: bool,
}

impl Damping {
    /// The reference now, m/s, and whether this phase is over.
    fn speed(&self, now_s: f64) -> (f64, bool) {
        match self.phase {
            Phase::Pulse { t0_s, pulse } => {
                let u = now_s - t0_s;
                (pulse.speed_at(u), u >= pulse.duration_s())
            }
            Phase::Ramp {
                t0_s,
                v0_mps,
                decel_mps2,
            } => {
                let left = v0_mps.abs() - decel_mps2 * (now_s - t0_s).max(0.0);
                (left.max(0.0).copysign(v0_mps), left <= 0.0)
            }
            Phase::Settle { until_s } => (0.0, now_s >= until_s),
            Phase::Return => (0.0, false),
        }
    }
}

impl AxisController {
    pub(super) fn damping_active(&self) -> bool {
        self.sway.damping.is_some()
    }

    /// The pulse for the swing the estimate shows now; `None` when none fits.
    fn next_pulse(&self, now_s: f64, position_m: f64) -> Option<Pulse> {
        let s = self.start_sway(now_s);
        plan_pulse(PulseInputs {
            theta_rad: s.theta_rad,
            rate_radps: s.rate_radps,
            omega_radps: self.sway.est.omega_radps(),
            lead_s: s.lead_s,
            ratio: s.ratio,
            accel_mps2: self.damping_accel_mps2(),
            position_m,
            limits_m: self.limits_m,
        })
    }

    /// The pulse's rate: the shaped ramp of the live rope (v_max/T, or a_max).
    fn damping_accel_mps2(&self) -> f64 {
        let p = self.planner.params();
        let own = p.v_max_mps() / crate::planner::sway_period_s(self.sway.est.rope_m());
        p.a_max_mps2().map_or(own, |a| a.min(own))
    }

    /// Command 5 (after `may_start_motion`): plan the first pulse.
    pub(super) fn start_damping(&mut self, now_s: f64, input: &AxisIn) -> Result<(), FaultCode> {
        if self.sway.est.source() != SwaySource::Fused {
            return Err(FaultCode::NotAllowed);
        }
        let pulse = self
            .next_pulse(now_s, input.position_m)
            .ok_or(FaultCode::NotAllowed)?;
        self.sway.damping = Some(Damping {
            origin_m: input.position_m,
            phase: Phase::Pulse {
                t0_s: now_s + pulse.start_in_s,
                pulse,
            },
            pulses: 1,
            ending: false,
        });
        self.target_m = Some(input.position_m);
        Ok(())
    }

    /// Command 2, a shutdown or a fault (`fault`) while damping.
    pub(super) fn stop_damping(&mut self, now_s: f64, fault: bool) {
        let Some(mut d) = self.sway.damping else {
            return;
        };
        d.ending = true;
        match d.phase {
            Phase::Pulse { t0_s, pulse } if fault && now_s - t0_s < pulse.half_s => {
                let v0 = pulse.speed_at(now_s - t0_s);
                d.phase = Phase::Ramp {
                    t0_s: now_s,
                    v0_mps: v0,
                    decel_mps2: pulse.accel_mps2.abs(),
                };
            }
            Phase::Pulse { t0_s, .. } if now_s < t0_s => d.phase = Phase::Settle { until_s: now_s },
            Phase::Return => {
                self.planner.stop(now_s);
            }
            _ => {}
        }
        self.sway.damping = Some(d);
    }

    /// This cycle's damping over the planner's output `out`.
    pub(super) fn apply_damping(&mut self, shared: &Shared, input: &AxisIn, out: &mut StepOutput) {
        if let Some((speed, stage)) = self.damping_step(shared, input, out.stage) {
            if let Some(v) = speed {
                out.speed_ref_mps = v;
            }
            out.stage = stage;
        }
    }

    /// Command 5: taken as a move is, then the first pulse planned.
    pub(super) fn damp_command(
        &mut self,
        shared: &Shared,
        input: &AxisIn,
    ) -> Result<(), FaultCode> {
        self.may_start_motion(shared, input)?;
        self.start_damping(shared.now_s, input)
    }

    /// This cycle's damping: the reference (`None`: the planner's, the move back) and
    /// the stage to publish; `None` when not damping (the planner's output stands).
    /// `planner_stage`: the planner's stage this cycle.
    fn damping_step(
        &mut self,
        shared: &Shared,
        input: &AxisIn,
        planner_stage: Stage,
    ) -> Option<(Option<f64>, Stage)> {
        let now_s = shared.now_s;
        let mut d = self.sway.damping?;
        if d.phase == Phase::Return {
            if planner_stage.is_moving() && !d.ending {
                return Some((None, Stage::Damping));
            }
            if !planner_stage.is_moving() {
                self.sway.damping = None;
            }
            return None;
        }
        let (v, done) = d.speed(now_s);
        if done {
            d.phase = match d.phase {
                Phase::Pulse { .. } | Phase::Ramp { .. } => Phase::Settle {
                    until_s: now_s + self.drive_seen().0 + SETTLE_S,
                },
                Phase::Settle { .. } if d.ending => {
                    self.sway.damping = None;
                    return Some((Some(0.0), Stage::Idle));
                }
                Phase::Settle { .. } => self.after_settle(now_s, input, &mut d),
                Phase::Return => Phase::Return,
            };
        }
        self.sway.damping = Some(d);
        Some((Some(v), Stage::Damping))
    }

    /// The next pulse while the swing is not at rest, else the move back.
    fn after_settle(&mut self, now_s: f64, input: &AxisIn, d: &mut Damping) -> Phase {
        let w = self.sway.est.omega_radps();
        let resting = self.sway.est.swing().amplitude_rad(w) <= DAMPED_RAD;
        let trusted = self.sway.est.source() == SwaySource::Fused;
        if !resting && trusted && d.pulses < MAX_PULSES {
            if let Some(pulse) = self.next_pulse(now_s, input.position_m) {
                d.pulses += 1;
                return Phase::Pulse {
                    t0_s: now_s + pulse.start_in_s,
                    pulse,
                };
            }
        }
        self.planner.set_start_sway(None);
        let back = self.planner.start_move(MoveRequest {
            now_s,
            position_m: self.last_good_position_m,
            target_m: d.origin_m,
            rope_length_m: self.last_good_rope_m,
        });
        match back {
            Ok(()) => Phase::Return,
            Err(_) => {
                d.ending = true;
                Phase::Settle { until_s: now_s }
            }
        }
    }
}
