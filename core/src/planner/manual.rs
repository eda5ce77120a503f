//! Manual mode (assisted anti-sway): the operator's joystick speed request, shaped so
//! the load does not sway, within the axis's speed, acceleration and position limits.
//!
//! Chain, once per control cycle ([`Joystick::step`]):
//! 1. the request (m/s, signed) is clamped to ±`v_max`; after a release (command 2, a
//!    fault, a mode change) it is taken as 0 until it has read 0 once (re-arm);
//! 2. **soft limits**: if the stop that would start now (see [`Joystick::predicted_stop_m`])
//!    plus what one more cycle adds would end beyond `position_limits` less
//!    [`LIMIT_MARGIN_M`], a request *towards* that limit is taken as 0 — and stays 0
//!    until the request leaves that direction (released or reversed), so a held
//!    joystick does not creep up to the limit in nudges; a request away from it is
//!    always taken;
//! 3. a rate limiter at the axis's acceleration (`a_max`, else `v_max/t1` at the
//!    braking table's rope);
//! 4. a **ZVD input shaper** ([`MANUAL_SHAPER`]) on the live rope length.
//!
//! Why ZVD and not ZV: a speed change at acceleration `a` leaves an unshaped sway of up
//! to `2a/g` (2.9° at 0.25 m/s²). A shaper designed for the period `T_d` on a pendulum
//! of period `T = r·T_d` leaves a share of it: ZV `|cos(π/2r)|`, ZVD `cos²(π/2r)`. The
//! period is off whenever the rope length is (load centre of mass, hoisting between two
//! rope readings, the rope reading itself), and ±20 % must keep the 0.3° promise. ZV
//! leaves 26–38 % (up to 1.1°): too much. ZVD tuned on the live period leaves 6.7 % at
//! +20 % but 14.6 % at −20 % (0.43°); tuned on [`DESIGN_PERIOD_FACTOR`] × the live
//! period (the period of the mid frequency of the ±20 % band) it leaves at most 9.6 %
//! on both sides (0.28°) and 0.4 % at the nominal period. The price is one period of
//! delay (ZV: half a period).
//!
//! Release (request 0) is the same chain with input 0: the rate limiter ramps to 0 and
//! the shaper finishes the ramp's impulses, so the stop is sway-free too.
//! Pure and allocation-free per cycle (the shaper's history is allocated in
//! [`Joystick::new`]).

use super::profile::sway_period_s;
use super::shaper::{Shaper, ShaperKind, StreamingShaper};
use super::sway::SwayModel;

/// The shaper manual mode uses (see the module docs for the choice).
pub const MANUAL_SHAPER: ShaperKind = ShaperKind::Zvd;

/// The manual ZVD is designed for this × the live rope's period: the harmonic mean of
/// 0.8 and 1.2 (the mid frequency of a ±20 % period band), so the share of sway it
/// leaves is the same at both ends.
pub const DESIGN_PERIOD_FACTOR: f64 = 0.96;

/// Manual mode stops this far inside `position_limits`, m: the stop's prediction
/// ignores the drive's slip (the crane stops short of it, never beyond).
pub const LIMIT_MARGIN_M: f64 = 0.15;

/// A request below this magnitude is 0 (re-arms after a release), m/s.
pub const ZERO_REQUEST_MPS: f64 = 1e-6;

/// What manual mode needs from the axis's validated config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManualParams {
    /// Largest speed, m/s (> 0).
    pub v_max_mps: f64,
    /// Rate limit of the request, m/s² (> 0).
    pub accel_mps2: f64,
    /// `position_limits` (min < max), m.
    pub limits_m: (f64, f64),
    /// Drive delay the stop prediction adds (`v·τ`), s (≥ 0).
    pub delay_s: f64,
}

impl ManualParams {
    fn is_valid(&self) -> bool {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        pos(self.v_max_mps)
            && pos(self.accel_mps2)
            && self.limits_m.0.is_finite()
            && self.limits_m.1.is_finite()
            && self.limits_m.0 < self.limits_m.1
            && self.delay_s.is_finite()
            && self.delay_s >= 0.0
    }
}

/// What one manual cycle decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManualStep {
    /// Speed reference for the drive, m/s (|v| ≤ v_max).
    pub speed_ref_mps: f64,
    /// The rate-limited request before shaping, m/s.
    pub ramp_mps: f64,
    /// A soft limit held the request this cycle.
    pub limited: bool,
    /// The reference is or will become non-zero from inputs already taken.
    pub moving: bool,
}

/// The joystick follower of one axis. See the module docs.
#[derive(Debug, Clone)]
pub struct Joystick {
    p: ManualParams,
    shaper: StreamingShaper,
    rope_m: f64,
    ramp_mps: f64,
    out_mps: f64,
    last_now_s: Option<f64>,
    cycle_s: f64,
    /// Last time the rate-limited request was non-zero.
    last_active_s: f64,
    /// Released: the request counts as 0 until it reads 0.
    held_off: bool,
    /// A soft limit cut the request in this direction (+1/−1): it stays cut until the
    /// request leaves that direction (no creeping up to the limit in nudges).
    limit_cut: f64,
    /// Model sway driven by the reference (`<axis>.sway`).
    sway: SwayModel,
}

impl Joystick {
    /// `rope_m` is the rope length now, `max_rope_m` the longest one the rope may reach
    /// (sizes the shaper's history), `min_cycle_s` the shortest control cycle. `None` when
    /// a parameter is invalid.
    pub fn new(p: ManualParams, rope_m: f64, max_rope_m: f64, min_cycle_s: f64) -> Option<Self> {
        if !(p.is_valid() && max_rope_m.is_finite() && max_rope_m > 0.0) {
            return None;
        }
        let rope_m = if rope_m.is_finite() && rope_m > 0.0 {
            rope_m.min(max_rope_m)
        } else {
            max_rope_m
        };
        let shaper = design_shaper(rope_m)?;
        let max_duration_s = sway_period_s(max_rope_m);
        Some(Self {
            p,
            shaper: StreamingShaper::new(shaper, max_duration_s, min_cycle_s)?,
            rope_m,
            ramp_mps: 0.0,
            out_mps: 0.0,
            last_now_s: None,
            cycle_s: 0.01,
            last_active_s: f64::NEG_INFINITY,
            held_off: true,
            limit_cut: 0.0,
            sway: SwayModel::default(),
        })
    }

    pub fn params(&self) -> &ManualParams {
        &self.p
    }

    /// Stop sway-free (command 2, a fault, shutdown, leaving manual mode): the request
    /// counts as 0 until it has read 0 once.
    pub fn release(&mut self) {
        self.held_off = true;
    }

    /// Stop following at once (a latched fault): the reference the axis gets is
    /// the control cycle's fault ramp from now on; this follower is at rest and
    /// released (the joystick must read 0 before it moves the axis again).
    pub fn halt(&mut self) {
        self.held_off = true;
        self.ramp_mps = 0.0;
        self.out_mps = 0.0;
        self.shaper.reset();
        self.last_active_s = f64::NEG_INFINITY;
        self.limit_cut = 0.0;
    }

    /// True while the request is ignored after a release.
    pub fn is_held_off(&self) -> bool {
        self.held_off
    }

    /// Model sway estimate (linearised pendulum driven by the reference), rad.
    pub fn sway_rad(&self) -> f64 {
        self.sway.theta_rad()
    }

    /// The last speed reference, m/s.
    pub fn speed_ref_mps(&self) -> f64 {
        self.out_mps
    }

    /// True while the reference is or will become non-zero from inputs already taken.
    pub fn is_moving(&self) -> bool {
        self.ramp_mps != 0.0 || self.out_mps != 0.0 || self.shaper_busy(self.now())
    }

    fn now(&self) -> f64 {
        self.last_now_s.unwrap_or(0.0)
    }

    fn shaper_busy(&self, now_s: f64) -> bool {
        now_s - self.last_active_s <= self.shaper.shaper().duration_s() + 1e-9
    }

    /// Set the soft limits the joystick stops before, m (`position_limits`
    /// narrowed to a protected zone's edge while another axis is in the
    /// zone's span, `crate::control::route`); ignored unless finite and
    /// ordered (min ≤ max).
    pub fn set_limits_m(&mut self, limits_m: (f64, f64)) {
        if limits_m.0.is_finite() && limits_m.1.is_finite() && limits_m.0 <= limits_m.1 {
            self.p.limits_m = limits_m;
        }
    }

    /// Where the trolley would stop if the request went to 0 now, m: `position` + what
    /// the shaper still delivers from inputs already taken + the rate limiter's ramp
    /// to 0 (`r·|r|/2a`) + the drive delay's `v·τ`.
    pub fn predicted_stop_m(&self, position_m: f64) -> f64 {
        let r = self.ramp_mps;
        // The ramp to 0 is itself shaped, which delays but does not lengthen it.
        position_m
            + self.shaper.pending_integral(self.now())
            + r * r.abs() / (2.0 * self.p.accel_mps2)
            + self.out_mps * self.p.delay_s
    }

    /// One control cycle: the operator's `request_mps`, the laser `position_m` and
    /// the rope length. A non-finite request counts as 0 (the shell faults on it); a
    /// non-finite position skips the soft limits for this cycle only if the axis is
    /// not moving towards one (else the request is taken as 0); a clock going
    /// backwards means no time passes.
    pub fn step(
        &mut self,
        now_s: f64,
        request_mps: f64,
        position_m: f64,
        rope_m: f64,
    ) -> ManualStep {
        let now_s = super::monotonic_now(self.last_now_s, now_s);
        let dt = self.last_now_s.map_or(0.0, |l| now_s - l);
        if dt > 0.0 {
            self.cycle_s = 0.9 * self.cycle_s + 0.1 * dt.min(0.1);
        }
        self.last_now_s = Some(now_s);
        if rope_m.is_finite() && rope_m > 0.0 && (rope_m - self.rope_m).abs() > 1e-4 {
            if let Some(s) = design_shaper(rope_m) {
                self.shaper.set_shaper(s);
                self.rope_m = rope_m;
            }
        }
        let v_max = self.p.v_max_mps;
        let mut request = if request_mps.is_finite() {
            request_mps.clamp(-v_max, v_max)
        } else {
            0.0
        };
        if request.abs() < ZERO_REQUEST_MPS {
            request = 0.0;
            self.held_off = false;
        } else if self.held_off {
            request = 0.0;
        }
        let limited = self.soft_limit(&mut request, position_m);
        let step = self.p.accel_mps2 * dt;
        self.ramp_mps += (request - self.ramp_mps).clamp(-step, step);
        if self.ramp_mps != 0.0 {
            self.last_active_s = now_s;
        }
        let shaped = self.shaper.step(now_s, self.ramp_mps).clamp(-v_max, v_max);
        let last_out = self.out_mps;
        self.out_mps = if self.ramp_mps == 0.0 && !self.shaper_busy(now_s) {
            self.shaper.reset();
            0.0
        } else if shaped.is_finite() {
            shaped
        } else {
            0.0
        };
        if dt > 0.0 {
            self.sway
                .step((self.out_mps - last_out) / dt, dt, self.rope_m);
        }
        ManualStep {
            speed_ref_mps: self.out_mps,
            ramp_mps: self.ramp_mps,
            limited,
            moving: self.is_moving(),
        }
    }

    /// Take a request towards a limit as 0 when the stop starting now (plus what one
    /// more cycle of holding it adds) would end beyond the limit less the margin.
    fn soft_limit(&mut self, request: &mut f64, position_m: f64) -> bool {
        if *request == 0.0 || request.signum() != self.limit_cut {
            self.limit_cut = 0.0;
        }
        if *request == 0.0 {
            return false;
        }
        let dir = request.signum();
        if dir == self.limit_cut {
            *request = 0.0;
            return true;
        }
        if !position_m.is_finite() {
            // Blind: nothing towards a limit (the shell faults on a lost laser).
            *request = 0.0;
            return true;
        }
        let stop = self.predicted_stop_m(position_m);
        // One more cycle of the request: the shaper and the ramp each add about r·dt.
        let ahead = 2.0 * self.cycle_s * (self.ramp_mps.abs() + self.p.accel_mps2 * self.cycle_s);
        let (lo, hi) = self.p.limits_m;
        let beyond = if dir > 0.0 {
            stop + ahead >= hi - LIMIT_MARGIN_M
        } else {
            stop - ahead <= lo + LIMIT_MARGIN_M
        };
        if beyond {
            *request = 0.0;
            self.limit_cut = dir;
        }
        beyond
    }
}

/// The manual shaper for the live rope length (see [`DESIGN_PERIOD_FACTOR`]).
fn design_shaper(rope_m: f64) -> Option<Shaper> {
    Shaper::new(MANUAL_SHAPER, DESIGN_PERIOD_FACTOR * sway_period_s(rope_m))
}

#[cfg(test)]
#[path = "manual_tests.rs"]
mod tests;
