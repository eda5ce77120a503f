//! What the learner hands the shell to persist, and takes back at start-up.

use super::{braking_bounds_m, delay_bounds_s, LearnError, LearnedState, Learner};
use crate::planner::estimate::delay::DelayFits;
use crate::planner::estimate::SpeedRatio;
use crate::planner::PlannerParams;

impl Learner {
    /// Snapshot to persist.
    pub(in crate::planner) fn state(&self) -> LearnedState {
        LearnedState {
            delay_s: self.delay_fits.map(|f| f.mean_s),
            speed_ratio: self.speed_ratio,
            braking: self.braking_facts,
            moves: self.moves,
        }
    }

    /// Load persisted state (the caller checks standstill). Implausible values (outside
    /// the documented bounds relative to the config, see [`super`]) are refused
    /// whole; on success the move's speed-ratio estimator starts afresh.
    pub(in crate::planner) fn restore(
        &mut self,
        params: &PlannerParams,
        s: LearnedState,
        ratio: &mut SpeedRatio,
    ) -> Result<(), LearnError> {
        let (lo, hi) = delay_bounds_s(params.dead_time_s());
        if let Some(d) = s.delay_s {
            if !(d.is_finite() && (lo..=hi).contains(&d)) {
                return Err(LearnError::Delay(d, lo, hi));
            }
        }
        if let Some(k) = s.speed_ratio {
            if !SpeedRatio::plausible(k) {
                return Err(LearnError::SpeedRatio(k));
            }
        }
        let fit = s.braking.map(|b| b.to_fit());
        let braking = match fit {
            Some(fit) if fit.consistent() => fit.resolved(),
            Some(_) => None,
            None => None,
        };
        if s.braking.is_some() && braking.is_none() {
            return Err(LearnError::Braking(
                "coefficients do not follow from what the brakes measured",
            ));
        }
        if let Some(fit) = &braking {
            let (now, was) = (self.table_coast(params), fit.table_coast);
            let differs = |x: f64, y: f64| (x - y).abs() > 1e-9;
            if differs(was.v_mps, now.v_mps)
                || differs(was.a_mps2, now.a_mps2)
                || differs(was.coast_m, now.coast_m)
            {
                return Err(LearnError::Braking(
                    "learned against another braking table or v_min",
                ));
            }
            let (v, a) = (params.v_min_mps(), self.model.a_table_mps2);
            let table = self.table_prediction_m(v, a, 1.0);
            let (lo, hi) = braking_bounds_m(table);
            if !(lo..=hi).contains(&fit.distance_m(v, a, 1.0)) {
                return Err(LearnError::Braking(
                    "predicted distance at v_min is too far from the configured table",
                ));
            }
        }
        self.forget();
        let fits = s.delay_s.map(|d| DelayFits::restored(d, s.moves));
        self.set_delay_fits(params.dead_time_s(), fits);
        self.speed_ratio = s.speed_ratio;
        self.braking = braking;
        self.braking_facts = braking.and(s.braking);
        self.moves = s.moves;
        *ratio = SpeedRatio::default();
        self.apply_switch(ratio);
        Ok(())
    }

    /// Command 4: forget everything learned; the move's slip fits go too (the ratio in
    /// use is 1 again). The caller checks standstill.
    pub(in crate::planner) fn reset(&mut self, ratio: &mut SpeedRatio) {
        self.forget();
        *ratio = SpeedRatio::default();
        self.apply_switch(ratio);
    }
}
