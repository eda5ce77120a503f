//! A short dip of the cruise speed that cancels the sway the load already has.
//!
//! The ZV shaping leaves the load's swing as it found it, so any sway the drive
//! added on the way up — chatter in the low-speed band clipped by a ramp limit at
//! the planner's own rate (rope 1 m) — would arrive at the target. Measured from
//! the laser at cruise ([`crate::planner::estimate::LaserSway`]), it is cancelled
//! by lowering the reference by `dv` for `w` seconds: the deceleration into the dip
//! and the acceleration out of it are two small opposite pulses whose effect on the
//! swing depends on their spacing and timing. Only lowering, only at cruise: the
//! ramps are at `a_lim` with nothing else accelerating, so the reference never
//! exceeds the planned peak speed or rate, and a drive at its ramp limit can follow.
//!
//! In the rotating frame the swing is the phasor `P = (θ + iθ̇/ω)·e^{iωt}`, constant
//! while the trolley cruises; a trolley acceleration `a(t)` moves it by
//! `−i/(lω)·∫a·e^{iωt}dt`. A ramp of rate `±c` for `r = dv/c` starting at `t₀`
//! contributes `±c·e^{iωt₀}·(e^{iωr} − 1)/(iω)`, so the dip (onset at `t₁`, recovery
//! `w` later, trolley at speed ratio `k`) moves `P` by
//! `−i·k·c/(lω)·R·e^{iωt₁}·(e^{iωw} − 1)`: its size sets `dv`, its phase `t₁`.
//! The widest `w ≤ T/2` whose dip fits before the deceleration is taken (the
//! smallest `dv`); the distance it costs, `dv·w`, moves the deceleration's start
//! by itself, since the crossing rule predicts from the reference with the dip.

use num_complex::Complex64;

/// Largest dip, as a share of the cruise speed.
pub(super) const MAX_DIP_SHARE: f64 = 0.1;
/// Widths tried, as shares of the period, widest first.
const WIDTHS: [f64; 5] = [0.5, 0.375, 0.25, 0.1875, 0.125];

/// The dip in profile time: the reference is lowered by `dv_mps` from `from_s`
/// (reached after `dv/rate`) and raised again from `from_s + width_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Dip {
    pub(super) from_s: f64,
    pub(super) width_s: f64,
    pub(super) dv_mps: f64,
    pub(super) rate_mps2: f64,
}

impl Dip {
    fn ramp_s(&self) -> f64 {
        self.dv_mps / self.rate_mps2
    }
    /// The ramp's speed `u` seconds after it began.
    fn ramp(&self, u: f64) -> f64 {
        (self.rate_mps2 * u.max(0.0)).min(self.dv_mps)
    }
    fn ramp_area(&self, u: f64) -> f64 {
        let (u, r) = (u.max(0.0), self.ramp_s());
        if u <= r {
            0.5 * self.rate_mps2 * u * u
        } else {
            self.dv_mps * (u - 0.5 * r)
        }
    }
    fn ramp_accel(&self, u: f64) -> f64 {
        if (0.0..self.ramp_s()).contains(&u) {
            self.rate_mps2
        } else {
            0.0
        }
    }
    /// How much lower the reference is at `s`, m/s.
    pub(super) fn speed(&self, s: f64) -> f64 {
        self.ramp(s - self.from_s) - self.ramp(s - self.from_s - self.width_s)
    }
    /// `∫ speed` up to `s`, m.
    pub(super) fn area(&self, s: f64) -> f64 {
        self.ramp_area(s - self.from_s) - self.ramp_area(s - self.from_s - self.width_s)
    }
    /// `d speed/ds` (the dip's own; the reference's rate is minus this).
    pub(super) fn accel(&self, s: f64) -> f64 {
        self.ramp_accel(s - self.from_s) - self.ramp_accel(s - self.from_s - self.width_s)
    }
    /// When the reference is back up, profile s.
    pub(super) fn end_s(&self) -> f64 {
        self.from_s + self.width_s + self.ramp_s()
    }
}

/// What the dip needs to know: the swing, the drive, and the time it may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DipInputs {
    /// `θ + iθ̇/ω` at the sample, rad.
    pub(super) phasor_rad: Complex64,
    pub(super) omega_radps: f64,
    pub(super) rope_length_m: f64,
    /// Trolley speed / reference speed.
    pub(super) ratio: f64,
    /// The cruise speed and the planned rate, m/s, m/s².
    pub(super) v_cruise_mps: f64,
    pub(super) rate_mps2: f64,
    /// Profile time now, and what the reference at profile time `s` is to the
    /// trolley: `s − s_now + lead_s` after the sample (delay + the sample's age), s.
    pub(super) s_now: f64,
    pub(super) lead_s: f64,
    /// The profile time by which the dip must have ended (the deceleration's
    /// predicted start less a margin), s.
    pub(super) until_s: f64,
}

/// The dip that cancels `x.phasor_rad`, or `None` when none fits (no time left, a
/// swing too large for [`MAX_DIP_SHARE`], unusable inputs).
pub(super) fn plan_dip(x: DipInputs) -> Option<Dip> {
    let ok = x.omega_radps > 0.0
        && x.rope_length_m > 0.0
        && x.ratio > 0.0
        && x.v_cruise_mps > 0.0
        && x.rate_mps2 > 0.0
        && x.phasor_rad.is_finite()
        && x.lead_s.is_finite()
        && x.until_s.is_finite();
    if !ok {
        return None;
    }
    let w = x.omega_radps;
    let period = std::f64::consts::TAU / w;
    let i = Complex64::i();
    for share in WIDTHS {
        let width = share * period;
        let spacing = Complex64::from_polar(1.0, w * width) - 1.0;
        // |ΔP| = k·c/(lω)·|R|·|e^{iωw} − 1|, |R| = 2·sin(ωr/2)/ω with r = dv/c.
        let need = x.phasor_rad.norm() * x.rope_length_m * w / (x.ratio * spacing.norm());
        // c·|R| = dv·sinc(ωr/2): two fixed-point steps from dv = need.
        let mut dv = need;
        for _ in 0..3 {
            let half = 0.5 * w * dv / x.rate_mps2;
            let sinc = if half > 1e-9 { half.sin() / half } else { 1.0 };
            dv = need / sinc;
        }
        if !(dv.is_finite() && dv <= MAX_DIP_SHARE * x.v_cruise_mps) {
            return None;
        }
        let r = (Complex64::from_polar(1.0, w * dv / x.rate_mps2) - 1.0) / (i * w);
        // −i·k·c/(lω)·R·e^{iωt₁}·spacing = −P  ⇒  e^{iωt₁} = P·lω/(i·k·c·R·spacing).
        let rot = x.phasor_rad * (x.rope_length_m * w) / (i * x.ratio * x.rate_mps2 * r * spacing);
        if !rot.is_finite() {
            return None;
        }
        // The earliest trolley time with that phase after the reference can act.
        let t_min = x.lead_s;
        let phase_s = rot.arg().rem_euclid(std::f64::consts::TAU) / w;
        let t1 = phase_s + ((t_min - phase_s) / period).ceil().max(0.0) * period;
        let dip = Dip {
            from_s: x.s_now + (t1 - x.lead_s),
            width_s: width,
            dv_mps: dv,
            rate_mps2: x.rate_mps2,
        };
        if dip.end_s() <= x.until_s {
            return Some(dip);
        }
    }
    None
}

#[cfg(test)]
#[path = "direct_dip_tests.rs"]
mod tests;
