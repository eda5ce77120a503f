//! A direct move that starts from a swinging load: the acceleration is split in two
//! so that it cancels the swing the load already has (docs/SWAY.md).
//!
//! The shaped acceleration of a move that reaches `v_max` is `a_lim` for one period
//! `T`: on its own it leaves the swing as it found it. Split into a first pulse of
//! `d₁`, a hold of `g`, and the rest `T − d₁`, it reaches the same speed and moves the
//! rotating-frame phasor `P = (θ + iθ̇/ω)·e^{iωt}` by
//! `ΔP = −(k·a_lim/g)·4·sin α·sin β·e^{i(α+β)}·e^{iωτ}` with `α = ωd₁/2`,
//! `β = ωg/2`, `τ` the drive's delay (what the reference at profile time 0 is to the
//! trolley) and `k` its speed ratio. `ΔP = −P₀` fixes `α + β` (the phase) and
//! `sin α·sin β` (the size); when no split fits the phase the start waits (a
//! phase-timed start), the shortest total of wait and lost time wins. This is the
//! two-impulse idea of input shaping with non-zero initial conditions (Newman, Hong,
//! Vaughan, ASME JDSMC 2018) applied to the acceleration pulse itself. The split is
//! a [`Dip`] of rate `a_lim` from `d₁`: its ramp `min(g, T − d₁)`, its width
//! `max(g, T − d₁)`; the reference never exceeds `a_lim` nor `v_max`.

use super::direct_dip::Dip;
use num_complex::Complex64;
use std::f64::consts::{PI, TAU};

/// A swing below this is not worth a split, rad (0.05°, as the cruise dip's).
pub(super) const START_MIN_SWAY_RAD: f64 = 0.05 * PI / 180.0;
/// Start delays tried per period.
const DELAY_STEPS: usize = 200;

/// What the split needs: the swing at the move's start, the drive and the ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StartInputs {
    /// `θ + iθ̇/ω` at the start, along the move's direction, rad.
    pub(super) phasor_rad: Complex64,
    pub(super) omega_radps: f64,
    /// Trolley speed / reference speed.
    pub(super) ratio: f64,
    /// The shaped acceleration (one period of it), m/s².
    pub(super) a_lim_mps2: f64,
    /// What the reference at profile time 0 is to the trolley, s.
    pub(super) lead_s: f64,
}

/// The split: wait `delay_s`, then the shaped move with `dip`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StartPlan {
    pub(super) delay_s: f64,
    pub(super) dip: Dip,
    /// Reference distance the split costs, m.
    pub(super) lost_m: f64,
}

/// The split that cancels `x.phasor_rad`; `None` for a swing too small to matter, one
/// too large for any split (`4·k·a_lim/g`), or unusable inputs.
pub(super) fn plan_start(x: StartInputs) -> Option<StartPlan> {
    let ok = x.omega_radps > 0.0
        && x.ratio > 0.0
        && x.a_lim_mps2 > 0.0
        && x.phasor_rad.is_finite()
        && x.lead_s.is_finite()
        && x.omega_radps.is_finite()
        && x.a_lim_mps2.is_finite();
    if !ok || x.phasor_rad.norm() < START_MIN_SWAY_RAD {
        return None;
    }
    let w = x.omega_radps;
    let period = TAU / w;
    let c = x.a_lim_mps2;
    // 4·sin α·sin β·e^{i(α+β)}·e^{iω(τ+δ)} = P₀·g/(k·a_lim) = Q.
    let q = x.phasor_rad * crate::planner::G_MPS2 / (x.ratio * c);
    let m = q.norm();
    if m > 4.0 {
        return None;
    }
    let mut best: Option<(f64, StartPlan)> = None;
    for j in 0..DELAY_STEPS {
        let delay = period * j as f64 / DELAY_STEPS as f64;
        if best.is_some_and(|(cost, _)| delay >= cost) {
            break;
        }
        let sigma = (q.arg() - w * (x.lead_s + delay)).rem_euclid(TAU);
        let cos_d = 0.5 * m + sigma.cos();
        if !(-1.0..=1.0).contains(&cos_d) {
            continue;
        }
        let d = cos_d.acos();
        for (alpha, beta) in [
            (0.5 * (sigma + d), 0.5 * (sigma - d)),
            (0.5 * (sigma - d), 0.5 * (sigma + d)),
        ] {
            if !(alpha > 0.0 && alpha < PI && beta > 0.0 && beta < PI) {
                continue;
            }
            let d1 = 2.0 * alpha / w;
            let g = 2.0 * beta / w;
            let rest = period - d1;
            let (ramp, width) = (g.min(rest), g.max(rest));
            let lost_m = c * ramp * width;
            // Lost reference distance at the peak speed a_lim·T, as time.
            let cost = delay + lost_m / (c * period);
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((
                    cost,
                    StartPlan {
                        delay_s: delay,
                        dip: Dip {
                            from_s: d1,
                            width_s: width,
                            dv_mps: c * ramp,
                            rate_mps2: c,
                        },
                        lost_m,
                    },
                ));
            }
        }
    }
    best.map(|(_, p)| p)
}

#[cfg(test)]
#[path = "direct_start_tests.rs"]
mod tests;
