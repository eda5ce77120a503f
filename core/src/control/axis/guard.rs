//! Direction, runaway and position-limit supervision of the reference an axis
//! is about to publish, and the straight fault ramp those faults start
//! ([`crate::control::motion`], [`crate::control::stopping`]; docs/PLC.md,
//! "Stopping after a fault").

use super::{AxisController, AxisIn, Event};
use crate::control::fault::{Fault, FaultCode};
use crate::control::stopping::{fault_decel_mps2, FaultRamp, LimitGuard};
use crate::planner::LaserSample;

/// The config's part in stopping after a fault.
#[derive(Debug, Clone, Copy)]
pub(super) struct StoppingParams {
    /// `fault_decel_mps2` as configured (`None`: the planner's ramp).
    pub(super) decel_mps2: Option<f64>,
    pub(super) v_max_mps: f64,
    pub(super) v_min_mps: f64,
    pub(super) a_max_mps2: Option<f64>,
}

impl AxisController {
    /// The fault deceleration now (it follows the rope length), m/s².
    pub fn fault_decel_mps2(&self) -> f64 {
        let s = &self.stopping;
        fault_decel_mps2(
            s.decel_mps2,
            s.v_max_mps,
            s.a_max_mps2,
            self.last_good_rope_m,
        )
    }

    /// The delay a stop is predicted with: the one in use (learned, else the config's), s.
    fn stop_delay_s(&self) -> f64 {
        let d = self.planner.delay_in_use_s();
        if d.is_finite() {
            d.max(0.0)
        } else {
            self.planner.params().dead_time_s()
        }
    }

    /// Direction, runaway and limit supervision of the reference about to be
    /// published (`speed_mps`); latches the fault they find.
    /// Direction, runaway and limit supervision of the reference about to be
    /// published: returns the reference to publish (`speed_mps`, or less where
    /// it would carry the axis past a limit) and latches the faults found.
    pub(super) fn supervise_motion(
        &mut self,
        now_s: f64,
        input: &AxisIn,
        speed_mps: f64,
        events: &mut Vec<Event>,
    ) -> f64 {
        let laser = LaserSample {
            position_m: if self.supervisor.in_range(input.position_m) {
                input.position_m
            } else {
                f64::NAN
            },
            stamp_s: input.position_stamp_s,
        };
        if let Err(f) = self.motion.check(now_s, laser, self.last_ref_mps) {
            self.latch_with_ramp(now_s, f, events);
            return speed_mps;
        }
        let (delay_s, decel) = (self.stop_delay_s(), self.fault_decel_mps2());
        let guard = LimitGuard::new(self.limits_m, self.stopping.v_min_mps, delay_s, decel);
        let position_m = self.last_good_position_m;
        // The laser's own speed counts where it opposes the reference (a wrong
        // sign: the drive goes on its way for the delay, and only a fault ramp
        // stops it). Where the two agree the reference leads the laser by the
        // delay, and the laser's speed would count the slowing already commanded.
        let opposing = self
            .motion
            .measured_speed_mps()
            .filter(|v| v * speed_mps < 0.0);
        if let Some(stop_m) = opposing.and_then(|v| guard.check(position_m, &[v], delay_s, decel)) {
            let fault = Fault {
                code: FaultCode::PositionStale,
                value: stop_m,
            };
            self.latch_with_ramp(now_s, fault, events);
            return speed_mps;
        }
        // A reference that would carry the axis past a limit is ramped down in
        // time: held to the speed from which the fault ramp stops at the limit.
        let limited = guard.limit_speed(position_m, speed_mps, delay_s, decel);
        if limited != speed_mps {
            self.planner.mark_disturbed();
        }
        limited
    }

    /// Latch a fault about the motion itself (fault 11, a stop predicted past a
    /// limit): the reference ramps straight to 0 at the fault deceleration, the
    /// shortest stop ([`super::stopping`]), instead of the sway-free stop.
    pub(super) fn latch_with_ramp(&mut self, now_s: f64, fault: Fault, events: &mut Vec<Event>) {
        if self.fault.is_some() {
            return;
        }
        self.latch(now_s, fault, events);
        self.planner.halt(now_s);
        if let Some(j) = self.joystick.as_mut() {
            j.halt();
        }
        if self.last_ref_mps != 0.0 {
            let ramp = FaultRamp::new(now_s, self.last_ref_mps, self.fault_decel_mps2());
            self.fault_ramp = Some(ramp);
        }
    }
}
