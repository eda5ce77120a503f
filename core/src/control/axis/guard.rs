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
    pub(super) fn supervise_motion(
        &mut self,
        now_s: f64,
        input: &AxisIn,
        speed_mps: f64,
        events: &mut Vec<Event>,
    ) {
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
            return;
        }
        let (delay_s, decel) = (self.stop_delay_s(), self.fault_decel_mps2());
        let guard = LimitGuard::new(self.limits_m, self.stopping.v_min_mps, delay_s, decel);
        let measured = self.motion.measured_speed_mps().unwrap_or(0.0);
        if let Some(stop_m) = guard.check(
            self.last_good_position_m,
            &[speed_mps, measured],
            delay_s,
            decel,
        ) {
            let fault = Fault {
                code: FaultCode::PositionStale,
                value: stop_m,
            };
            self.latch_with_ramp(now_s, fault, events);
        }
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
