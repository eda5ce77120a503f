//! A finished move's braking lesson: the measured distance from the brake command to
//! standstill, converted to a brake from steady speed and fitted ([`crate::planner::estimate::braking`]).
//!
//! The ramp part `k·v_b²/(2a)` is taken out with the speed ratio `k`, so a brake
//! measured before any ratio was known (a first short move: its creep is too short
//! to fit one, and 1 % of slip is 1 mm per 0.1 m of ramp part) would teach a coast
//! off by that much. It waits instead (one, the latest; not persisted) and is taught
//! with the first ratio a later move measures.

use super::events::Drive;
use super::{braking_bounds_m, BrakeStart, BrakingFit, LearnedBraking, Learner};
use crate::planner::estimate::braking::BrakeMeasurement;

impl Learner {
    /// One braking measurement, from the brake start `b` to the standstill at
    /// `rest_m`; returns the measured distance when it was taught (or kept waiting
    /// for a speed ratio: then `None`).
    pub(super) fn teach_braking(
        &mut self,
        drive: Drive<'_>,
        b: &BrakeStart,
        rest_m: f64,
    ) -> Option<f64> {
        let remaining_end = b.direction * (b.target_m - rest_m);
        let measured = b.remaining_m - remaining_end;
        let (lo, hi) = braking_bounds_m(self.table_prediction_m(b.v_b_mps, b.a_mps2, b.ratio));
        if !(measured.is_finite() && (lo..=hi).contains(&measured)) {
            return None;
        }
        let known = drive.ratio.fitted().or(self.speed_ratio);
        if let (Some(k), Some((p, d))) = (known, self.pending_brake) {
            self.pending_brake = None;
            self.fit_brake(drive, &p, d, k);
        }
        let ratio = if b.ratio_measured {
            Some(b.ratio)
        } else {
            known
        };
        match ratio {
            Some(k) => self.fit_brake(drive, b, measured, k).then_some(measured),
            None => {
                self.pending_brake = Some((*b, measured));
                None
            }
        }
    }

    /// Fit the brake `b` that measured `measured_m` at speed ratio `ratio`; false when
    /// the fit refused it.
    fn fit_brake(&mut self, drive: Drive<'_>, b: &BrakeStart, measured_m: f64, ratio: f64) -> bool {
        let prior_delay_s =
            self.drive_delay(drive.params.dead_time_s()).delay_s + 0.5 * drive.cycle_s;
        // Taught as a brake from steady speed (the model's; see `braking`).
        let m = BrakeMeasurement {
            v_b_mps: b.v_b_mps,
            a_mps2: b.a_mps2,
            ratio,
            distance_m: measured_m + ratio * b.ramp_in_per_ratio_m,
        };
        let table = self.table_coast(drive.params);
        match BrakingFit::learn(self.braking.as_ref(), m, prior_delay_s, table) {
            Some(fit) => {
                self.braking = Some(fit);
                self.braking_facts = LearnedBraking::of(&fit);
                true
            }
            None => false,
        }
    }
}
