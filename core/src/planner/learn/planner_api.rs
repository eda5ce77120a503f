//! The learning API of [`Planner`] and the hooks the online state machine calls at
//! its decision points (move start, 1→2, 4→5 / 1→5, 5→6, while arrived, stops).

use super::{
    braking_bounds_m, delay_bounds_s, BrakeStart, InUse, LearnError, LearnedState, Lesson,
    MoveRecord,
};
use crate::planner::estimate::braking::TableCoast;
use crate::planner::estimate::delay::{self, DelayFits, Ramp};
use crate::planner::estimate::settle::{Settle, StandstillDetector};
use crate::planner::estimate::{DelayFit, SpeedRatio};
use crate::planner::profile::sway_period_s;
use crate::planner::{PlanError, Planner, Stage};

impl Planner {
    /// Turn learning on/off (config `learning.enabled`); off = configured values only
    /// (dead time, braking table; the within-move slip estimate that predates learning
    /// stays). Takes effect at once at standstill, else at the next move start.
    pub fn set_learning_enabled(&mut self, on: bool) {
        self.learn.requested = on;
        if !self.stage.is_moving() {
            self.apply_learning_switch();
        }
    }

    /// True when learning is in effect.
    pub fn learning_enabled(&self) -> bool {
        self.learn.enabled
    }

    /// The effective drive delay in use right now, s (the config's until learned).
    pub fn delay_in_use_s(&self) -> f64 {
        self.effective_delay_s()
    }

    /// The speed ratio in use right now (1 until measured).
    pub fn speed_ratio_in_use(&self) -> f64 {
        self.speed_ratio.ratio()
    }

    /// Completed moves learned from since the last reset.
    pub fn learned_moves(&self) -> u16 {
        self.learn.moves
    }

    /// The braking distance the next move would use for a brake from `v_mps` at
    /// rope length `rope_m` (the rope's nominal ramp a0 = v_max/t1(rope)) and the
    /// speed ratio in use, m: the learned braking model once there is one (and
    /// learning is on), else the configured table. Read-only: for `crane-planner
    /// learned show` and the console.
    pub fn braking_distance_in_use_m(&self, v_mps: f64, rope_m: f64) -> f64 {
        let a0 = self.params.v_max_mps() / sway_period_s(rope_m);
        self.brake_model
            .distance_with_ratio_m(v_mps, a0, self.speed_ratio.ratio())
    }

    /// True when the learned braking model replaces the configured table.
    pub fn braking_learned(&self) -> bool {
        self.brake_model.learned.is_some()
    }

    /// Snapshot to persist.
    pub fn learned_state(&self) -> LearnedState {
        LearnedState {
            delay_s: self.learn.delay_fits.map(|f| f.mean_s),
            speed_ratio: self.learn.speed_ratio,
            braking: self.learn.braking,
            moves: self.learn.moves,
        }
    }

    /// Load persisted state (at standstill, at start-up). Implausible values (outside
    /// the documented bounds relative to the config, see [`super`]) are refused whole.
    pub fn restore_learned(&mut self, s: LearnedState) -> Result<(), LearnError> {
        if self.stage.is_moving() {
            return Err(LearnError::Moving);
        }
        let (lo, hi) = delay_bounds_s(self.params.dead_time_s());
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
        let braking = match s.braking {
            Some(fit) if fit.consistent() => fit.resolved(),
            Some(_) => None,
            None => None,
        };
        if s.braking.is_some() && braking.is_none() {
            return Err(LearnError::Braking(
                "parameters do not follow from the sums",
            ));
        }
        if let Some(fit) = &braking {
            let (now, was) = (self.table_coast(), fit.table_coast);
            let differs = |x: f64, y: f64| (x - y).abs() > 1e-9;
            if differs(was.v_mps, now.v_mps)
                || differs(was.a_mps2, now.a_mps2)
                || differs(was.coast_m, now.coast_m)
            {
                return Err(LearnError::Braking(
                    "learned against another braking table or v_min",
                ));
            }
            let (v, a) = (self.params.v_min_mps(), self.brake_model.a_table_mps2);
            let table = self.table_prediction_m(v, a, 1.0);
            let (lo, hi) = braking_bounds_m(table);
            if !(lo..=hi).contains(&fit.distance_m(v, a, 1.0)) {
                return Err(LearnError::Braking(
                    "predicted distance at v_min is too far from the configured table",
                ));
            }
        }
        self.learn.forget();
        let fits = s.delay_s.map(|d| DelayFits::restored(d, s.moves));
        self.learn.set_delay_fits(self.params.dead_time_s(), fits);
        self.learn.speed_ratio = s.speed_ratio;
        self.learn.braking = braking;
        self.learn.moves = s.moves;
        self.speed_ratio = SpeedRatio::default();
        self.apply_learning_switch();
        Ok(())
    }

    /// Command 4: forget everything learned (`PlanError::NotAllowed` while moving).
    pub fn forget_learned(&mut self) -> Result<(), PlanError> {
        if self.stage.is_moving() {
            return Err(PlanError::NotAllowed);
        }
        self.learn.forget();
        // The last move's slip fits go too: the ratio in use is 1 again.
        self.speed_ratio = SpeedRatio::default();
        self.apply_learning_switch();
        Ok(())
    }

    /// `Some(lesson)` once, after a move that taught something (poll every cycle; cheap).
    pub fn take_lesson(&mut self) -> Option<Lesson> {
        self.learn.lesson.take()
    }

    /// The shell tells the planner a move was disturbed (target change, stuck laser,
    /// fault): it will not teach. (Stops and faults through `stop()` already count.)
    pub fn mark_disturbed(&mut self) {
        if let Some(rec) = self.learn.current.as_mut() {
            rec.disturbed = true;
        }
    }

    /// Make the requested on/off state the one in effect (only at standstill or at a
    /// move start) and hand the learned values to the estimators.
    fn apply_learning_switch(&mut self) {
        self.learn.enabled = self.learn.requested;
        let on = self.learn.enabled;
        self.brake_model.learned = if on { self.learn.braking } else { None };
        if on {
            self.speed_ratio.set_prior(self.learn.speed_ratio);
        }
    }

    /// What the configured table alone predicts (learning off), m.
    pub(super) fn table_prediction_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        self.brake_model
            .table_distance_with_ratio_m(v_mps, a_mps2, ratio)
    }

    /// The configured table's coast at v_min and its own ramp: the braking fit's
    /// pseudo-measurement.
    pub(super) fn table_coast(&self) -> TableCoast {
        let v = self.params.v_min_mps();
        let a = self.brake_model.a_table_mps2;
        TableCoast {
            v_mps: v,
            a_mps2: a,
            coast_m: self.table_prediction_m(v, a, 1.0) - v * v / (2.0 * a),
        }
    }

    /// Predicted d_b at v_min at the rope's nominal ramp a0 = v_max/t1, m.
    fn predicted_braking_m(&self, rope_m: f64) -> f64 {
        let a0 = self.params.v_max_mps() / sway_period_s(rope_m);
        self.brake_model.distance_with_ratio_m(
            self.params.v_min_mps(),
            a0,
            self.speed_ratio.ratio(),
        )
    }

    // ---- hooks called by the online state machine ----

    /// At `start_move`, before the plan: close the previous move's record (it can no
    /// longer watch its standstill), apply a pending on/off, set the slip prior.
    pub(in crate::planner) fn learn_before_move(&mut self) {
        self.finish_move(Settle::GaveUp);
        self.apply_learning_switch();
    }

    /// At `start_move`, after the plan: open this move's record.
    pub(in crate::planner) fn learn_move_started(&mut self) {
        self.learn.current = Some(MoveRecord {
            before: InUse {
                delay_s: self.effective_delay_s(),
                speed_ratio: self.speed_ratio.ratio(),
            },
            stage1_fit: None,
            stage1_in_use_s: None,
            stage3_fit: None,
            disturbed: false,
            brake: None,
            settle: None,
        });
    }

    /// At the end of stage 1 of a full profile (1→2 or 1→3): take this move's stage-1
    /// delay when it is trustworthy and plausible; it is in use from now on.
    pub(in crate::planner) fn learn_stage1_done(&mut self) {
        let fit = self.plausible_fit(self.speed_ratio.stage1_delay_fit());
        // Weighed against the config (used only while nothing is learned).
        let config_s = self.params.dead_time_s();
        let in_use = fit.map(|f| {
            let var = delay::fit_variance_s2(&f, Ramp::Stage1, self.speed_ratio.slope_ratio());
            delay::delay_in_use_s(config_s, DelayFits::fold(None, f.delay_s, var))
        });
        if let Some(rec) = self.move_being_learned() {
            rec.stage1_fit = fit;
            rec.stage1_in_use_s = in_use;
        }
    }

    /// At the end of stage 3 (3→4): take this move's stage-3 delay when it is
    /// trustworthy and plausible; the move teaches it.
    pub(in crate::planner) fn learn_stage3_done(&mut self) {
        let fit = self.plausible_fit(self.speed_ratio.stage3_delay_fit());
        if let Some(rec) = self.move_being_learned() {
            rec.stage3_fit = fit;
        }
    }

    /// The record of the move in progress, while learning is on.
    fn move_being_learned(&mut self) -> Option<&mut MoveRecord> {
        if self.learn.enabled {
            self.learn.current.as_mut()
        } else {
            None
        }
    }

    /// A fitted ramp delay less the half-cycle reference hold (the switch adds it
    /// itself), kept only inside [`delay_bounds_s`].
    fn plausible_fit(&self, fit: Option<DelayFit>) -> Option<DelayFit> {
        let hold_s = 0.5 * self.cycle_s;
        let (lo, hi) = delay_bounds_s(self.params.dead_time_s());
        fit.map(|f| DelayFit {
            delay_s: f.delay_s - hold_s,
            ..f
        })
        .filter(|f| (lo..=hi).contains(&f.delay_s))
    }

    /// The brake stage started at `t_s` (≤ `now_s`) from `v_b` with ramp `a`;
    /// `remaining` is the laser's remaining distance at `now_s`; `ramp_in_per_ratio_m`
    /// is what this brake travels less than one from steady speed, per unit speed
    /// ratio ([`crate::planner::profile::ramp_in_m`]).
    pub(in crate::planner) fn learn_brake_started(
        &mut self,
        (now_s, t_s, remaining): (f64, f64, Option<f64>),
        (v_b_mps, a_mps2): (f64, f64),
        ramp_in_per_ratio_m: f64,
    ) {
        let (Some(plan), Some(r)) = (self.plan, remaining) else {
            return;
        };
        let ratio = self.speed_ratio.ratio();
        let ratio_measured =
            self.speed_ratio.fitted().is_some() || self.learn.speed_ratio.is_some();
        if let Some(rec) = self.learn.current.as_mut() {
            rec.brake = Some(BrakeStart {
                remaining_m: r + ratio * v_b_mps * (now_s - t_s).max(0.0),
                v_b_mps,
                a_mps2,
                ratio,
                ratio_measured,
                ramp_in_per_ratio_m,
                rope_m: plan.rope_length_m,
                target_m: plan.target_m,
                direction: plan.direction,
            });
        }
    }

    /// The reference reached 0 at `t_s` (5→6): watch for standstill from then on.
    pub(in crate::planner) fn learn_arrived(&mut self, t_s: f64) {
        if let Some(rec) = self.learn.current.as_mut() {
            if rec.brake.is_some() && !rec.disturbed {
                rec.settle = Some(StandstillDetector::new(t_s));
            }
        }
    }

    /// Every cycle while arrived: feed the standstill watch; the lesson when it ends.
    pub(in crate::planner) fn learn_observe_arrived(&mut self, now_s: f64, position_m: f64) {
        if let Some(settle) = self.learn.watch_standstill(now_s, position_m) {
            self.finish_move(settle);
        }
    }

    /// A stop (command, fault, lost laser, shutdown): this move teaches nothing.
    pub(in crate::planner) fn learn_disturbed(&mut self) {
        self.mark_disturbed();
    }

    /// Teach what the finished move measured and leave the lesson to be taken.
    fn finish_move(&mut self, settle: Settle) {
        let Some(rec) = self.learn.current.take() else {
            return;
        };
        if rec.disturbed || !self.learn.enabled {
            return;
        }
        let rope_m = rec.brake.map_or(self.sway_rope_m, |b| b.rope_m);
        let braking_before = self.predicted_braking_m(rope_m);
        let mut taught = false;
        // Both ramps' fits teach, each by its variance: stage 3's is the ramp whose
        // delay the 2→3 switch compensates; stage 1's counts for less when its
        // curvature shows a ramp at the drive's limit (see `delay`). Stage 3 first:
        // the outlier bound then applies to stage 1 on a first lesson.
        let k = self.speed_ratio.slope_ratio();
        let weighed =
            |f: Option<DelayFit>, ramp| f.map(|f| (f.delay_s, delay::fit_variance_s2(&f, ramp, k)));
        let fits = [
            weighed(rec.stage3_fit, Ramp::Stage3),
            weighed(rec.stage1_fit, Ramp::Stage1),
        ];
        taught |= self.learn.teach_delay(self.params.dead_time_s(), &fits);
        if let Some(k) = self.speed_ratio.fitted() {
            self.learn.speed_ratio = Some(k);
            taught = true;
        }
        let measured = match (settle, rec.brake) {
            (Settle::Still(x), Some(b)) => self.teach_braking(&b, x),
            _ => None,
        };
        taught |= measured.is_some();
        if !taught {
            return;
        }
        self.learn.moves = self.learn.moves.saturating_add(1);
        self.brake_model.learned = self.learn.braking;
        self.learn.lesson = Some(Lesson {
            delay_s: (rec.before.delay_s, self.effective_delay_s()),
            speed_ratio: (rec.before.speed_ratio, self.speed_ratio.ratio()),
            braking_distance_m: (braking_before, self.predicted_braking_m(rope_m)),
            measured_braking_m: measured,
            measured_delay_s: (
                rec.stage1_fit.map(|f| f.delay_s),
                rec.stage3_fit.map(|f| f.delay_s),
            ),
            delay_fits: (rec.stage1_fit, rec.stage3_fit),
            moves: self.learn.moves,
        });
    }

    /// True while arrived and still watching for the standstill that ends the braking
    /// measurement (for tests and diagnostics).
    pub fn learning_watch_pending(&self) -> bool {
        self.stage == Stage::Arrived
            && self
                .learn
                .current
                .and_then(|r| r.settle)
                .is_some_and(|s| s.state() == Settle::Watching)
    }
}
