//! The speed ratio of a creep-only move, for its brake decision, before any is measured.
//!
//! The ratio `k` (measured / commanded speed) is fitted on a cruise or creep of at
//! least 1.5 s ([`super::ratio`]). A creep-only or short move has none, and
//! until a move has measured one the brake decision used `k` = 1: on a drive 2 % slow
//! that is 2 % of the brake's ramp part `v²/(2a)`, which at a period-long brake
//! (a = v_min/t1) is 4 mm at rope 4 m — the 2–5 mm such moves stopped short.
//!
//! A creep-only move can still fit its creep: from the delay in use +
//! [`CREEP_SETTLE_S`] after the creep began (the stage-1 ramp is slow, a ≤ v_min/t1,
//! so the lag's transient is below 0.3 % of the speed by then), by least squares on at
//! least [`CREEP_MIN_SPAN_S`]: `k = slope / v_min` ([`CreepSlope`]). It does not depend
//! on the delay being right (±0.6 % from the laser's noise over 0.45 s). A short move
//! (no creep) or a creep too short for it keeps k = 1 until a ratio is measured.
//! (The ratio of the whole travel to the delayed reference's was tried: with the
//! configured delay 0.15 s off, 0.05 s wrong and 0.1 s of unlisted lag, it was 7–9 %
//! off at rope 1 m, worse than the slip it replaces.)

use super::ratio::SpeedRatio;
use super::segment::SegmentFit;

/// The creep slope is fitted from this long after the delay in use, s.
pub const CREEP_SETTLE_S: f64 = 0.2;
/// Least span of the creep slope fit, s.
pub const CREEP_MIN_SPAN_S: f64 = 0.3;
/// Least samples of the creep slope fit.
const CREEP_MIN_SAMPLES: f64 = 20.0;

/// Least-squares line through (t, travelled) over one creep
/// ([`Fit`](super::poly::Fit)'s sums, the same as the cruise and creep slopes
/// of [`SpeedRatio`], over a window that starts earlier; a value read again unchanged
/// is taken once).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CreepSlope {
    /// Keyed by the creep's start, s.
    creep: SegmentFit,
}

impl CreepSlope {
    /// Feed a reading of the creep that began at `creep_t0_s` (a new creep restarts
    /// the sums).
    pub fn observe(&mut self, creep_t0_s: f64, now_s: f64, travelled_m: f64) {
        self.creep.observe(creep_t0_s, None, now_s, travelled_m);
    }

    /// The fitted speed over `v_mps`, when the fit spans enough and is plausible.
    pub fn ratio(&self, creep_t0_s: f64, v_mps: f64) -> Option<f64> {
        let fit = self
            .creep
            .fit(creep_t0_s, CREEP_MIN_SAMPLES, CREEP_MIN_SPAN_S)?;
        let k = fit.slope()? / v_mps;
        SpeedRatio::plausible(k).then_some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_creep_slope_reads_the_ratio_once_it_spans_enough() {
        let (k, v) = (0.975, 0.1);
        let mut c = CreepSlope::default();
        // 10 ms cycles from 0.5 s into a creep that began at 14 s, ±0.5 mm of noise.
        for i in 0..50 {
            let t = 14.5 + 0.01 * f64::from(i);
            let noise = 0.0005 * if i % 2 == 0 { 1.0 } else { -1.0 };
            c.observe(14.0, t, 0.2 + k * v * (t - 14.0) + noise);
            let span_s = 0.01 * f64::from(i);
            if span_s < 0.28 {
                assert_eq!(c.ratio(14.0, v), None, "at {span_s} s");
            }
        }
        let got = c.ratio(14.0, v).unwrap();
        assert!((got - k).abs() < 0.01, "{got}");
        // Another creep: nothing yet.
        assert_eq!(c.ratio(20.0, v), None);
        c.observe(20.0, 20.5, 0.3);
        assert_eq!(c.ratio(20.0, v), None);
    }
}
