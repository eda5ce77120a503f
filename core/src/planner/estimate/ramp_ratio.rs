//! The speed ratio of a short move's own stage-1 ramp, for its brake decision, before
//! any ratio is measured.
//!
//! The short profile (peak below v_min, braked at the peak) and a creep-only move whose
//! creep is too short for [`super::creep_slope`] have no constant-speed stage to fit,
//! and their whole stage 1 lies below v_min, where the ratio estimator
//! ([`super::ratio`]) takes no samples. Until a move has measured a ratio their
//! brake used k = 1: 2 % of slip is 2 % of the brake's ramp part `v·t1/2`, 3–8 mm at
//! ropes 4–8 m.
//!
//! Their stage 1 ramps at a known rate `a` for a whole period, so once the drive's
//! delay is past the laser follows `x = K + k·a/2·(t − D)²` (a first-order lag's
//! transient adds `a·τ_l²·e^(−t/τ_l)`, micrometres): a least-squares parabola gives
//! `k = x''/a` whatever `D` is. The delay in use only places the window's start,
//! [`RAMP_SETTLE_S`] after it; a wrong delay moves the start, not the estimate. The
//! window runs to the ramp's end: the longer it is, the less the low-speed band's
//! stick-slip (a ripple of about 1 mm at 2–3 Hz on the simulated drive) bends the
//! curvature (from 0.35·t1 on, as the stage-1 delay fit, it was off by up to 1.2 %;
//! from the delay on, 0.7 %). It measures the drive at the very speeds (0 up to the
//! peak) that the brake ramps down through. The ramp is slow (a ≤ v_min/t1, a tenth of
//! the drive's ramp limit at rope 1 m), so the ramp-limit bias that stage 1's delay
//! shows at rope 1 m on full moves does not arise; nor does the whole-travel ratio's
//! dependence on the delay being right (see [`super::creep_slope`]).
//!
//! A creep-only ramp (up to v_min) leaves the stick-slip band before its end (v_min is
//! configured above it). The ripple stops at an arbitrary phase, a position step of up
//! to about 1 mm that read as −1.8 % of curvature: its window ends where the reference
//! passes [`RAMP_UNTIL_V_MIN`] × v_min (the simulated band ends at 0.8 × v_min).
//!
//! The fit is used only when its standard error is small ([`MAX_RATIO_SE`]: 0.8 % is
//! 1.6 mm of a period-long brake's ramp part at rope 4 m), its residual is plausible
//! ([`MAX_RESIDUAL_M`]), it spans enough samples, and the ratio lies in
//! [`SpeedRatio::plausible`]'s range; otherwise the brake keeps k = 1 (at rope 1 m the
//! ramps are 2 s long and the standard error is 1–4 %: k = 1 there, where 2 % of slip
//! is 1–2 mm). A value read again unchanged (the same PLC sample) is taken once.

use super::ratio::SpeedRatio;
use super::segment::SegmentFit;

/// The window starts this long after the delay in use (the lag's transient), s.
pub const RAMP_SETTLE_S: f64 = 0.3;
/// A creep-only ramp's window ends where the reference passes this fraction of v_min.
pub const RAMP_UNTIL_V_MIN: f64 = 0.75;
/// Least samples of the fit.
const MIN_SAMPLES: f64 = 40.0;
/// Least spread span of the fit
/// ([`Fit::spread_span_s`](super::poly::Fit::spread_span_s)), s.
const MIN_SPAN_S: f64 = 0.8;
/// Largest residual standard deviation, m: laser noise (≈ 0.5 mm), chatter in the
/// low-speed band (≈ 1 mm) and a PLC link's age jitter (≈ 1 mm at 0.1 m/s).
pub const MAX_RESIDUAL_M: f64 = 0.004;
/// Largest standard error of the ratio: above it the brake keeps k = 1.
pub const MAX_RATIO_SE: f64 = 0.008;

/// Least-squares parabola through (t, travelled) over one stage-1 ramp.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RampRatio {
    /// Keyed by the ramp's end (the short profile's brake, the creep-only profile's
    /// creep start), s.
    ramp: SegmentFit,
}

impl RampRatio {
    /// Feed a reading of the ramp that ends at `ramp_end_s` (a new ramp restarts the
    /// sums, centred on the window's expected middle).
    pub fn observe(&mut self, ramp_end_s: f64, now_s: f64, x_m: f64) {
        let centre_s = 0.5 * (now_s + ramp_end_s);
        self.ramp.observe(ramp_end_s, Some(centre_s), now_s, x_m);
    }

    /// The ratio `x''/a_mps2` of the ramp that ended at `ramp_end_s`, when the fit is
    /// good enough (see the module docs).
    pub fn ratio(&self, ramp_end_s: f64, a_mps2: f64) -> Option<f64> {
        let fit = self.ramp.fit(ramp_end_s, MIN_SAMPLES, MIN_SPAN_S)?;
        let (x2, se, sigma_m) = fit.second_derivative()?;
        // A ramp rate of 0 or below gives no plausible ratio (nor does NaN).
        let k = x2 / a_mps2;
        (sigma_m <= MAX_RESIDUAL_M && se / a_mps2 <= MAX_RATIO_SE && SpeedRatio::plausible(k))
            .then_some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ramp of `a` over `t1` from `t0` on a drive of delay `d` and ratio `k`,
    /// sampled every 10 ms inside the window, with `noise(i)` added.
    fn ramp(t0: f64, t1: f64, a: f64, d: f64, k: f64, noise: impl Fn(usize) -> f64) -> RampRatio {
        let mut r = RampRatio::default();
        let from = t0 + d + RAMP_SETTLE_S;
        let n = ((t0 + t1 - from) / 0.01) as usize;
        for i in 0..=n {
            let t = from + 0.01 * i as f64;
            let te = (t - t0 - d).max(0.0);
            r.observe(t0 + t1, t, 0.5 * k * a * te * te + noise(i));
        }
        r
    }

    #[test]
    fn the_ramp_reads_the_ratio_whatever_the_delay() {
        let (t1, a) = (4.0, 0.075 / 4.0);
        for d in [0.1, 0.2, 0.35] {
            let noise = |i: usize| 0.0005 * if i % 2 == 0 { 1.0 } else { -1.0 };
            let r = ramp(10.0, t1, a, d, 0.97, noise);
            let k = r.ratio(10.0 + t1, a).unwrap();
            assert!((k - 0.97).abs() < 0.003, "d {d}: {k}");
            // Another ramp: nothing yet.
            assert_eq!(r.ratio(20.0, a), None);
        }
    }

    #[test]
    fn a_weak_or_disturbed_signal_gives_no_ratio() {
        let (t1, a) = (4.0, 0.075 / 4.0);
        // Too short a ramp (a window under MIN_SPAN_S).
        let short = ramp(0.0, 1.0, a, 0.1, 0.97, |_| 0.0);
        assert_eq!(short.ratio(1.0, a), None);
        // Noise of ±5 mm: the residual.
        let noisy = ramp(0.0, t1, a, 0.1, 0.97, |i| {
            0.005 * if i % 2 == 0 { 1.0 } else { -1.0 }
        });
        assert_eq!(noisy.ratio(t1, a), None);
        // A laser stuck on one value: one sample.
        let mut stuck = RampRatio::default();
        for i in 0..300 {
            stuck.observe(t1, 1.5 + 0.01 * f64::from(i), 0.1);
        }
        assert_eq!(stuck.ratio(t1, a), None);
        // An implausible ratio (a drive 30 % fast).
        let fast = ramp(0.0, t1, a, 0.1, 1.3, |_| 0.0);
        assert_eq!(fast.ratio(t1, a), None);
        // A non-finite reading is skipped.
        let mut r = ramp(0.0, t1, a, 0.1, 0.98, |_| 0.0);
        r.observe(t1, 4.0, f64::NAN);
        assert!((r.ratio(t1, a).unwrap() - 0.98).abs() < 1e-6);
    }
}
