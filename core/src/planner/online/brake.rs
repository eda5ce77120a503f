//! The brake decision of the paper profile: stage 5 from the short profile's peak
//! (at the end of stage 1) and from the creep (the 4→5 switch on the laser).
//!
//! Both predict the brake with the braking model ([`BrakingModel`], a brake from
//! steady speed), corrected for what the brake they start is not:
//! - **off an up-ramp** (the short profile's peak; a creep shorter than the delay):
//!   the trolley is still on the ramp during the delay and travels
//!   [`ramp_in_m`] = k·a·τ²/2 less (1–2 mm at the short profile's period-long ramps,
//!   which made them stop short);
//! - **the speed ratio** k: the measured one; on a creep-only move that has none yet
//!   (a first move: its creep is too short for the 1.5 s creep fit) the creep's own
//!   slope from its settled part ([`crate::planner::estimate::creep_slope`]) rather than 1, since 2 % of
//!   slip is 4 mm of a period-long brake's ramp part at rope 4 m.
//!
//! [`BrakingModel`]: crate::planner::profile::BrakingModel

use super::{Plan, Planner, ProfileKind, Segment, Stage};
use crate::planner::estimate::creep_slope::CREEP_SETTLE_S;
use crate::planner::estimate::ramp_ratio::{RAMP_SETTLE_S, RAMP_UNTIL_V_MIN};
use crate::planner::profile::ramp_in_m;

impl Planner {
    /// Tell the learner the brake stage started ([`crate::planner::learn`]'s
    /// `brake_started`: the times, remaining, brake speed and ramp, ramp-in).
    pub(super) fn learn_brake_started(
        &mut self,
        at: (f64, f64, Option<f64>),
        brake: (f64, f64),
        ramp_in_per_ratio_m: f64,
    ) {
        if let Some(plan) = self.motion.plan {
            self.learn
                .brake_started((&plan, &self.speed_ratio), at, brake, ramp_in_per_ratio_m);
        }
    }

    /// The delay a switch compensates: the effective delay plus the half-cycle
    /// reference hold, s.
    fn switch_delay_s(&self) -> f64 {
        self.drive_delay_s() + 0.5 * self.clock.cycle_s
    }

    /// The speed ratio for a brake decision of the creep that began at `creep_t0_s`:
    /// the measured one, else (nothing measured yet) a creep-only move's own creep
    /// slope ([`crate::planner::estimate::creep_slope`]), else 1.
    fn brake_ratio(&self, plan: &Plan, creep_t0_s: f64) -> f64 {
        if self.speed_ratio.measured() || plan.kind != ProfileKind::CreepOnly {
            return self.speed_ratio.ratio();
        }
        self.creep_slope
            .ratio(creep_t0_s, plan.v_min_mps)
            .unwrap_or_else(|| self.stage1_ratio(plan, creep_t0_s))
    }

    /// The speed ratio of a short or creep-only move's stage 1 that ended at
    /// `ramp_end_s`: the measured one, else (nothing measured yet) the ramp's own
    /// curvature ([`crate::planner::estimate::ramp_ratio`]), else 1.
    fn stage1_ratio(&self, plan: &Plan, ramp_end_s: f64) -> f64 {
        if self.speed_ratio.measured() {
            return self.speed_ratio.ratio();
        }
        self.ramp_ratio
            .ratio(ramp_end_s, plan.accel_mps2)
            .unwrap_or_else(|| self.speed_ratio.ratio())
    }

    /// Feed this cycle's laser sample (its stamp and travel, `estimate::sample`) of stage 1
    /// of a short or creep-only move, before any ratio is measured, to its ramp fit:
    /// from the delay in use + [`RAMP_SETTLE_S`] on, to the ramp's end (a creep-only
    /// ramp: while the reference is at most [`RAMP_UNTIL_V_MIN`] × v_min, see
    /// [`crate::planner::estimate::ramp_ratio`]).
    pub(super) fn observe_stage1_ratio(&mut self, plan: &Plan, remaining: Option<f64>) {
        let seg = self.motion.seg;
        let (Stage::Accelerate, Some(_), Some((stamp_s, travelled))) =
            (self.motion.stage, remaining, self.laser.laser_sample)
        else {
            return;
        };
        if plan.kind == ProfileKind::Full || self.speed_ratio.measured() {
            return;
        }
        let from_s = seg.t0_s + self.drive_delay_s() + RAMP_SETTLE_S;
        let in_band = plan.kind == ProfileKind::Short
            || seg.speed_at(stamp_s) <= RAMP_UNTIL_V_MIN * plan.v_min_mps;
        if in_band && (from_s..=seg.t_end_s).contains(&stamp_s) {
            self.ramp_ratio.observe(seg.t_end_s, stamp_s, travelled);
        }
    }

    /// The short profile at its peak (end of stage 1 at `t_s`): close the loop on the
    /// stop with the brake ramp whose predicted distance equals the measured
    /// remaining, within ±20 % of the plan's ramp and at most a0.
    pub(super) fn brake_at_the_peak(
        &mut self,
        plan: &Plan,
        now_s: f64,
        t_s: f64,
        remaining: Option<f64>,
    ) {
        let tau = self.switch_delay_s();
        let k = self.stage1_ratio(plan, t_s);
        let a = remaining
            .and_then(|r| {
                // The brake starts at `t_s`; the laser was read at `now_s`, the
                // trolley that much further on.
                let from_t = r + k * plan.cruise_mps * (now_s - t_s).max(0.0);
                let steady = from_t + ramp_in_m(k, plan.accel_mps2, tau);
                self.learn
                    .model
                    .decel_for_distance(plan.cruise_mps, steady, k)
            })
            .unwrap_or(plan.accel_mps2)
            .clamp(
                0.8 * plan.accel_mps2,
                (1.25 * plan.accel_mps2).min(self.a0_mps2(plan)),
            );
        self.motion.stage = Stage::Brake;
        self.motion.seg = Segment::ramp(t_s, plan.cruise_mps, -a, plan.cruise_mps / a);
        let ramp_in_per_ratio = ramp_in_m(1.0, plan.accel_mps2, tau);
        self.learn_brake_started(
            (now_s, t_s, remaining),
            (plan.cruise_mps, a),
            ramp_in_per_ratio,
        );
    }

    /// The 4→5 switch `now_s` into the creep `creep` with `remaining_m` to go: brake
    /// when the remaining is at most the predicted brake distance (back-dated to the
    /// crossing). True when the brake started.
    pub(super) fn brake_from_the_creep(
        &mut self,
        plan: &Plan,
        creep: Segment,
        now_s: f64,
        remaining_m: f64,
    ) -> bool {
        if let (ProfileKind::CreepOnly, Some((stamp_s, travelled))) =
            (plan.kind, self.laser.laser_sample)
        {
            if stamp_s >= creep.t0_s + self.switch_delay_s() + CREEP_SETTLE_S {
                self.creep_slope.observe(creep.t0_s, stamp_s, travelled);
            }
        }
        let k = self.brake_ratio(plan, creep.t0_s);
        let a = plan.accel_mps2;
        let steady = self.learn.model.distance_with_ratio_m(plan.v_min_mps, a, k);
        let threshold = steady - k * self.creep_ramp_in_per_ratio_m(plan, now_s - creep.t0_s);
        // As the old `r <= threshold` guard: a NaN on either side keeps the creep
        // (the caller filters a non-finite laser; this keeps it so).
        let due = remaining_m <= threshold;
        if !due {
            return false;
        }
        let t = self.crossing_time(now_s, remaining_m, threshold, plan.v_min_mps);
        let ramp_in_per_ratio = self.creep_ramp_in_per_ratio_m(plan, t - creep.t0_s);
        self.motion.stage = Stage::Brake;
        self.motion.seg = Segment::ramp(t, plan.v_min_mps, -a, plan.v_min_mps / a);
        self.learn_brake_started(
            (now_s, t, Some(remaining_m)),
            (plan.v_min_mps, a),
            ramp_in_per_ratio,
        );
        true
    }

    /// [`ramp_in_m`] per unit ratio for a brake `creep_s` into the creep: the trolley
    /// follows the ramp before it (stage 1 up in the creep-only profile, stage 3 down
    /// in the full one) for the delay less the creep so far, m (0 once the creep is
    /// longer than the delay, the usual case).
    fn creep_ramp_in_per_ratio_m(&self, plan: &Plan, creep_s: f64) -> f64 {
        let behind_s = (self.switch_delay_s() - creep_s.max(0.0)).clamp(0.0, plan.t1_s);
        let a_in = match plan.kind {
            ProfileKind::CreepOnly => plan.accel_mps2,
            _ => -plan.accel_mps2,
        };
        ramp_in_m(1.0, a_in, behind_s)
    }
}
