//! The `direct` motion profile: a minimum-time ZV-shaped move closed on the laser,
//! one rule for every distance.
//!
//! The reference is a base trapezoid (acceleration `a_b`, peak `v_max`) convolved with
//! the ZV shaper of the live rope length (impulses ½ at 0 and ½ at T/2). With
//! `a_b = 2·a_lim` and `a_lim = v_max/T` the shaped ramps are exactly the paper's
//! stage 1: `a_lim` over one period; a short move is the shaped triangle (its peak
//! below `v_max`, two pulses when the base triangle is shorter than T/2). Every shaped
//! ramp is at most `a_lim`.
//!
//! Closed on the laser, with the speed ratio `k`, the effective delay `τ` (+ half a
//! cycle for the held reference) and the braking model `d_b` (the learned one once it
//! was taught [`crate::planner::learn::LEARNED_BRAKING_MIN_MEASUREMENTS`] brakes), the predicted travel
//! from now is `k·(in-flight + ∫ref to the brake point) − k·v_b·τ + d_b(v_b, a_f)`:
//! - **decelerate start**: the base deceleration starts (back-dated within the cycle)
//!   when the laser remaining falls to the travel predicted for "decelerate now";
//! - **during the deceleration** the profile's clock runs at a warp `λ ∈ [1 − ε,
//!   1 + ε]` (ε = [`WARP_MAX`]) chosen so the predicted travel equals the remaining,
//!   filtered and slew-limited. A warp only stretches time, so the speed stays on
//!   the planned shape; the residual it can add is bounded by
//!   `(ω·ε/(1−ε)/g)·∫|V'(s)|·(s − s₀) ds`, i.e. `π·ε/(1−ε)·v_c/g` for a one-period
//!   ramp from `v_c` (0.18° at ε = 1 %, v_c = 1 m/s, any rope length);
//! - **brake** (stage 5): the last descent below `v_min` (above the chatter band),
//!   taken from the braking table, at the warp reached.
//!
//! Stages: 1 accelerate, 2 cruise (only when `v_max` is reached), 3 decelerate (in a
//! two-pulse short move the second pulse also runs in 3), 5 brake, 6 arrived.

use super::{Planner, Run, Segment, Stage};
use crate::planner::estimate::TravelFit;
use crate::planner::shaper::{Shaper, ShaperKind};
use crate::planner::MotionProfile;

#[path = "direct_rope.rs"]
mod rope;
#[path = "direct_stop.rs"]
mod stop;

/// Largest relative speed-up of the deceleration's clock (ε₊; the accelerations
/// grow by as much, so an `a_max` is planned with this headroom).
pub const WARP_MAX: f64 = 0.01;
/// Sway the warp may add at most, rad (0.2°): the slow-down bound ε₋ is chosen from
/// it and the move's peak speed, `ε₋/(1 − ε₋) = budget·g/(π·v_peak)`, within
/// [`WARP_MAX`, `WARP_DOWN_MAX`].
pub const WARP_SWAY_BUDGET_RAD: f64 = 0.2 * std::f64::consts::PI / 180.0;
/// Largest relative slow-down of the deceleration's clock.
pub const WARP_DOWN_MAX: f64 = 0.05;
/// Time constant of the warp target filter (laser noise), s.
const WARP_FILTER_S: f64 = 0.3;
/// The warp moves by at most `WARP_MAX` per this long, s.
const WARP_SLEW_S: f64 = 0.5;
/// Warp corrections stop this long (profile time) before the brake point, s.
const WARP_HOLD_S: f64 = 0.3;

/// The unshaped reference: up at `a_b` to `v_cap`, and from `decel_at_s` down at `a_b`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Base {
    a_b: f64,
    v_cap: f64,
    decel_at_s: Option<f64>,
}

impl Base {
    fn t_up_s(&self) -> f64 {
        self.v_cap / self.a_b
    }
    fn speed_at_decel(&self, ud: f64) -> f64 {
        (self.a_b * ud.max(0.0)).min(self.v_cap)
    }
    fn area_up(&self, u: f64) -> f64 {
        let (u, t_up) = (u.max(0.0), self.t_up_s());
        if u <= t_up {
            0.5 * self.a_b * u * u
        } else {
            self.v_cap * (u - 0.5 * t_up)
        }
    }
    fn speed(&self, u: f64) -> f64 {
        if u <= 0.0 {
            return 0.0;
        }
        match self.decel_at_s {
            Some(ud) if u > ud => (self.speed_at_decel(ud) - self.a_b * (u - ud)).max(0.0),
            _ => (self.a_b * u).min(self.v_cap),
        }
    }
    /// `∫₀ᵘ speed`.
    fn area(&self, u: f64) -> f64 {
        match self.decel_at_s {
            Some(ud) if u > ud => {
                let vd = self.speed_at_decel(ud);
                let w = (u - ud).min(vd / self.a_b);
                self.area_up(ud) + vd * w - 0.5 * self.a_b * w * w
            }
            _ => self.area_up(u),
        }
    }
    fn end_s(&self) -> f64 {
        self.decel_at_s.map_or(f64::INFINITY, |ud| {
            ud.max(0.0) + self.speed_at_decel(ud) / self.a_b
        })
    }
}

/// The shaped reference in profile time `s` (0 at the move start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ShapedMove {
    shaper: Shaper,
    base: Base,
    /// Largest acceleration of the shaped reference, m/s².
    a_lim_mps2: f64,
}

/// Where the final descent (stage 5) starts.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Brake {
    at_s: f64,
    v_mps: f64,
    decel_mps2: f64,
}

impl ShapedMove {
    fn speed(&self, s: f64) -> f64 {
        self.shaper.apply(s, |u| self.base.speed(u))
    }
    fn area(&self, s: f64) -> f64 {
        self.shaper.apply(s, |u| self.base.area(u))
    }
    fn end_s(&self) -> f64 {
        self.shaper.duration_s() + self.base.end_s()
    }
    /// End of the shaped acceleration when the base reaches `v_cap`.
    fn accel_end_s(&self) -> f64 {
        self.shaper.duration_s() + self.base.t_up_s()
    }
    fn with_decel_at(&self, s: f64) -> Self {
        let mut m = *self;
        m.base.decel_at_s = Some(s.max(0.0));
        m
    }
    /// The final descent below `v_min` (needs the decel start set). From the last
    /// impulse's deceleration on the shaped speed only falls.
    fn brake(&self, v_min_mps: f64) -> Brake {
        let ud = self.base.decel_at_s.unwrap_or(0.0);
        let desc = self.shaper.duration_s() + ud;
        let decel = self.shaper.last_amplitude() * self.base.a_b;
        let v_desc = self.speed(desc);
        let (at_s, v_mps) = if v_desc <= v_min_mps {
            (desc, v_desc)
        } else if self.shaper.second_last_delay_s() + self.base.end_s() <= desc + 1e-12 {
            // Only the last impulse is still running: a straight line.
            (desc + (v_desc - v_min_mps) / decel, v_min_mps)
        } else {
            let (mut lo, mut hi) = (desc, self.end_s());
            for _ in 0..48 {
                let mid = 0.5 * (lo + hi);
                if self.speed(mid) > v_min_mps {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (hi, v_min_mps)
        };
        // The constant deceleration with the same reference distance (the overlap of
        // two impulses can make the final descent steeper than one impulse's).
        let rest_m = self.area(self.end_s()) - self.area(at_s);
        let equivalent = v_mps * v_mps / (2.0 * rest_m);
        Brake {
            at_s,
            v_mps,
            decel_mps2: if equivalent.is_finite() && equivalent > 0.0 {
                equivalent
            } else {
                decel
            },
        }
    }
}

/// How a direct move is being stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StopKind {
    /// Running the planned profile (a stop from stage 2 on just deactivates the laser).
    Planned,
    /// From stage 1: hold `v_mps` until `shift_s`, then replay the acceleration so far
    /// negated, one (or more) whole periods after it began: the two cancel in the pendulum.
    Mirror {
        from_s: f64,
        v_mps: f64,
        shift_s: f64,
    },
}

/// The state of a direct move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DirectMove {
    mv: ShapedMove,
    /// Real time at profile time 0, and of the last step.
    last_t_s: f64,
    /// Profile time at `last_t_s`.
    s: f64,
    warp: f64,
    warp_target: f64,
    brake: Option<Brake>,
    stopping: bool,
    stop: StopKind,
    /// `predicted − remaining` for "decelerate now" at the last step (stage 1/2).
    last_excess_m: Option<f64>,
    /// This move's fit of the drive, and the last move's result.
    fit: TravelFit,
    prior: Option<(f64, f64)>,
    /// Profile seconds per real second from the live rope (hoisting; 1 on a fixed rope).
    phase_rate: f64,
}

impl DirectMove {
    pub(super) fn max_accel_mps2(&self) -> f64 {
        self.mv.a_lim_mps2 * (1.0 + WARP_MAX)
    }
    /// ε₋ for this move (see [`WARP_SWAY_BUDGET_RAD`]), from the base speed at the
    /// decelerate start: the most the shaped speed can change after it.
    fn warp_down_max(&self) -> f64 {
        let ud = self.mv.base.decel_at_s.unwrap_or(self.s);
        let peak = self.mv.base.speed_at_decel(ud);
        let x =
            WARP_SWAY_BUDGET_RAD * crate::planner::G_MPS2 / (std::f64::consts::PI * peak.max(1e-3));
        (x / (1.0 + x)).clamp(WARP_MAX, WARP_DOWN_MAX)
    }
    /// Largest acceleration of the planned (unwarped) reference, m/s².
    pub(super) fn accel_mps2(&self) -> f64 {
        self.mv.a_lim_mps2
    }
    pub(super) fn period_s(&self) -> f64 {
        2.0 * self.mv.shaper.duration_s()
    }
    pub(super) fn peak_mps(&self) -> f64 {
        self.mv.base.v_cap
    }
    pub(super) fn speed(&self) -> f64 {
        match self.stop {
            StopKind::Planned => self.mv.speed(self.s),
            StopKind::Mirror {
                from_s,
                v_mps,
                shift_s,
            } => {
                if self.s <= shift_s {
                    v_mps
                } else {
                    (v_mps - self.mv.speed((self.s - shift_s).min(from_s))).max(0.0)
                }
            }
        }
    }
    fn end_s(&self) -> f64 {
        match self.stop {
            StopKind::Planned => self.mv.end_s(),
            StopKind::Mirror {
                from_s, shift_s, ..
            } => shift_s + from_s,
        }
    }
}

impl Planner {
    /// Plan a direct move (inputs validated by the caller); `None` when the rope gives
    /// no usable period.
    pub(super) fn plan_direct(&self, now_s: f64, rope_length_m: f64) -> Option<DirectMove> {
        let shaper = Shaper::for_rope(ShaperKind::Zv, rope_length_m)?;
        let period_s = 2.0 * shaper.duration_s();
        let v_max = self.params.v_max_mps();
        // Headroom for the warp when a_max is the drive's hard limit.
        let a_lim = match self.params.a_max_mps2() {
            Some(a) => a / (1.0 + WARP_MAX),
            None => v_max / period_s,
        };
        // ZV of a base ramp no longer than T/2 peaks at a_b/2; a longer one at a_b.
        let a_b = if v_max <= a_lim * period_s * (1.0 + 1e-9) {
            2.0 * a_lim
        } else {
            a_lim
        };
        let mv = ShapedMove {
            shaper,
            base: Base {
                a_b,
                v_cap: v_max,
                decel_at_s: None,
            },
            a_lim_mps2: a_lim,
        };
        (a_lim.is_finite() && a_lim > 0.0).then_some(DirectMove {
            mv,
            last_t_s: now_s,
            s: 0.0,
            warp: 1.0,
            warp_target: 1.0,
            brake: None,
            stopping: false,
            stop: StopKind::Planned,
            last_excess_m: None,
            fit: TravelFit::default(),
            prior: self.motion.direct().and_then(|d| d.fit.solve().or(d.prior)),
            phase_rate: 1.0,
        })
    }

    /// Begin a direct move at `now_s` (the caller set plan/stage bookkeeping).
    pub(super) fn start_direct(&mut self, now_s: f64, d: DirectMove) {
        let ramp = d.mv.base.t_up_s() - d.mv.shaper.duration_s();
        // A one-period linear ramp: the speed-ratio fit may use its curvature.
        self.motion.seg = if ramp.abs() < 1e-9 {
            Segment::ramp(now_s, 0.0, d.mv.a_lim_mps2, d.period_s())
        } else {
            Segment::constant(now_s, 0.0)
        };
        self.motion.run = Run::Direct(d);
        self.motion.stage = Stage::Accelerate;
    }

    /// Delay the predictions use: the learner's delay for `direct`
    /// ([`crate::planner::learn::Learner::delay`]) plus half a cycle (the reference is
    /// held for a cycle), before the fit's correction.
    fn direct_delay_s(&self) -> f64 {
        let tau = self
            .learn
            .delay(MotionProfile::Direct, self.params.dead_time_s());
        tau.delay_s + 0.5 * self.clock.cycle_s
    }

    /// `(speed ratio, delay)` for the predictions: this move's fit once it has the data,
    /// else (learning off) the last move's, else the estimator's (with learning on its
    /// prior is the learned ratio); the delay is [`Planner::direct_delay_s`].
    fn direct_drive(&self) -> (f64, f64) {
        let tau = self.direct_delay_s();
        // With learning on, the learned ratio (the estimator's prior) beats our own.
        let prior = self
            .motion
            .direct()
            .and_then(|d| d.prior)
            .filter(|_| !self.learn.enabled);
        match self.motion.direct().and_then(|d| d.fit.solve()).or(prior) {
            // The delay correction is not used: on short moves it is not determined
            // well enough (the learned delay comes from online::learn).
            Some((k, _)) => (k, tau),
            None => (self.speed_ratio.ratio(), tau),
        }
    }

    /// Braking distance from `v_mps` at `decel_mps2`, ratio `k`: the learner's for
    /// `direct` ([`crate::planner::learn::Learner::braking_m`]).
    fn direct_braking_m(&self, v_mps: f64, decel_mps2: f64, k: f64) -> f64 {
        self.learn
            .braking_m(MotionProfile::Direct, v_mps, decel_mps2, k)
    }

    /// Predicted travel from now to standstill for `mv` at profile time `s`, warp `warp`.
    fn direct_predicted_m(&self, mv: &ShapedMove, s: f64, warp: f64) -> (f64, f64, Brake) {
        let (k, tau) = self.direct_drive();
        let brake = mv.brake(self.params.v_min_mps());
        let inflight = (mv.area(s) - mv.area(s - warp * tau)) / warp;
        let to_brake = (mv.area(brake.at_s) - mv.area(s)).max(0.0);
        let end = self.direct_braking_m(brake.v_mps, brake.decel_mps2, k) - k * brake.v_mps * tau;
        (k * (inflight + to_brake / warp) + end, to_brake, brake)
    }

    /// Advance a direct move to `now_s` with the laser remaining (along the move).
    pub(super) fn direct_advance(&mut self, now_s: f64, remaining: Option<f64>) {
        let Run::Direct(mut d) = self.motion.run else {
            return;
        };
        let dt = (now_s - d.last_t_s).max(0.0);
        let s_last = d.s;
        d.s += d.warp * d.phase_rate * dt;
        d.last_t_s = now_s;
        // Once the rope moves, profile areas are no longer real-time distances: the fit
        // keeps what it measured before.
        let fit_on = !self.rope.hoisted;
        if let (Some(r), Some(p), StopKind::Planned, true) =
            (remaining, self.motion.plan, d.stop, fit_on)
        {
            // A fixed delay for the whole fit (the learned one can change mid-move);
            // the fit's V regressor takes up its error.
            let seen_s = d.s - d.warp * (self.params.dead_time_s() + 0.5 * self.clock.cycle_s);
            let v_seen = d.mv.speed(seen_s);
            // Inside the chatter band the drive holds no ratio.
            if v_seen == 0.0 || v_seen >= self.params.v_min_mps() {
                d.fit.add(p.distance_m - r, d.mv.area(seen_s), v_seen);
            }
        }
        self.motion.run = Run::Direct(d);
        let laser = remaining.filter(|_| !d.stopping);
        if d.brake.is_none() && d.stop == StopKind::Planned {
            if let Some(r) = laser {
                let hyp = d.mv.with_decel_at(d.s);
                let (p, _, _) = self.direct_predicted_m(&hyp, d.s, 1.0);
                let excess = p - r;
                if excess >= 0.0 {
                    // The crossing, interpolated between this step and the last (the
                    // prediction grows while accelerating, the remaining falls).
                    let frac = match d.last_excess_m {
                        Some(e0) if e0 < 0.0 => excess / (excess - e0),
                        _ => 0.0,
                    };
                    let back = (frac * (d.s - s_last)).clamp(0.0, d.s - s_last);
                    d.mv = d.mv.with_decel_at(d.s - back);
                    d.brake = Some(d.mv.brake(self.params.v_min_mps()));
                    d.warp_target = 1.0;
                }
                d.last_excess_m = Some(excess);
            } else {
                d.last_excess_m = None;
            }
        } else if let (Some(r), Some(b)) = (laser, d.brake) {
            if b.at_s - d.s > WARP_HOLD_S {
                // Remaining = fixed + k·to_brake/λ (fixed: in-flight and brake); solve for λ.
                let (p, to_brake, _) = self.direct_predicted_m(&d.mv, d.s, d.warp);
                let k = self.direct_drive().0;
                let need = (r - (p - k * to_brake / d.warp)) / k;
                if need > 0.0 && to_brake > 0.0 {
                    let target = (to_brake / need).clamp(1.0 - d.warp_down_max(), 1.0 + WARP_MAX);
                    d.warp_target += (target - d.warp_target) * (dt / WARP_FILTER_S).min(1.0);
                    let slew = WARP_MAX / WARP_SLEW_S * dt;
                    d.warp += (d.warp_target - d.warp).clamp(-slew, slew);
                }
            }
        }
        self.motion.run = Run::Direct(d);
        self.direct_stage(now_s, laser);
    }

    /// Stage bookkeeping from the profile time, and the learning hooks at the same
    /// points as the paper's stages: end of stage 1 (delay fit), brake start and end.
    fn direct_stage(&mut self, now_s: f64, remaining: Option<f64>) {
        let Run::Direct(d) = self.motion.run else {
            return;
        };
        let before = self.motion.stage;
        if d.s >= d.end_s() {
            self.motion.stage = if d.stopping {
                Stage::Idle
            } else {
                Stage::Arrived
            };
            self.motion.seg = Segment::constant(now_s, 0.0);
            if self.motion.stage == Stage::Arrived && before != Stage::Arrived {
                self.learn
                    .arrived(now_s - (d.s - d.end_s()).max(0.0) / d.warp);
            }
            return;
        }
        if d.stopping {
            self.motion.stage = Stage::Stopping;
            return;
        }
        let stage = match d.brake {
            None if d.s >= d.mv.accel_end_s() => Stage::Cruise,
            None => Stage::Accelerate,
            Some(b) if d.s >= b.at_s => Stage::Brake,
            Some(_) => Stage::Decelerate,
        };
        if before == Stage::Accelerate && stage != Stage::Accelerate {
            self.learn.stage1_done(drive!(self));
        }
        if stage == Stage::Cruise && before != Stage::Cruise {
            let t0 = now_s - (d.s - d.mv.accel_end_s()).max(0.0);
            self.motion.seg = Segment::constant(t0, d.mv.base.v_cap);
        }
        if let (Stage::Brake, false, Some(b)) = (stage, before == Stage::Brake, d.brake) {
            // Taught as if braking from a steady v_b (the table's definition): the
            // in-flight excess of the decelerating reference is taken off.
            let (k, tau) = self.direct_drive();
            let inflight = (d.mv.area(d.s) - d.mv.area(d.s - d.warp * tau)) / d.warp;
            let excess = k * (inflight - b.v_mps * tau);
            let t_b = now_s - (d.s - b.at_s).max(0.0) / d.warp;
            let r = remaining.map(|r| r - excess);
            self.learn_brake_started((now_s, t_b, r), (b.v_mps, b.decel_mps2 * d.warp), 0.0);
        }
        self.motion.stage = stage;
    }
}

#[cfg(test)]
#[path = "direct_tests.rs"]
mod tests;
