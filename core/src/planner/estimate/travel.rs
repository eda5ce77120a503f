//! Within-move fit of the drive for the direct profile: the laser travel against the
//! reference the drive has seen, `x(t) ≈ k·R(t − τ) − k·δτ·V(t − τ)` (`R` the reference
//! integral, `V` the reference, `τ` the configured delay), linear least squares in
//! `(k, k·δτ)`. It gives the speed ratio `k` and the delay error `δτ` from any profile
//! shape with at least [`MIN_TRAVEL_M`] of travel, cruise or not; a short move uses the
//! last such move's ratio. Sums only: no allocation, O(1) per sample.

use super::lsq::Moments;
use super::ratio::SpeedRatio;

/// Largest delay correction taken from the fit, s (the learner bounds the delay it
/// makes by [`super::delay::delay_bounds_s`]; a drive 0.10 s dead + 0.15 s lag
/// configured 0.05 s is 0.2 s off).
pub const DELAY_CORRECTION_MAX_S: f64 = 0.5;
/// The fit is used once the seen reference integral reaches this, m: on shorter
/// travel the chatter, the brake release and the lag transients bias it by more
/// than the slip it measures (measured: 1 cm errors on 0.5 m moves).
pub const MIN_TRAVEL_M: f64 = 1.0;
const MIN_SAMPLES: f64 = 30.0;

/// Least `1 − R²` of the reference against its integral for the fit to separate the
/// delay error from the ratio (a move of one shape, e.g. only a cruise, cannot).
const MIN_SEPARATION: f64 = 1e-3;

/// The moments of `x = k·R + m·V` (m = −k·δτ) over the move.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TravelFit {
    /// φ = (R, V), x.
    moments: Moments<2>,
    r_max: f64,
}

impl TravelFit {
    /// One laser sample: travelled `x_m`, reference integral `r_m` and reference
    /// `v_mps` as the drive saw them (one delay ago).
    pub fn add(&mut self, x_m: f64, r_m: f64, v_mps: f64) {
        if !(x_m.is_finite() && r_m.is_finite() && v_mps.is_finite()) || r_m <= 0.0 {
            return;
        }
        self.moments.add([r_m, v_mps], x_m);
        self.r_max = self.r_max.max(r_m);
    }

    /// `(k, δτ)` when the data determine them, `δτ` clamped to ±[`DELAY_CORRECTION_MAX_S`].
    pub fn solve(&self) -> Option<(f64, f64)> {
        let m = &self.moments;
        if m.n < MIN_SAMPLES || self.r_max < MIN_TRAVEL_M {
            return None;
        }
        let both = m
            .factor()
            .filter(|ch| ch.min_relative_pivot() > MIN_SEPARATION)
            .and_then(|ch| ch.solve(&m.rhs));
        let Some([k, m_s]) = both else {
            // Collinear (e.g. only a cruise): the ratio alone, x = k·R.
            let k = m.rhs[0] / m.normal[0][0];
            return SpeedRatio::plausible(k).then_some((k, 0.0));
        };
        // m_s = −k·δτ.
        let dtau = (-m_s / k).clamp(-DELAY_CORRECTION_MAX_S, DELAY_CORRECTION_MAX_S);
        (SpeedRatio::plausible(k) && dtau.is_finite()).then_some((k, dtau))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_ratio_and_delay_error_from_a_ramp_and_cruise() {
        // Reference: ramp 0.25 m/s² for 4 s then 1 m/s; the drive is 0.03 s later
        // than configured and 2 % slow.
        let v = |t: f64| (0.25 * t).clamp(0.0, 1.0);
        let r = |t: f64| {
            if t < 4.0 {
                0.125 * t.max(0.0).powi(2)
            } else {
                2.0 + (t - 4.0)
            }
        };
        let mut f = TravelFit::default();
        for i in 0..800 {
            let t = i as f64 * 0.01;
            f.add(0.98 * r(t - 0.03), r(t), v(t));
        }
        let (k, dtau) = f.solve().unwrap();
        assert!((k - 0.98).abs() < 1e-3, "{k}");
        assert!((dtau - 0.03).abs() < 2e-3, "{dtau}");
        assert_eq!(TravelFit::default().solve(), None);
    }
}
