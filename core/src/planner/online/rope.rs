//! Hoisting while travelling: the paper profile follows the live rope length.
//!
//! Every ramp of the paper's profile is `v_c / t1` for one sway period `t1`, so that
//! a ramp plus its complement is one full circle in the phase plane. With a rope that
//! changes during the move, the planner keeps that rule on the live rope: each cycle
//! the plan's `t1`, `a = v_c/t1` and `t3` are those of the rope length now, and the
//! running ramp of stages 1, 3 and 5 is re-based onto the new `a` from the current
//! speed (the speed stays continuous; it advances linearly in the pendulum's phase
//! `∫ω dt` rather than in time). In the linearised pendulum written in that phase,
//! `θ_φφ + θ = −x''/g` up to the hoisting term `1.5·l'/(l·ω)·θ_φ`, so a ramp that
//! spans a full phase circle leaves it at rest as on a fixed rope. The 2→3 and 4→5
//! thresholds are computed each cycle from the refreshed plan, so the stop points
//! follow too. The cruise and the creep need nothing: a load at rest does not start
//! to swing when the rope changes.
//!
//! The creep, though, is ended by the laser (4→5 at `remaining ≤ s5`), and its length
//! must stay one sway period for stage 5 to close stage 3's circle. A rope that
//! lengthens during stage 3 makes that stage longer (and so covers more distance)
//! than the 2→3 switch assumed. So once the rope has moved by more than
//! [`ROPE_CHANGE_DISTURBS_M`] in a move, stage 3 is closed on the laser: each cycle it
//! picks the creep speed `v4` (instead of `v_min`) at which the rest of stage 3, one
//! creep period at the rope predicted for the creep (the measured rope speed carried
//! on, [`ROPE_PREDICTION_MAX_S`] at most) and the stage-5 ramp from `v4` end on the
//! target. Stage 3 plus stage 5 remain one ramp of `v_c/a = t1`, one full circle,
//! whatever `v4` is (their split moves, not their sum). `v4` stays within
//! [`CREEP_SPEED_RANGE`] × `v_min` (above the chatter band); beyond it the creep
//! is not a full period and the stop leaves some sway (docs/PLC.md says which rope
//! speeds keep the promise).
//!
//! Such a move does not teach (the learning assumes one rope length per move).

use super::{Planner, ProfileKind, Run, Segment, Stage};
use crate::planner::estimate::roots::bisect;
use crate::planner::profile::{stage_numbers, sway_period_s};

/// A rope change beyond this during a move keeps the move from teaching, m.
pub const ROPE_CHANGE_DISTURBS_M: f64 = 0.01;

/// Smallest rope change that refreshes the plan, m (below it the ramps are kept).
const ROPE_REFRESH_M: f64 = 1e-4;

/// The creep speed a hoisting move may use, as factors of `v_min`.
pub const CREEP_SPEED_RANGE: (f64, f64) = (0.5, 2.0);

/// Longest the measured rope speed is carried on to predict the creep's rope, s.
pub const ROPE_PREDICTION_MAX_S: f64 = 3.0;

/// The rope length the plan follows changes by at most this, m/s (twice the contract's
/// 0.5 m/s hoisting speed): a jump in the reading (a glitch that stays inside the
/// configured limits) moves the plan only gradually, never steps a ramp.
pub const ROPE_FOLLOW_MAX_MPS: f64 = 1.0;

/// What the planner keeps of the rope length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RopeState {
    /// The last good rope length, m (the sway model's and the stop's).
    pub sway_rope_m: f64,
    /// Rope length at the start of the move, m (hoisting while travelling).
    pub move_rope_m: f64,
    /// The rope moved by more than `ROPE_CHANGE_DISTURBS_M` in this move.
    pub hoisted: bool,
    pub rope_track: RopeTrack,
}

impl RopeState {
    /// At rest at the braking table's rope length `rope_m`.
    pub(super) fn at(rope_m: f64) -> Self {
        Self {
            sway_rope_m: rope_m,
            move_rope_m: rope_m,
            hoisted: false,
            rope_track: RopeTrack::default(),
        }
    }
}

/// The rope length the plan follows and its measured speed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct RopeTrack {
    /// (time, followed length) of the last observation.
    last: Option<(f64, f64)>,
    speed_mps: f64,
}

impl RopeTrack {
    /// Start following at `rope_m` (a move start).
    pub(super) fn reset(&mut self, now_s: f64, rope_m: f64) {
        *self = Self {
            last: Some((now_s, rope_m)),
            speed_mps: 0.0,
        };
    }
    /// Record the rope reading `rope_m` (finite, > 0) at `now_s`; returns the length
    /// to follow (slew-limited at [`ROPE_FOLLOW_MAX_MPS`]). The speed is smoothed over
    /// ~0.1 s.
    pub(super) fn observe(&mut self, now_s: f64, rope_m: f64) -> f64 {
        let Some((t, l)) = self.last else {
            self.last = Some((now_s, rope_m));
            return rope_m;
        };
        let dt = now_s - t;
        if dt < 0.005 {
            return l;
        }
        let step = ROPE_FOLLOW_MAX_MPS * dt;
        let followed = l + (rope_m - l).clamp(-step, step);
        let v = (followed - l) / dt;
        let w = (dt / 0.1).min(1.0);
        self.speed_mps += w * (v - self.speed_mps);
        if !self.speed_mps.is_finite() {
            self.speed_mps = 0.0;
        }
        self.last = Some((now_s, followed));
        followed
    }
    pub(super) fn speed_mps(&self) -> f64 {
        self.speed_mps
    }
}

impl Planner {
    /// Refresh the plan and the running ramp for the live rope length `rope_m`
    /// (finite and > 0); the `direct` profile has its own rule (`direct_rope.rs`).
    pub(super) fn follow_rope(&mut self, now_s: f64, rope_m: f64, remaining_m: Option<f64>) {
        let rope_m = self.rope.rope_track.observe(now_s, rope_m);
        let paper = matches!(self.motion.run, Run::Paper { .. });
        if self.rope.hoisted && self.motion.stage == Stage::Decelerate && paper {
            if let Some(r) = remaining_m {
                self.close_stage3_on_laser(now_s, rope_m, r);
            }
        }
        let Some(mut plan) = self.motion.plan else {
            return;
        };
        if !self.motion.stage.is_moving() {
            return;
        }
        if (rope_m - self.rope.move_rope_m).abs() > ROPE_CHANGE_DISTURBS_M {
            self.rope.hoisted = true;
            self.mark_disturbed();
        }
        if let Run::Direct(d) = &mut self.motion.run {
            d.follow_rope(rope_m, self.motion.stage == Stage::Cruise);
            return;
        }
        if (rope_m - plan.rope_length_m).abs() < ROPE_REFRESH_M {
            return;
        }
        let t1 = sway_period_s(rope_m);
        let a = plan.cruise_mps / t1;
        if !(a.is_finite() && a > 0.0) {
            return;
        }
        plan.rope_length_m = rope_m;
        plan.t1_s = t1;
        plan.accel_mps2 = a;
        plan.t3_s = stage_numbers(plan.cruise_mps, plan.v_min_mps, a).t3_s;
        self.motion.plan = Some(plan);
        let (v_end, sign) = match (self.motion.stage, plan.kind) {
            (Stage::Accelerate, _) => (plan.cruise_mps, 1.0),
            (Stage::Decelerate, _) => (plan.v_min_mps, -1.0),
            // The short profile's brake ramp is closed on the laser at its start.
            (Stage::Brake, ProfileKind::Full | ProfileKind::CreepOnly) => (0.0, -1.0),
            _ => return,
        };
        if self.motion.seg.is_done(now_s) || self.motion.seg.accel_mps2 == 0.0 {
            return;
        }
        let v = self.motion.seg.speed_at(now_s);
        self.motion.seg = Segment::ramp(now_s, v, sign * a, (v_end - v).abs() / a);
    }
}

impl Planner {
    /// Stage 3 of a hoisting move: choose the creep speed so that the creep lasts one
    /// predicted period and stage 5 ends on the target (see the module docs).
    fn close_stage3_on_laser(&mut self, now_s: f64, rope_m: f64, remaining_m: f64) {
        let Some(mut plan) = self.motion.plan else {
            return;
        };
        if plan.kind != ProfileKind::Full || self.motion.seg.is_done(now_s) {
            return;
        }
        let v = self.motion.seg.speed_at(now_s);
        let a = plan.cruise_mps / sway_period_s(rope_m);
        let k = self.speed_ratio.ratio();
        let tau = self.drive_delay_s() + 0.5 * self.clock.cycle_s;
        let horizon_s = ((v - plan.v_min_mps) / a + 0.5 * plan.t1_s).min(ROPE_PREDICTION_MAX_S);
        let rope_creep = (rope_m + self.rope.rope_track.speed_mps() * horizon_s)
            .clamp(0.5 * rope_m, 2.0 * rope_m);
        let t_creep = sway_period_s(rope_creep);
        let to_go = |v4: f64| {
            k * ((v * v - v4 * v4) / (2.0 * a) + (v - v4).max(0.0) * tau + v4 * t_creep)
                + self.learn.model.distance_with_ratio_m(v4, a, k)
        };
        let v_min = self.params.v_min_mps();
        let lo = CREEP_SPEED_RANGE.0 * v_min;
        let hi = (CREEP_SPEED_RANGE.1 * v_min).min(v);
        if hi <= lo || hi.is_nan() {
            return;
        }
        let v4 = if to_go(lo) >= remaining_m {
            lo
        } else if to_go(hi) <= remaining_m {
            hi
        } else {
            bisect(lo, hi, remaining_m, 40, to_go)
        };
        plan.v_min_mps = v4;
        self.motion.plan = Some(plan);
        self.motion.seg = Segment::ramp(now_s, v, -a, (v - v4).max(0.0) / a);
    }
}
