//! The online five-stage planner: time-based ramps, laser-based stage switches.
//!
//! Every reference is a function of the elapsed time since the stage started (so
//! cycle jitter does not change the profile); the 2→3 and 4→5 switches are taken
//! from the laser, back-dated to the interpolated crossing instant (at most to the
//! previous cycle) so the 10 ms cycle does not quantise the switch point.

use super::estimate::{self, RatioWindow};
use super::learn::Learner;
use super::profile::{plan_move_with_delay, Plan, ProfileKind, Segment};
use super::sway::SwayModel;
use super::{
    LaserSample, MotionProfile, MoveRequest, PlanError, PlannerParams, SpeedController, Stage,
    StepOutput,
};

/// What the learner reads of the planner at an event ([`crate::planner::learn::Drive`]): a macro, not a
/// method, so that it borrows only these fields beside `self.learn`.
macro_rules! drive {
    ($planner:expr) => {
        crate::planner::learn::Drive {
            params: &$planner.params,
            ratio: &$planner.speed_ratio,
            cycle_s: $planner.clock.cycle_s,
        }
    };
}

mod brake;
mod direct;
mod direct_dip;
mod direct_move;
mod direct_start;
mod direct_trim;
mod inputs;
mod learning;
mod motion;
mod rope;
mod stop;

use inputs::{Clock, Inputs, LaserInput};
use motion::{Motion, Run};
use rope::RopeState;

pub use rope::ROPE_CHANGE_DISTURBS_M;

/// A laser reading missing (non-finite) this long during a move triggers a
/// controlled stop: the planner cannot position blind.
pub const POSITION_LOSS_STOP_S: f64 = 0.2;

/// Moves shorter than this are reported arrived without moving, m.
pub const MIN_MOVE_M: f64 = 5e-4;

/// The paper's planner for one axis. See the module docs.
///
/// - Start: t1 = 2π·sqrt(l/g) from the rope length; the profile ([`ProfileKind`]) is
///   the paper's with `v_c = v_max`, or shrunk for short moves (lower `v_c` with
///   `a = v_c/t1`; creep-only; or a peak below v_min braked at t1 with the brake
///   ramp chosen so the predicted distance equals the measured remaining).
/// - Switches: 2→3 at remaining ≤ k·(s3 + s4 + (v_c − v_min)·τ' − a·(τ' − c)₊²/2) + s5
///   with τ' = τ + cycle/2 and c the cruise time so far, 4→5 at remaining ≤ s5 =
///   d_b(v_min, a) (table, ramp part exchanged for `a`, scaled by the measured speed
///   ratio k, see [`super::estimate::ratio`]). For these two switches a laser value is moved on
///   by the stage speed for its age, `now_s` less its stamp (its first arrival:
///   [`LaserSample`], [`super::estimate::sample`]); the fits take (stamp, value) samples.
/// - τ is `drive_delay_s` (the learner's best estimate, `learn::in_use`): with learning on ([`super::learn`]) the learned
///   one (earlier moves' fits weighed against the config), else this move's stage-1 delay from the 1→2
///   transition on, else the configured one; the braking model is the learned one once
///   a move has taught it.
/// - Moves are accepted only from `Idle` or `Arrived`: a `start_move` while moving
///   returns [`PlanError::NotAllowed`] and changes nothing (the product refuses
///   retargeting mid-move; stop first). Parameters are always valid (only
///   [`PlannerParams::new`] builds them), so no move is refused for them.
/// - Bad inputs, checked once per cycle (`online::inputs`, `Inputs::sanitize`; `stop`
///   and `halt` read the same clock): a non-finite or backwards clock means no time passes
///   (the reference holds); a non-finite position skips the laser switches (time
///   ramps go on) and, after [`POSITION_LOSS_STOP_S`], starts a controlled stop; a
///   non-finite or non-positive rope length keeps the last good one (sway estimate
///   and plan). The output is never NaN and |v| ≤ v_max.
/// - Hoisting while travelling (`online::rope`): with the paper profile the plan's
///   t1, ramps and thresholds follow the live rope length every cycle.
#[derive(Debug, Clone)]
pub struct Planner {
    params: PlannerParams,
    /// The move: plan, stage, speed piece, and the profile running it.
    motion: Motion,
    /// What the axis learned about its crane, and the braking model in use
    /// ([`super::learn`]).
    learn: Learner,
    /// Speed ratio measured/commanded (slip) used for the 2→3 switch.
    speed_ratio: estimate::SpeedRatio,
    /// The creep's own speed fit for the 4→5 switch of a creep-only move.
    creep_slope: estimate::CreepSlope,
    /// Stage 1's own ratio fit for the brake of a short or creep-only move.
    ramp_ratio: estimate::RampRatio,
    clock: Clock,
    laser: LaserInput,
    rope: RopeState,
    sway: SwayModel,
    /// The swing the next move starts from ([`Planner::set_start_sway`]).
    start_sway: Option<crate::planner::sway::StartSway>,
    /// The sensor's fused sway this cycle ([`Planner::set_measured_sway`]).
    measured_sway: Option<crate::planner::sway::StartSway>,
}

impl Planner {
    pub fn new(params: PlannerParams) -> Self {
        // Finite and > 0: `PlannerParams::new` checked it.
        let rope = params.braking_table_rope_length_m();
        Self {
            learn: Learner::new(&params),
            params,
            motion: Motion::default(),
            speed_ratio: Default::default(),
            creep_slope: estimate::CreepSlope::default(),
            ramp_ratio: estimate::RampRatio::default(),
            clock: Clock::default(),
            laser: LaserInput::default(),
            rope: RopeState::at(rope),
            sway: SwayModel::default(),
            start_sway: None,
            measured_sway: None,
        }
    }
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }
    /// The plan of the current (or last) move.
    pub fn plan(&self) -> Option<&Plan> {
        self.motion.plan.as_ref()
    }
    pub fn t1_s(&self) -> Option<f64> {
        self.motion.plan.map(|p| p.t1_s)
    }
    pub fn accel_mps2(&self) -> Option<f64> {
        self.motion.plan.map(|p| p.accel_mps2)
    }
    pub fn cruise_speed_mps(&self) -> Option<f64> {
        self.motion.plan.map(|p| p.cruise_mps)
    }
    /// Largest |acceleration| any reference ramp of this move uses, m/s².
    pub fn max_accel_mps2(&self) -> f64 {
        if let Run::Direct(d) = self.motion.run {
            return d.max_accel_mps2();
        }
        self.motion
            .plan
            .map_or(0.0, |p| p.accel_mps2.max(self.a0_mps2(&p)))
    }
    /// Model sway estimate, rad.
    pub fn sway_rad(&self) -> f64 {
        self.sway.theta_rad()
    }
    /// The slip factor (measured/commanded speed) the last 2→3 switch used.
    pub fn speed_ratio(&self) -> f64 {
        self.speed_ratio.ratio()
    }

    /// Nominal a0 = v_max/t1 for the move's rope: the bound on every ramp.
    fn a0_mps2(&self, plan: &Plan) -> f64 {
        self.params.v_max_mps() / plan.t1_s
    }

    /// The laser-based switch instant: back-dated from `now` by the time the
    /// reference speed needed to cover the overshoot past `threshold`, but never
    /// before the previous cycle or the current stage's start.
    fn crossing_time(&self, now_s: f64, remaining_m: f64, threshold_m: f64, speed_mps: f64) -> f64 {
        let earliest = self
            .clock
            .last_now_s
            .unwrap_or(now_s)
            .max(self.motion.seg.t0_s)
            .min(now_s);
        let back_s = if speed_mps > 0.0 {
            (threshold_m - remaining_m) / speed_mps
        } else {
            0.0
        };
        (now_s - back_s.max(0.0)).max(earliest)
    }

    /// Take every stage transition due at `now` (several can fall in one cycle).
    fn advance(&mut self, now_s: f64, remaining: Option<f64>) {
        let Some(plan) = self.motion.plan else { return };
        self.observe_stage1_ratio(&plan, remaining);
        for _ in 0..8 {
            let seg = self.motion.seg;
            match self.motion.stage {
                Stage::Accelerate if seg.is_done(now_s) => {
                    let t = seg.t_end_s;
                    match plan.kind {
                        ProfileKind::Short => self.brake_at_the_peak(&plan, now_s, t, remaining),
                        ProfileKind::CreepOnly => {
                            self.motion.stage = Stage::Creep;
                            self.motion.seg = Segment::constant(t, plan.v_min_mps);
                        }
                        ProfileKind::Full => {
                            self.learn.stage1_done(drive!(self));
                            let threshold = self.switch_threshold(&plan, 0.0);
                            if remaining.is_some_and(|r| r <= threshold) {
                                self.enter_decelerate(&plan, t);
                            } else {
                                self.motion.stage = Stage::Cruise;
                                self.motion.seg = Segment::constant(t, plan.cruise_mps);
                            }
                        }
                    }
                }
                Stage::Cruise => match remaining {
                    Some(r) if r <= self.switch_threshold(&plan, now_s - seg.t0_s) => {
                        let threshold = self.switch_threshold(&plan, now_s - seg.t0_s);
                        let t = self.crossing_time(now_s, r, threshold, plan.cruise_mps);
                        self.enter_decelerate(&plan, t);
                    }
                    _ => return,
                },
                Stage::Decelerate if seg.is_done(now_s) => {
                    self.learn.stage3_done(drive!(self));
                    self.motion.stage = Stage::Creep;
                    self.motion.seg = Segment::constant(seg.t_end_s, plan.v_min_mps);
                }
                Stage::Creep => {
                    let braked =
                        remaining.is_some_and(|r| self.brake_from_the_creep(&plan, seg, now_s, r));
                    if !braked {
                        return;
                    }
                }
                Stage::Brake if seg.is_done(now_s) => {
                    self.motion.stage = Stage::Arrived;
                    self.motion.seg = Segment::constant(seg.t_end_s, 0.0);
                    self.learn.arrived(seg.t_end_s);
                    return;
                }
                Stage::Stopping if seg.is_done(now_s) => match self.take_queued() {
                    Some(next) => self.motion.seg = next,
                    None => {
                        self.motion.stage = Stage::Idle;
                        self.motion.seg = Segment::constant(seg.t_end_s, 0.0);
                        return;
                    }
                },
                _ => return,
            }
        }
    }

    /// 2→3 threshold with the measured speed ratio k applied to the travelled parts:
    /// k·(s3 + s4 + (v_c − v_min)·τ − a·(τ − c)²/2) + s5 (the table s5 already holds
    /// the real drive), `c` = `cruise_s`, the time the reference has cruised so far.
    ///
    /// τ is the effective delay in use ([`Self::drive_delay_s`]). The reference is
    /// held for a cycle, which delays every ramp by half a cycle on average: that is
    /// added to it. The (v_c − v_min)·τ term assumes the trolley runs at v_c during
    /// the τ after the switch; on a cruise shorter than τ (a shrunk profile: about
    /// v_min·τ/v_c long) it is still on its delayed stage-1 ramp for τ − c of them,
    /// which covers a·(τ − c)²/2 less (20 mm at rope 1 m and τ = 0.3 s: without it the
    /// creep ran 0.2 s long).
    fn switch_threshold(&self, plan: &Plan, cruise_s: f64) -> f64 {
        let k = self.speed_ratio.ratio();
        let tau = self.drive_delay_s() + 0.5 * self.clock.cycle_s;
        let comp = (plan.cruise_mps - plan.v_min_mps).max(0.0) * tau;
        let behind_s = (tau - cruise_s.max(0.0)).clamp(0.0, plan.t1_s);
        let ramp_lag = 0.5 * plan.accel_mps2 * behind_s * behind_s;
        k * (plan.decel_and_creep_m() + comp - ramp_lag) + self.brake_threshold(plan)
    }

    /// The drive delay the paper profile compensates (2→3 switch, short-move
    /// profile), s: the learner's best estimate ([`Learner::drive_delay`]).
    /// Excludes the half-cycle reference hold, which is added where it applies.
    pub(super) fn drive_delay_s(&self) -> f64 {
        self.learn.drive_delay(self.params.dead_time_s()).delay_s
    }

    /// 4→5 threshold: s5 = d_b(v_min, a) at the measured speed ratio.
    fn brake_threshold(&self, plan: &Plan) -> f64 {
        let k = self.speed_ratio.ratio();
        self.learn
            .model
            .distance_with_ratio_m(plan.v_min_mps, plan.accel_mps2, k)
    }

    /// How far the trolley has moved since a laser value `stale_s` old arrived, in
    /// the two constant-speed stages whose end is switched on the laser (paper
    /// profile; see [`super::estimate::sample`]), m.
    fn stale_travel_m(&self, stale_s: f64) -> f64 {
        match self.motion.stage {
            Stage::Cruise | Stage::Creep
                if matches!(self.motion.run, Run::Paper { .. }) && stale_s > 0.0 =>
            {
                self.speed_ratio.ratio() * self.motion.seg.v0_mps * stale_s
            }
            _ => 0.0,
        }
    }

    /// The ramp queued behind the running piece of a paper stop, taken.
    fn take_queued(&mut self) -> Option<Segment> {
        match &mut self.motion.run {
            Run::Paper { queued } => queued.take(),
            Run::Direct(_) => None,
        }
    }

    fn enter_decelerate(&mut self, plan: &Plan, t_s: f64) {
        self.motion.stage = Stage::Decelerate;
        self.motion.seg = Segment::ramp(t_s, plan.cruise_mps, -plan.accel_mps2, plan.t3_s);
    }
}

impl SpeedController for Planner {
    fn start_move(&mut self, request: MoveRequest) -> Result<(), PlanError> {
        // Invalid parameters, refused here with `NotAllowed` until `PlannerParams::new`
        // validated every rule, can no longer reach a planner: that refusal is unreachable.
        // Handed over for this move only: a refused move drops it too.
        let start_sway = self.start_sway.take();
        if !matches!(self.motion.stage, Stage::Idle | Stage::Arrived) {
            return Err(PlanError::NotAllowed);
        }
        request.check()?;
        let MoveRequest {
            now_s,
            position_m,
            target_m,
            rope_length_m,
        } = request;
        let direct = match self.params.profile() {
            MotionProfile::Paper => None,
            MotionProfile::Direct => Some(
                self.plan_direct(now_s, rope_length_m)
                    .ok_or(PlanError::BadRopeLength)?,
            ),
        };
        self.learn
            .close_previous_move(drive!(self), self.rope.sway_rope_m);
        self.learn.apply_switch(&mut self.speed_ratio);
        let plan = plan_move_with_delay(
            &self.params,
            &self.learn.model,
            self.drive_delay_s(),
            position_m,
            target_m,
            rope_length_m,
        );
        self.motion.run = Run::Paper { queued: None };
        let mut plan = plan;
        if let Some(d) = &direct {
            plan.accel_mps2 = d.accel_mps2();
            plan.cruise_mps = d.peak_mps();
        }
        self.motion.plan = Some(plan);
        self.rope.sway_rope_m = rope_length_m;
        self.rope.move_rope_m = rope_length_m;
        self.rope.hoisted = false;
        self.rope.rope_track.reset(now_s, rope_length_m);
        self.laser.last_remaining_m = target_m - position_m;
        self.laser.position_lost_since_s = None;
        self.speed_ratio.reset();
        if self.learn.enabled {
            self.speed_ratio.set_prior(self.learn.speed_ratio);
        }
        self.learn.move_started(drive!(self));
        if self.clock.last_now_s.is_none_or(|t| t > now_s) {
            self.clock.last_now_s = Some(now_s);
        }
        if plan.distance_m < MIN_MOVE_M {
            self.motion.stage = Stage::Arrived;
            self.motion.seg = Segment::constant(now_s, 0.0);
        } else if let Some(d) = direct {
            self.start_sway = start_sway;
            self.start_direct(now_s, d);
        } else {
            self.motion.stage = Stage::Accelerate;
            self.motion.seg = Segment::ramp(now_s, 0.0, plan.accel_mps2, plan.t1_s);
        }
        self.start_sway = None;
        Ok(())
    }

    fn stop(&mut self, now_s: f64) {
        let now_s = self.clock.read(now_s);
        if let Run::Paper { .. } = self.motion.run {
            self.advance(now_s, None);
        }
        self.begin_stop(now_s);
    }

    fn step(&mut self, now_s: f64, position_m: f64, rope_length_m: f64) -> StepOutput {
        self.step_sampled(
            now_s,
            LaserSample::read_at(position_m, now_s),
            rope_length_m,
        )
    }

    fn step_sampled(&mut self, now_s: f64, laser: LaserSample, rope_length_m: f64) -> StepOutput {
        let last = self.clock.last_now_s;
        let input = Inputs::sanitize(&self.clock, &mut self.laser, now_s, laser, rope_length_m);
        let now_s = input.now_s;
        self.laser.laser_sample = None;
        self.laser.landed_sample = None;
        let remaining = match (self.motion.plan, input.laser) {
            (Some(p), Some((position_m, seen))) => {
                self.laser.position_lost_since_s = None;
                self.laser.last_remaining_m = p.target_m - position_m;
                let travelled = p.direction * (position_m - p.start_position_m);
                // The direct profile takes values as read (`estimate::sample`): its fits
                // and the delay it learns are timed by the reading cycle, as its
                // switch, which does not move values on by their age.
                let stamp_s = match self.motion.run {
                    Run::Direct(_) => now_s,
                    Run::Paper { .. } => seen.stamp_s,
                };
                self.laser.laser_sample = Some((stamp_s, travelled));
                self.laser.landed_sample = Some((seen.stamp_s, travelled));
                Some(p.direction * self.laser.last_remaining_m - self.stale_travel_m(seen.age_s))
            }
            _ => None,
        };
        if let Some(rope_m) = input.rope_m {
            self.rope.sway_rope_m = rope_m;
            self.follow_rope(now_s, rope_m, remaining);
        }
        let plan = self.motion.plan;
        if self.motion.stage.is_moving() {
            if let (Some(p), Some((stamp_s, travelled))) = (plan, self.laser.laser_sample) {
                let v_min = p.v_min_mps;
                // A cruise with a dip in it is no steady speed for the ratio.
                let window = match (self.motion.run, ratio_window(self.motion.stage)) {
                    (Run::Direct(d), RatioWindow::Cruise) if d.mv.dip.is_some() => {
                        RatioWindow::Other
                    }
                    (_, w) => w,
                };
                self.speed_ratio
                    .observe(window, stamp_s, self.motion.seg, v_min, travelled);
            }
            if remaining.is_none() {
                let since = *self.laser.position_lost_since_s.get_or_insert(now_s);
                if now_s - since >= POSITION_LOSS_STOP_S && self.motion.stage != Stage::Stopping {
                    self.begin_stop(now_s);
                }
            }
            match self.motion.run {
                Run::Direct(_) => self.direct_advance(now_s, remaining),
                Run::Paper { .. } => self.advance(now_s, remaining),
            }
        } else if self.motion.stage == Stage::Arrived {
            // A missing value still counts for the watch's time limit (NaN: no sample).
            let position_m = input.laser.map_or(f64::NAN, |(x, _)| x);
            self.learn
                .observe_arrived(drive!(self), self.rope.sway_rope_m, now_s, position_m);
        }
        let v_max = self.params.v_max_mps();
        let speed = if self.motion.stage.is_moving() {
            let dir = plan.map_or(0.0, |p| p.direction);
            let magnitude = match self.motion.run {
                Run::Direct(d) => d.speed(),
                Run::Paper { .. } => self.motion.seg.speed_at(now_s),
            };
            (dir * magnitude).clamp(-v_max, v_max)
        } else {
            0.0
        };
        let speed = if speed.is_finite() { speed } else { 0.0 };
        if let Some(l) = last {
            let dt = now_s - l;
            if dt > 0.0 {
                self.clock.cycle_s = if self.clock.cycle_s > 0.0 {
                    0.9 * self.clock.cycle_s + 0.1 * dt.min(0.1)
                } else {
                    dt.min(0.1)
                };
                self.sway.step(
                    (speed - self.clock.last_speed_mps) / dt,
                    dt,
                    self.rope.sway_rope_m,
                );
            }
        }
        self.clock.last_now_s = Some(now_s);
        self.clock.last_speed_mps = speed;
        let remaining_m = if self.motion.stage == Stage::Idle {
            0.0
        } else {
            self.laser.last_remaining_m
        };
        StepOutput {
            speed_ref_mps: speed,
            stage: self.motion.stage,
            remaining_m: if remaining_m.is_finite() {
                remaining_m
            } else {
                0.0
            },
            sway_rad: self.sway.theta_rad(),
        }
    }

    fn stage(&self) -> Stage {
        self.motion.stage
    }
}

/// The part of the profile the speed-ratio fits see in a stage.
fn ratio_window(stage: Stage) -> RatioWindow {
    match stage {
        Stage::Accelerate => RatioWindow::RampUp,
        Stage::Cruise => RatioWindow::Cruise,
        Stage::Decelerate => RatioWindow::RampDown,
        Stage::Creep => RatioWindow::Creep,
        _ => RatioWindow::Other,
    }
}
