//! The axis's sway estimate ([`SwayObserver`]) and what it hands to the planner
//! (docs/SWAY.md): the swing a move starts from, the fused sway the cruise dip takes,
//! the refusal above `max_start_sway_deg` (8).

use super::damping::Damping;
use super::{finite_or_zero, AxisController, AxisIn};
use crate::config::AxisConfig;
use crate::contract::SwaySource;
use crate::control::fault::FaultCode;
use crate::planner::estimate::{SwayObserver, SwaySource as Seen};
use crate::planner::sway::StartSway;

/// An axis's sway: the estimate (the model, fused with the sensor when there is one),
/// the refusal threshold and the damping while it runs.
#[derive(Debug, Clone)]
pub(super) struct AxisSway {
    pub(super) est: SwayObserver,
    /// A move is refused (8) above this sway amplitude, rad.
    pub(super) max_start_rad: f64,
    /// Command 5 while it runs.
    pub(super) damping: Option<Damping>,
    /// The control cycle, s.
    cycle_s: f64,
}

impl AxisSway {
    pub(super) fn new(cfg: &AxisConfig, rope_m: f64, cycle_s: f64) -> Self {
        Self {
            est: SwayObserver::new(cfg.sway.sensor, rope_m),
            max_start_rad: cfg.sway.max_start_sway_rad,
            damping: None,
            cycle_s,
        }
    }
}

impl AxisController {
    /// The sway estimate (model, or fused with the sensor).
    pub fn sway(&self) -> &SwayObserver {
        &self.sway.est
    }

    /// End of the cycle: the estimate takes the reference the axis sent (whatever
    /// drove it: planner, manual, commissioning, damping, fault ramp) and this cycle's
    /// sensor registers.
    pub(super) fn observe_sway(&mut self, now_s: f64, speed_ref_mps: f64, input: &AxisIn) {
        let (delay_s, ratio) = self.drive_seen();
        let rope_m = self.last_good_rope_m;
        let est = &mut self.sway.est;
        est.step(now_s, finite_or_zero(speed_ref_mps), rope_m, delay_s, ratio);
        est.sensor(now_s, input.sway_sensor_m, input.sway_sensor_seq);
    }

    /// `<axis>.sway_source` (what `sway` is: model, fused, sensor lost).
    pub fn sway_source(&self) -> SwaySource {
        match self.sway.est.source() {
            Seen::Model => SwaySource::Model,
            Seen::Fused => SwaySource::Fused,
            Seen::Lost => SwaySource::Lost,
        }
    }

    /// Commands 1 and 6 are refused (8) above `max_start_sway_deg`.
    pub(super) fn check_start_sway(&self) -> Result<(), FaultCode> {
        if self.sway_amplitude_rad() > self.sway.max_start_rad {
            return Err(FaultCode::SwayTooLarge);
        }
        Ok(())
    }

    /// A move starting now: the swing handed to the planner for it to cancel.
    pub(super) fn hand_over_start_sway(&mut self, now_s: f64) {
        let s = self.start_sway(now_s);
        self.planner.set_start_sway(Some(s));
    }

    /// Every cycle before the planner's: with a trusted sensor the move's cruise dip
    /// takes the fused sway, as it will be once the references already sent have
    /// reached the trolley.
    pub(super) fn hand_over_measured_sway(&mut self, now_s: f64) {
        let measured = (self.sway.est.source() == Seen::Fused).then(|| self.sway_in_flight(now_s));
        self.planner.set_measured_sway(measured);
    }

    /// The estimate (of its last step) as a move starting at `now_s` takes it: the
    /// reference sent now reaches the trolley the delay plus the estimate's age later.
    pub(super) fn start_sway(&self, now_s: f64) -> StartSway {
        let swing = self.sway.est.swing();
        let (delay_s, ratio) = self.drive_seen();
        let age_s = self.sway.est.now_s().map_or(0.0, |t| (now_s - t).max(0.0));
        StartSway {
            theta_rad: swing.theta_rad,
            rate_radps: swing.rate_radps,
            lead_s: delay_s + age_s,
            ratio,
        }
    }

    /// The estimate `delay` after its last step (every reference sent so far has acted
    /// then), with the lead of the next reference from there.
    fn sway_in_flight(&self, now_s: f64) -> StartSway {
        let (delay_s, ratio) = self.drive_seen();
        let t_obs = self.sway.est.now_s().unwrap_or(now_s);
        let swing = self
            .sway
            .est
            .state_at(t_obs + delay_s)
            .unwrap_or_else(|| self.sway.est.swing());
        StartSway {
            theta_rad: swing.theta_rad,
            rate_radps: swing.rate_radps,
            lead_s: (now_s - t_obs).max(0.0),
            ratio,
        }
    }

    /// The swing's amplitude the estimate shows now, rad.
    pub(super) fn sway_amplitude_rad(&self) -> f64 {
        self.sway
            .est
            .swing()
            .amplitude_rad(self.sway.est.omega_radps())
    }

    /// What the reference is to the trolley: delay (with the half-cycle hold), s, and
    /// the speed ratio.
    pub(super) fn drive_seen(&self) -> (f64, f64) {
        (
            self.planner.delay_in_use_s() + 0.5 * self.sway.cycle_s,
            self.planner.speed_ratio_in_use(),
        )
    }
}
