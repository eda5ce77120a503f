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
//! - **a short move's trim** ([`super::direct_trim`]): a move too short to cruise
//!   decides its deceleration before its travel fit can read the delay; once the fit
//!   can (about 13 cm in), the second pulse's own deceleration moves to close the gap,
//!   within a sway bound, while the warp waits;
//! - **brake** (stage 5): the last descent below `v_min` (above the chatter band),
//!   taken from the braking table, at the warp reached.
//!
//! Stages: 1 accelerate, 2 cruise (only when `v_max` is reached), 3 decelerate (in a
//! two-pulse short move the second pulse also runs in 3), 5 brake, 6 arrived.

use super::direct_dip::{plan_dip, DipInputs};
use super::direct_move::{Base, Brake, DirectMove, ShapedMove, StopKind, STOP_RAMP_BELOW_MPS};
use super::direct_move::{WARP_FILTER_S, WARP_HOLD_S, WARP_MAX, WARP_SLEW_S};
use super::{Planner, Run, Segment, Stage};
use crate::planner::estimate::travel::Travel;
use crate::planner::estimate::LaserSway;
use crate::planner::learn::DelaySource;
use crate::planner::shaper::{Shaper, ShaperKind};
use crate::planner::MotionProfile;
use num_complex::Complex64;

#[path = "direct_start_move.rs"]
mod start_move;
#[path = "direct_stop.rs"]
mod stop;

/// Cruise-line samples before the cruise dip is decided (0.3 s at 10 ms).
const DIP_AFTER_SAMPLES: f64 = 30.0;
/// The cruise line starts this long after the drive has seen the end of the
/// acceleration (the lag and a chatter catch-up settle), s.
const DIP_SETTLE_S: f64 = 0.2;
/// A sway below this is left alone, rad (0.05°: the laser's own noise is ≈ 0.02°).
const DIP_MIN_SWAY_RAD: f64 = 0.05 * std::f64::consts::PI / 180.0;
/// The dip ends at least this long before the deceleration is predicted to start, s.
const DIP_MARGIN_S: f64 = 0.1;

/// What a direct move's predictions know of the drive ([`Planner::direct_drive`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct DriveSeen {
    /// Measured / commanded speed.
    ratio: f64,
    /// The delay in use plus the half-cycle reference hold, s.
    delay_s: f64,
    /// What a first-order lag leads a plain delay by per unit reference rate, s²
    /// ([`TravelFit`](crate::planner::estimate::TravelFit); 0 unknown).
    lag_term_s2: f64,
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
            dip: None,
            trim_s: 0.0,
            start: None,
        };
        (a_lim.is_finite() && a_lim > 0.0).then(|| {
            let mut d = DirectMove::at_start(mv, now_s);
            d.prior = self.motion.direct().and_then(|d| d.fit.solve().or(d.prior));
            d.laser_sway =
                LaserSway::at_rest(rope_length_m, std::f64::consts::TAU / period_s, now_s, 0.0);
            d
        })
    }

    /// Begin a direct move at `now_s` (the caller set plan/stage bookkeeping).
    pub(super) fn start_direct(&mut self, now_s: f64, d: DirectMove) {
        let ramp = d.mv.base.t_up_s() - d.mv.shaper.duration_s();
        let d = self.split_for_start_sway(now_s, d, ramp.abs() < 1e-9);
        // A one-period linear ramp: the speed-ratio fit may use its curvature.
        self.motion.seg = if ramp.abs() < 1e-9 && d.mv.start.is_none() {
            Segment::ramp(now_s, 0.0, d.mv.a_lim_mps2, d.period_s())
        } else {
            Segment::constant(now_s, 0.0)
        };
        self.motion.run = Run::Direct(d);
        self.motion.stage = Stage::Accelerate;
    }

    /// What the predictions know of the drive ([`DriveSeen`]): from this move's travel
    /// fit ([`TravelFit`](crate::planner::estimate::TravelFit): the laser travel against the reference the drive has seen,
    /// over the whole move so far) once it has the data, else (learning off) the last
    /// move's, else the estimator's ratio (with learning on its prior is the learned
    /// ratio). The delay is the learner's answer for `direct`
    /// ([`crate::planner::learn::Learner::delay`], given the fit's delay) plus half a
    /// cycle (the reference is held for a cycle); the lag term is the fit's when its
    /// delay is the one in use.
    fn direct_drive(&self) -> DriveSeen {
        self.direct_drive_with(self.motion.direct().and_then(DirectMove::travel))
    }

    /// [`Self::direct_drive`] given the move's fit (solved once by the caller).
    fn direct_drive_with(&self, fit: Option<Travel>) -> DriveSeen {
        let config_s = self.params.dead_time_s();
        // A fit the rope change stopped (it keeps what it measured before) has too
        // little of the move to separate the delay from the ratio: not for the delay.
        let travel_s = fit
            .filter(|_| !self.rope.hoisted)
            .map(|t| config_s + t.delay_error_s);
        let in_use = self.learn.delay(MotionProfile::Direct, config_s, travel_s);
        let lag_term_s2 = match fit {
            Some(t) if in_use.source == DelaySource::TravelFit => t.lag_term_s2,
            _ => 0.0,
        };
        // With learning on, the learned ratio (the estimator's prior) beats our own.
        let prior = self
            .motion
            .direct()
            .and_then(|d| d.prior)
            .filter(|_| !self.learn.enabled);
        DriveSeen {
            ratio: fit
                .map(|t| t.ratio)
                .or(prior.map(|(k, _)| k))
                .unwrap_or_else(|| self.speed_ratio.ratio()),
            delay_s: in_use.delay_s + 0.5 * self.clock.cycle_s,
            lag_term_s2,
        }
    }

    /// Feed the laser sway and, at cruise once the drive has settled, the cruise
    /// line with a fresh travel sample `(landed, travelled)`.
    fn direct_watch_sway(&self, d: &mut DirectMove, (stamp_s, travelled_m): (f64, f64)) {
        if !d.sway_fresh.is_fresh(travelled_m) {
            return;
        }
        d.sway_fresh.take(travelled_m);
        if let Some(obs) = d.laser_sway.as_mut() {
            obs.add(stamp_s, travelled_m);
        }
        let settled_s = d.mv.accel_end_s() + self.params.dead_time_s() + DIP_SETTLE_S;
        if d.brake.is_none() && d.mv.dip.is_none() && d.s >= settled_s {
            d.cruise_line.add(stamp_s, travelled_m);
        }
    }

    /// The cruise dip that cancels the sway the laser shows ([`super::direct_dip`]),
    /// to end [`DIP_MARGIN_S`] before the deceleration is predicted to start
    /// (`excess`: predicted − remaining for "decelerate now", < 0 at cruise).
    fn direct_dip(
        &self,
        d: &DirectMove,
        now_s: f64,
        drive: DriveSeen,
        excess_m: f64,
    ) -> Option<super::direct_dip::Dip> {
        let obs = d.laser_sway?;
        let w = obs.omega_radps();
        // A sway sensor's fused estimate (now, along the move) sees what the laser
        // cannot: a gust, a swing the move started from.
        let (st, lead_s) = match self.measured_sway_along(now_s) {
            Some(m) => m,
            None => {
                let (x, v) = d.cruise_line.line_at(obs.last_s())?;
                (obs.state(x, v), drive.delay_s + (now_s - obs.last_s()))
            }
        };
        if st.amplitude_rad(w) < DIP_MIN_SWAY_RAD || excess_m >= 0.0 {
            return None;
        }
        let v_cap = d.mv.base.v_cap;
        let k = drive.ratio;
        plan_dip(DipInputs {
            phasor_rad: Complex64::new(st.theta_rad, st.rate_radps / w),
            omega_radps: w,
            rope_length_m: self.rope.sway_rope_m,
            ratio: k,
            v_cruise_mps: v_cap,
            rate_mps2: d.mv.a_lim_mps2,
            s_now: d.s,
            lead_s,
            until_s: d.s + (-excess_m) / (k * v_cap) - DIP_MARGIN_S,
        })
    }

    /// Braking distance from `v_mps` at `decel_mps2` as `drive` sees it: the learner's
    /// for `direct` ([`crate::planner::learn::Learner::braking_m`]).
    fn direct_braking_m(&self, v_mps: f64, decel_mps2: f64, drive: DriveSeen) -> f64 {
        self.learn.braking_m(
            MotionProfile::Direct,
            (v_mps, decel_mps2, drive.ratio),
            drive.delay_s,
        )
    }

    /// Predicted travel from now to standstill for `mv` at profile time `s`, warp `warp`,
    /// with this step's [`Planner::direct_drive`]. The travel still in flight is the
    /// reference of the last delay, less the lag's lead on a ramp (`g·A`,
    /// [`TravelFit`](crate::planner::estimate::TravelFit)).
    fn direct_predicted_m(
        &self,
        drive: DriveSeen,
        mv: &ShapedMove,
        s: f64,
        warp: f64,
    ) -> (f64, f64, Brake) {
        let (k, tau) = (drive.ratio, drive.delay_s);
        let brake = mv.brake(self.params.v_min_mps());
        let seen = s - warp * tau;
        let inflight = (mv.area(s) - mv.area(seen)) / warp - drive.lag_term_s2 * mv.accel(seen);
        let to_brake = (mv.area(brake.at_s) - mv.area(s)).max(0.0);
        let end =
            self.direct_braking_m(brake.v_mps, brake.decel_mps2, drive) - k * brake.v_mps * tau;
        (k * (inflight + to_brake / warp) + end, to_brake, brake)
    }

    /// A short move's trim ([`super::direct_trim`]) for the laser remaining `r`, once its own fit
    /// measures the drive; `None` outside the trim's window (the warp runs then).
    fn direct_trim(&self, d: &DirectMove, r: f64) -> Option<f64> {
        if d.stop != StopKind::Planned || d.stopping || !d.trims() {
            return None;
        }
        let drive = self.direct_drive_with(Some(d.travel()?));
        let (p, _, _) = self.direct_predicted_m(drive, &d.mv, d.s, d.warp);
        d.trim_for(p - r, drive.ratio)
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
                d.fit.add(
                    p.distance_m - r,
                    d.mv.area(seen_s),
                    v_seen,
                    d.mv.accel(seen_s),
                );
            }
        }
        match self.laser.landed_sample {
            Some(sample) if fit_on && remaining.is_some() => self.direct_watch_sway(&mut d, sample),
            _ if !fit_on => d.laser_sway = None,
            _ => {}
        }
        self.motion.run = Run::Direct(d);
        let laser = remaining.filter(|_| !d.stopping);
        if d.brake.is_none() && d.stop == StopKind::Planned {
            if let Some(r) = laser {
                let drive = self.direct_drive();
                let hyp = d.mv.with_decel_at(d.s);
                let (p, _, _) = self.direct_predicted_m(drive, &hyp, d.s, 1.0);
                let excess = p - r;
                if !d.dip_decided && d.cruise_line.samples() >= DIP_AFTER_SAMPLES {
                    d.dip_decided = true;
                    d.mv.dip = self.direct_dip(&d, now_s, drive, excess);
                }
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
            if let Some(trim) = self.direct_trim(&d, r) {
                d.mv.trim_s = trim;
                d.brake = Some(d.mv.brake(self.params.v_min_mps()));
            } else if b.at_s - d.s > WARP_HOLD_S {
                // Remaining = fixed + k·to_brake/λ (fixed: in-flight and brake); solve for λ.
                let drive = self.direct_drive();
                let (p, to_brake, _) = self.direct_predicted_m(drive, &d.mv, d.s, d.warp);
                let k = drive.ratio;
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
            let DriveSeen {
                ratio: k,
                delay_s: tau,
                ..
            } = self.direct_drive();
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
