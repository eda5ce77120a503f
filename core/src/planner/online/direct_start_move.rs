//! The planner's side of a direct move that starts from a swinging load
//! ([`super::super::direct_start`]): the split is planned once, at the start, from the
//! swing the axis handed over ([`Planner::set_start_sway`]).

use super::super::direct_start::{plan_start, StartInputs};
use super::{DirectMove, Planner};
use crate::planner::estimate::{LaserSway, SwayState};
use crate::planner::sway::StartSway;
use num_complex::Complex64;

/// The split must end this much reference distance before the deceleration could
/// start, m (per m/s of peak speed).
const START_MARGIN_S: f64 = 0.5;

impl Planner {
    /// The swing the next move starts from (`None`: the load hangs still as far as the
    /// axis knows). Taken by the next `start_move`; a move of the `paper` profile, or one
    /// too short for the split, starts as planned without it.
    pub fn set_start_sway(&mut self, sway: Option<StartSway>) {
        self.start_sway = sway.filter(|s| {
            s.theta_rad.is_finite() && s.rate_radps.is_finite() && s.lead_s.is_finite()
        });
    }

    /// The sway a sensor measures, fused, as the axis hands it over each cycle (`None`:
    /// no trusted sensor): the state once the references already sent have acted, and
    /// (`lead_s`) how long after it the reference sent now reaches the trolley. The
    /// cruise dip takes it instead of the laser's estimate.
    pub fn set_measured_sway(&mut self, sway: Option<StartSway>) {
        self.measured_sway = sway.filter(|s| s.theta_rad.is_finite() && s.rate_radps.is_finite());
    }

    /// [`Self::set_measured_sway`]'s sway along the move, and how long after it the
    /// reference sent at `now_s` reaches the trolley, s.
    pub(super) fn measured_sway_along(&self, now_s: f64) -> Option<(SwayState, f64)> {
        let s = self.measured_sway?;
        let dir = self.motion.plan?.direction;
        let st = SwayState {
            at_s: now_s,
            theta_rad: dir * s.theta_rad,
            rate_radps: dir * s.rate_radps,
        };
        Some((st, s.lead_s))
    }

    /// `d` with the split that cancels the swing handed over, when the move's
    /// acceleration is the one-period ramp (`linear`) and the move is long enough to
    /// finish the split before it decelerates; the laser's sway watch starts from the
    /// swing. A split move does not teach (its stage 1 is no ramp).
    pub(super) fn split_for_start_sway(
        &mut self,
        now_s: f64,
        mut d: DirectMove,
        linear: bool,
    ) -> DirectMove {
        let Some(sway) = self.start_sway.take() else {
            return d;
        };
        let Some(plan) = self.motion.plan else {
            return d;
        };
        let period = d.period_s();
        let w = std::f64::consts::TAU / period;
        let dir = plan.direction;
        let (theta, rate) = (dir * sway.theta_rad, dir * sway.rate_radps);
        if let Some(obs) = d.laser_sway.as_mut() {
            let rope = self.rope.sway_rope_m;
            if let Some(s) = LaserSway::swinging(rope, w, now_s, 0.0, theta, rate) {
                *obs = s;
            }
        }
        if !linear {
            return d;
        }
        let Some(split) = plan_start(StartInputs {
            phasor_rad: Complex64::new(theta, rate / w),
            omega_radps: w,
            ratio: sway.ratio,
            a_lim_mps2: d.mv.a_lim_mps2,
            lead_s: sway.lead_s,
        }) else {
            return d;
        };
        let v = d.mv.base.v_cap;
        let needed = v * period + split.lost_m + v * START_MARGIN_S;
        if plan.distance_m < needed {
            return d;
        }
        d.mv.start = Some(split.dip);
        d.s = -split.delay_s;
        // Its stage 1 is no ramp: the learner's fits of it would be wrong.
        self.learn.disturbed();
        d
    }
}
