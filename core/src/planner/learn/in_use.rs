//! The one answer to "which delay and braking distance does this move use, and
//! why", for every profile. Every rule that picks between the config, what earlier
//! moves taught and what this move measured lives here.

use super::Learner;
use crate::planner::estimate::braking::TableCoast;
use crate::planner::estimate::delay::delay_bounds_s;
use crate::planner::profile::sway_period_s;
use crate::planner::{MotionProfile, PlannerParams};

/// The `direct` profile uses the learned braking model once this many brakes taught
/// it; before, the configured table (averaged over the commissioning's runs). One
/// brake measurement carries the laser noise at the brake start, the chatter and that
/// brake's slide, and the learned fit gives it most of the weight: a direct stop, with
/// no creep to absorb it, scattered by ±2 mm more after one taught brake (measured
/// through a 10 ms PLC link, 8 m at rope 4 m: worst 2.2 → 1.6 mm over 10 seeds).
pub const LEARNED_BRAKING_MIN_MEASUREMENTS: u32 = 3;

/// Where a delay in use comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelaySource {
    /// The configured `dead_time_s` (learning off, or nothing trustworthy yet).
    Config,
    /// What earlier moves taught, weighed against the config.
    Learned,
    /// This move's own stage-1 fit, weighed against the config (nothing learned yet).
    ThisMove,
    /// The `direct` move's own travel fit ([`crate::planner::estimate::TravelFit`]).
    TravelFit,
}

/// A drive delay in use and why, s (without the half-cycle reference hold, which
/// the user adds where it applies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayInUse {
    pub delay_s: f64,
    pub source: DelaySource,
}

impl Learner {
    /// The best estimate of the drive's delay now: with learning on what earlier
    /// moves taught, else (nothing learned yet) this move's stage-1 fit from the 1→2
    /// transition on, else the config's `dead_time_s`. The paper profile's 2→3
    /// switch and short-move plan use it, the braking fit takes it as its prior, and
    /// the lesson and the status report it.
    pub fn drive_delay(&self, config_s: f64) -> DelayInUse {
        let from = |delay_s, source| DelayInUse { delay_s, source };
        if !self.enabled {
            return from(config_s, DelaySource::Config);
        }
        match (self.delay_s, self.move_delay_s()) {
            (Some(d), _) => from(d, DelaySource::Learned),
            (None, Some(d)) => from(d, DelaySource::ThisMove),
            (None, None) => from(config_s, DelaySource::Config),
        }
    }

    /// The delay a move of `profile` plans and switches with, given `travel_s`: the
    /// delay the `direct` move's travel fit measures (the laser travel against the
    /// reference over the whole move so far, [`crate::planner::estimate::TravelFit`]),
    /// `None` until it has the data.
    ///
    /// - `direct`: the travel fit when it is between 0 and the upper end of
    ///   [`delay_bounds_s`], else [`Self::drive_delay`]; with learning off too (it
    ///   measures the move on, as the deceleration's own laser corrections do; it
    ///   teaches nothing). Hundreds of
    ///   samples over ramps and cruise read the delay as the stop prediction needs it
    ///   (in process, ±1 ms cycle jitter, 8 m at rope 4 m: 0.3–2.0 mm, where the
    ///   stage-1 fit alone scattered by ±17 ms and stopped within 10 mm).
    /// - `paper`, and `direct` before its fit has the data: [`Self::drive_delay`]
    ///   (what earlier moves taught, else this move's stage-1 fit, else the config).
    ///   `direct` used to plan with the config until three lessons; on a drive that
    ///   lags its reference by more than `dead_time_s` that missed by v·Δτ, 60–120 mm
    ///   on a first 8 m move.
    pub fn delay(
        &self,
        profile: MotionProfile,
        config_s: f64,
        travel_s: Option<f64>,
    ) -> DelayInUse {
        // A drive faster than its config is plausible down to no delay at all (a
        // simulated axis, the default 0.15 s left on a fast drive): the fit, unlike
        // one ramp's, measures that over the whole move.
        let (_, hi) = delay_bounds_s(config_s);
        match (profile, travel_s) {
            (MotionProfile::Direct, Some(d)) if (0.0..=hi).contains(&d) => DelayInUse {
                delay_s: d,
                source: DelaySource::TravelFit,
            },
            _ => self.drive_delay(config_s),
        }
    }

    /// The braking distance a move of `profile` predicts from `v_mps` at ramp `a_mps2`
    /// and speed ratio `ratio`, m: the learned model once taught (learning on), else
    /// the configured table; `direct` waits for [`LEARNED_BRAKING_MIN_MEASUREMENTS`].
    ///
    /// Until then `direct` never predicts less than the trolley's own coast:
    /// `k·v·τ + k·v²/(2a)` with `tau_s` the delay its predictions use. A table that
    /// says less was not measured on this drive (the paper's table, kept by a
    /// config nobody commissioned, implies a 0.05 s coast where the drive shows
    /// 0.2 s: 13 mm short at 0.08 m/s), and `direct` has no creep to absorb it.
    pub fn braking_m(
        &self,
        profile: MotionProfile,
        (v_mps, a_mps2, ratio): (f64, f64, f64),
        tau_s: f64,
    ) -> f64 {
        let taught = self.braking.map_or(0, |b| b.measurements);
        match profile {
            MotionProfile::Direct if taught < LEARNED_BRAKING_MIN_MEASUREMENTS => {
                let table = self.model.table_distance_with_ratio_m(v_mps, a_mps2, ratio);
                let coast = ratio * v_mps * (tau_s + v_mps / (2.0 * a_mps2));
                if coast.is_finite() {
                    table.max(coast)
                } else {
                    table
                }
            }
            _ => self.model.distance_with_ratio_m(v_mps, a_mps2, ratio),
        }
    }

    /// What the configured table alone predicts (learning off), m.
    pub(super) fn table_prediction_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        self.model.table_distance_with_ratio_m(v_mps, a_mps2, ratio)
    }

    /// The configured table's coast at v_min and its own ramp: the braking fit's
    /// pseudo-measurement.
    pub(super) fn table_coast(&self, params: &PlannerParams) -> TableCoast {
        let v = params.v_min_mps();
        let a = self.model.a_table_mps2;
        TableCoast {
            v_mps: v,
            a_mps2: a,
            coast_m: self.table_prediction_m(v, a, 1.0) - v * v / (2.0 * a),
        }
    }

    /// Predicted d_b at v_min at the rope's nominal ramp a0 = v_max/t1, at speed
    /// ratio `ratio`, m.
    pub(super) fn predicted_braking_m(
        &self,
        params: &PlannerParams,
        rope_m: f64,
        ratio: f64,
    ) -> f64 {
        let a0 = params.v_max_mps() / sway_period_s(rope_m);
        self.model
            .distance_with_ratio_m(params.v_min_mps(), a0, ratio)
    }
}
