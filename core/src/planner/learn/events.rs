//! The motion state machine's events, as the learner hears them: move start, end of
//! stage 1 (1→2) and stage 3 (3→4), brake start (4→5 / 1→5), arrival (5→6), every
//! cycle while arrived, and a disturbance (stop, fault, hoisting, the shell's word).
//! The state machine calls these; the learner never reaches into it.

use super::{delay_bounds_s, BrakeStart, InUse, Learner, Lesson, MoveRecord};
use crate::planner::estimate::delay::{self, DelayFits, Ramp};
use crate::planner::estimate::settle::{Settle, StandstillDetector};
use crate::planner::estimate::{DelayFit, SpeedRatio};
use crate::planner::profile::Plan;
use crate::planner::PlannerParams;

/// What the learner reads of the planner at an event.
#[derive(Debug, Clone, Copy)]
pub(in crate::planner) struct Drive<'a> {
    pub params: &'a PlannerParams,
    /// The move's speed-ratio estimator (its fits and the ratio in use).
    pub ratio: &'a SpeedRatio,
    /// The smoothed control cycle, s.
    pub cycle_s: f64,
}

impl Learner {
    /// Make the requested on/off state the one in effect (only at standstill or at a
    /// move start) and hand the learned values to the estimators.
    pub(in crate::planner) fn apply_switch(&mut self, ratio: &mut SpeedRatio) {
        self.enabled = self.requested;
        self.model.learned = if self.enabled { self.braking } else { None };
        if self.enabled {
            ratio.set_prior(self.speed_ratio);
        }
    }

    /// At a move start, before the plan: close the previous move's record (it can no
    /// longer watch its standstill); the caller then applies a pending on/off
    /// ([`Self::apply_switch`]).
    pub(in crate::planner) fn close_previous_move(&mut self, drive: Drive<'_>, rope_m: f64) {
        self.finish_move(drive, rope_m, Settle::GaveUp);
    }

    /// At a move start, after the plan: open this move's record.
    pub(in crate::planner) fn move_started(&mut self, drive: Drive<'_>) {
        self.current = Some(MoveRecord {
            before: InUse {
                delay_s: self.drive_delay(drive.params.dead_time_s()).delay_s,
                speed_ratio: drive.ratio.ratio(),
            },
            stage1_fit: None,
            stage1_in_use_s: None,
            stage3_fit: None,
            disturbed: false,
            brake: None,
            settle: None,
        });
    }

    /// End of stage 1 of a full profile (1→2 or 1→3): take this move's stage-1 delay
    /// when it is trustworthy and plausible; it is in use from now on.
    pub(in crate::planner) fn stage1_done(&mut self, drive: Drive<'_>) {
        let fit = plausible_fit(drive, drive.ratio.stage1_delay_fit());
        // Weighed against the config (used only while nothing is learned).
        let config_s = drive.params.dead_time_s();
        let in_use = fit.map(|f| {
            let var = delay::fit_variance_s2(&f, Ramp::Stage1, drive.ratio.slope_ratio());
            delay::delay_in_use_s(config_s, DelayFits::fold(None, f.delay_s, var))
        });
        if let Some(rec) = self.move_being_learned() {
            rec.stage1_fit = fit;
            rec.stage1_in_use_s = in_use;
        }
    }

    /// End of stage 3 (3→4): take this move's stage-3 delay when it is trustworthy and
    /// plausible; the move teaches it.
    pub(in crate::planner) fn stage3_done(&mut self, drive: Drive<'_>) {
        let fit = plausible_fit(drive, drive.ratio.stage3_delay_fit());
        if let Some(rec) = self.move_being_learned() {
            rec.stage3_fit = fit;
        }
    }

    /// The brake stage of `plan` started at `t_s` (≤ `now_s`) from `v_b` with ramp
    /// `a`; `remaining` is the laser's remaining distance at `now_s`;
    /// `ramp_in_per_ratio_m` is what this brake travels less than one from steady
    /// speed, per unit speed ratio ([`crate::planner::profile::ramp_in_m`]).
    pub(in crate::planner) fn brake_started(
        &mut self,
        (plan, ratio): (&Plan, &SpeedRatio),
        (now_s, t_s, remaining): (f64, f64, Option<f64>),
        (v_b_mps, a_mps2): (f64, f64),
        ramp_in_per_ratio_m: f64,
    ) {
        let Some(r) = remaining else { return };
        let k = ratio.ratio();
        let ratio_measured = ratio.fitted().is_some() || self.speed_ratio.is_some();
        if let Some(rec) = self.current.as_mut() {
            rec.brake = Some(BrakeStart {
                remaining_m: r + k * v_b_mps * (now_s - t_s).max(0.0),
                v_b_mps,
                a_mps2,
                ratio: k,
                ratio_measured,
                ramp_in_per_ratio_m,
                rope_m: plan.rope_length_m,
                target_m: plan.target_m,
                direction: plan.direction,
            });
        }
    }

    /// The reference reached 0 at `t_s` (5→6): watch for standstill from then on.
    pub(in crate::planner) fn arrived(&mut self, t_s: f64) {
        if let Some(rec) = self.current.as_mut() {
            if rec.brake.is_some() && !rec.disturbed {
                rec.settle = Some(StandstillDetector::new(t_s));
            }
        }
    }

    /// Every cycle while arrived: feed the standstill watch; teach when it ends.
    pub(in crate::planner) fn observe_arrived(
        &mut self,
        drive: Drive<'_>,
        rope_m: f64,
        now_s: f64,
        position_m: f64,
    ) {
        if let Some(settle) = self.watch_standstill(now_s, position_m) {
            self.finish_move(drive, rope_m, settle);
        }
    }

    /// The move was disturbed (a stop, a fault, hoisting, the shell's word): it will
    /// not teach.
    pub(in crate::planner) fn disturbed(&mut self) {
        if let Some(rec) = self.current.as_mut() {
            rec.disturbed = true;
        }
    }

    /// True while watching for the standstill that ends the braking measurement.
    pub(in crate::planner) fn watch_pending(&self) -> bool {
        self.current
            .and_then(|r| r.settle)
            .is_some_and(|s| s.state() == Settle::Watching)
    }

    /// The record of the move in progress, while learning is on.
    fn move_being_learned(&mut self) -> Option<&mut MoveRecord> {
        if self.enabled {
            self.current.as_mut()
        } else {
            None
        }
    }

    /// Teach what the finished move measured and leave the lesson to be taken;
    /// `rope_m` is the rope for the braking prediction when the move did not brake.
    fn finish_move(&mut self, drive: Drive<'_>, rope_m: f64, settle: Settle) {
        let Some(rec) = self.current.take() else {
            return;
        };
        if rec.disturbed || !self.enabled {
            return;
        }
        let (params, ratio) = (drive.params, drive.ratio);
        let rope_m = rec.brake.map_or(rope_m, |b| b.rope_m);
        let braking_before = self.predicted_braking_m(params, rope_m, ratio.ratio());
        let mut taught = false;
        // Both ramps' fits teach, each by its variance: stage 3's is the ramp whose
        // delay the 2→3 switch compensates; stage 1's counts for less when its
        // curvature shows a ramp at the drive's limit (see `delay`). Stage 3 first:
        // the outlier bound then applies to stage 1 on a first lesson.
        let k = ratio.slope_ratio();
        let weighed =
            |f: Option<DelayFit>, ramp| f.map(|f| (f.delay_s, delay::fit_variance_s2(&f, ramp, k)));
        let fits = [
            weighed(rec.stage3_fit, Ramp::Stage3),
            weighed(rec.stage1_fit, Ramp::Stage1),
        ];
        taught |= self.teach_delay(params.dead_time_s(), &fits);
        if let Some(k) = ratio.fitted() {
            self.speed_ratio = Some(k);
            taught = true;
        }
        let measured = match (settle, rec.brake) {
            (Settle::Still(x), Some(b)) => self.teach_braking(drive, &b, x),
            _ => None,
        };
        taught |= measured.is_some();
        if !taught {
            return;
        }
        self.moves = self.moves.saturating_add(1);
        self.model.learned = self.braking;
        self.lesson = Some(Lesson {
            delay_s: (
                rec.before.delay_s,
                self.drive_delay(params.dead_time_s()).delay_s,
            ),
            speed_ratio: (rec.before.speed_ratio, ratio.ratio()),
            braking_distance_m: (
                braking_before,
                self.predicted_braking_m(params, rope_m, ratio.ratio()),
            ),
            measured_braking_m: measured,
            measured_delay_s: (
                rec.stage1_fit.map(|f| f.delay_s),
                rec.stage3_fit.map(|f| f.delay_s),
            ),
            delay_fits: (rec.stage1_fit, rec.stage3_fit),
            moves: self.moves,
        });
    }
}

/// A fitted ramp delay less the half-cycle reference hold (the switch adds it
/// itself), kept only inside [`delay_bounds_s`].
fn plausible_fit(drive: Drive<'_>, fit: Option<DelayFit>) -> Option<DelayFit> {
    let hold_s = 0.5 * drive.cycle_s;
    let (lo, hi) = delay_bounds_s(drive.params.dead_time_s());
    fit.map(|f| DelayFit {
        delay_s: f.delay_s - hold_s,
        ..f
    })
    .filter(|f| (lo..=hi).contains(&f.delay_s))
}
