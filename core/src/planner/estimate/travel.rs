//! Within-move fit of the drive for the direct profile: the laser travel against the
//! reference the drive has seen,
//! `x(t) ≈ k·R(t − τ) − k·δτ·V(t − τ) + k·g·A(t − τ)` (`R` the reference integral,
//! `V` the reference, `A` its rate, `τ` the configured delay), linear least squares in
//! `(k, k·δτ, k·g)`. It gives the speed ratio `k` and the delay error `δτ` from any
//! profile shape with at least [`MIN_TRAVEL_M`] of travel, cruise or not (a short move
//! uses the last such move's ratio), and `g`, what a motor's first-order lag adds to a
//! plain delay: a lag of time constant `T_L` follows a ramp `T_L` late, but it starts
//! and ends the ramp smoothly, ahead of the delayed reference by `A·T_L²/2` once the
//! ramp runs (`g = T_L²/2`; the Taylor term of `1/(1 + T_L·s)` against `e^(−T_L·s)`).
//! At rest both end at the same place; in between, a stop predicted with the plain
//! delay reads the lag's smooth start of the deceleration as a stop too short.
//! Sums only: no allocation, O(1) per sample.

use super::lsq::Moments;
use super::ratio::SpeedRatio;

/// Largest delay correction taken from the fit, s (the learner bounds the delay it
/// makes by [`super::delay::delay_bounds_s`]; a drive 0.10 s dead + 0.15 s lag
/// configured 0.05 s is 0.2 s off).
pub const DELAY_CORRECTION_MAX_S: f64 = 0.5;
/// Largest lag term taken from the fit, s² (`T_L²/2` of a 0.5 s lag).
pub const LAG_TERM_MAX_S2: f64 = 0.125;
/// The fit is used once the seen reference integral reaches this, m: on shorter
/// travel the chatter, the brake release and the lag transients bias it by more
/// than the slip it measures (measured: 1 cm errors on 0.5 m moves).
pub const MIN_TRAVEL_M: f64 = 1.0;
const MIN_SAMPLES: f64 = 30.0;
/// A short move's fit ([`TravelFit::short_travel`]) needs this much seen reference
/// integral, m.
pub const SHORT_MIN_TRAVEL_M: f64 = 0.03;
/// Largest standard error of a short move's delay ([`TravelFit::short_travel`]), s:
/// 10 ms is 1.5 mm of stop on a 0.5 m move at rope 4 m.
pub const SHORT_DELAY_SE_MAX_S: f64 = 0.01;

/// Least `1 − R²` of the reference against its integral for the fit to separate the
/// delay error from the ratio (a move of one shape, e.g. only a cruise, cannot).
const MIN_SEPARATION: f64 = 1e-3;

/// The fit's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Travel {
    /// Measured / commanded speed.
    pub ratio: f64,
    /// Delay error against the delay the samples were taken with, s.
    pub delay_error_s: f64,
    /// The lag term `g` (module docs), s²; 0 when the data do not determine it.
    pub lag_term_s2: f64,
}

/// The moments of `x = k·R + m·V + n·A` (m = −k·δτ, n = k·g) over the move.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TravelFit {
    /// φ = (R, V, A), x.
    moments: Moments<3>,
    /// Σx², for the residual of [`Self::short_travel`].
    xx: f64,
    r_max: f64,
}

impl TravelFit {
    /// One laser sample: travelled `x_m`, reference integral `r_m`, reference
    /// `v_mps` and its rate `a_mps2` as the drive saw them (one delay ago).
    pub fn add(&mut self, x_m: f64, r_m: f64, v_mps: f64, a_mps2: f64) {
        if !(x_m.is_finite() && r_m.is_finite() && v_mps.is_finite() && a_mps2.is_finite())
            || r_m <= 0.0
        {
            return;
        }
        self.moments.add([r_m, v_mps, a_mps2], x_m);
        self.xx += x_m * x_m;
        self.r_max = self.r_max.max(r_m);
    }

    /// `(k, δτ)` when the data determine them, `δτ` clamped to ±[`DELAY_CORRECTION_MAX_S`].
    pub fn solve(&self) -> Option<(f64, f64)> {
        self.travel().map(|t| (t.ratio, t.delay_error_s))
    }

    /// The fit of a move too short for [`Self::travel`]'s [`MIN_TRAVEL_M`]: the same
    /// three parameters from [`SHORT_MIN_TRAVEL_M`] of travel on, when the delay's
    /// standard error (from the residual, propagated through `δτ = −m/k`) is at most
    /// [`SHORT_DELAY_SE_MAX_S`]. On the ramp up from rest it is the ramp's
    /// parabola-vertex fit; a short move's whole first pulse (up and down) separates
    /// the ratio from the delay. [`Self::travel`] once that has its data.
    pub fn short_travel(&self) -> Option<Travel> {
        if self.r_max >= MIN_TRAVEL_M {
            return self.travel();
        }
        let m = &self.moments;
        if m.n < MIN_SAMPLES || self.r_max < SHORT_MIN_TRAVEL_M {
            return None;
        }
        let ch = m.factor()?;
        let [k, m_s, n_s] = ch.solve(&m.rhs)?;
        let rss = self.xx - (k * m.rhs[0] + m_s * m.rhs[1] + n_s * m.rhs[2]);
        let var = (rss / (m.n - 3.0)).max(0.0);
        let c = ch.inverse();
        let (dk, dm) = (m_s / (k * k), -1.0 / k);
        let var_delay = var * (dk * dk * c[0][0] + dm * dm * c[1][1] + 2.0 * dk * dm * c[0][1]);
        (var_delay.sqrt() <= SHORT_DELAY_SE_MAX_S)
            .then(|| Self::answer(k, m_s, n_s))
            .flatten()
    }

    /// `Travel` from the fitted `(k, m, n)` (module docs); `None` when implausible.
    fn answer(k: f64, m_s: f64, n_s: f64) -> Option<Travel> {
        // m_s = −k·δτ, n_s = k·(g + δτ²/2): `R(t − τ − δτ)` linearised in δτ
        // leaves its second-order term on `A` too, which a prediction that shifts
        // `R` by the whole delay must not count twice.
        let raw = -m_s / k;
        let dtau = raw.clamp(-DELAY_CORRECTION_MAX_S, DELAY_CORRECTION_MAX_S);
        let g = (n_s / k - 0.5 * raw * raw).clamp(0.0, LAG_TERM_MAX_S2);
        (SpeedRatio::plausible(k) && dtau.is_finite() && g.is_finite()).then_some(Travel {
            ratio: k,
            delay_error_s: dtau,
            lag_term_s2: g,
        })
    }

    /// The whole answer: with the lag term when the data separate it (ramps that
    /// start and end), else the fit of `(R, V)` alone, else of `R` alone.
    pub fn travel(&self) -> Option<Travel> {
        let m = &self.moments;
        if m.n < MIN_SAMPLES || self.r_max < MIN_TRAVEL_M {
            return None;
        }
        let answer = Self::answer;
        let three = m
            .factor()
            .filter(|ch| ch.min_relative_pivot() > MIN_SEPARATION)
            .and_then(|ch| ch.solve(&m.rhs));
        if let Some([k, m_s, n_s]) = three {
            return answer(k, m_s, n_s);
        }
        let two = Moments::<2> {
            normal: [
                [m.normal[0][0], m.normal[0][1]],
                [m.normal[1][0], m.normal[1][1]],
            ],
            rhs: [m.rhs[0], m.rhs[1]],
            n: m.n,
        };
        let both = two
            .factor()
            .filter(|ch| ch.min_relative_pivot() > MIN_SEPARATION)
            .and_then(|ch| ch.solve(&two.rhs));
        match both {
            Some([k, m_s]) => answer(k, m_s, 0.0),
            // Collinear (e.g. only a cruise): the ratio alone, x = k·R.
            None => answer(m.rhs[0] / m.normal[0][0], 0.0, 0.0),
        }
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
            f.add(0.98 * r(t - 0.03), r(t), v(t), 0.0);
        }
        let (k, dtau) = f.solve().unwrap();
        assert!((k - 0.98).abs() < 1e-3, "{k}");
        assert!((dtau - 0.03).abs() < 2e-3, "{dtau}");
        assert_eq!(TravelFit::default().solve(), None);
    }

    #[test]
    fn a_short_move_reads_its_delay_from_one_pulse_once_the_fit_is_sure() {
        // A 0.25 m triangular pulse (0.25 m/s² up for 1 s, down for 1 s), the drive
        // 0.05 s later than configured and 1.5 % slow, laser noise ±0.5 mm (a fixed
        // sequence); samples one delay late, as the planner feeds them.
        let (dtau, k) = (0.05, 0.985);
        let v = |t: f64| {
            if t <= 0.0 {
                0.0
            } else if t < 1.0 {
                0.25 * t
            } else {
                (0.5 - 0.25 * t).max(0.0)
            }
        };
        let a = |t: f64| {
            if (0.0..1.0).contains(&t) {
                0.25
            } else if (1.0..2.0).contains(&t) {
                -0.25
            } else {
                0.0
            }
        };
        let r = |t: f64| {
            let t = t.clamp(0.0, 2.0);
            if t < 1.0 {
                0.125 * t * t
            } else {
                0.25 - 0.125 * (2.0 - t) * (2.0 - t)
            }
        };
        let mut f = TravelFit::default();
        let mut first_sure = None;
        for i in 0..200 {
            let t = i as f64 * 0.01;
            let noise = 0.0005 * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
            f.add(k * r(t - dtau) + noise, r(t), v(t), a(t));
            if first_sure.is_none() && f.short_travel().is_some() {
                first_sure = Some(r(t));
            }
        }
        // Not from the first few centimetres; the whole pulse gives it within 10 ms.
        assert!(
            first_sure.is_some_and(|r| r >= SHORT_MIN_TRAVEL_M),
            "{first_sure:?}"
        );
        let got = f.short_travel().unwrap();
        assert!((got.delay_error_s - dtau).abs() < 0.01, "{got:?}");
        assert!((got.ratio - k).abs() < 0.02, "{got:?}");
        // Ten samples: nothing.
        let mut few = TravelFit::default();
        for i in 0..10 {
            let t = 0.5 + i as f64 * 0.01;
            few.add(k * r(t - dtau), r(t), v(t), a(t));
        }
        assert_eq!(few.short_travel(), None);
    }

    #[test]
    fn reads_a_first_order_lag_as_delay_plus_its_ramp_lead() {
        // Ramp 0.25 m/s² for 4 s, cruise 4 s, ramp down; the drive a plain 0.1 s delay
        // then a 0.15 s first-order lag, 1.5 % slow; configured delay 0.1 s.
        let (dead, lag, k, dt) = (0.1, 0.15, 0.985, 0.001);
        let v = |t: f64| {
            if t < 0.0 {
                0.0
            } else if t < 4.0 {
                0.25 * t
            } else if t < 8.0 {
                1.0
            } else {
                (1.0 - 0.25 * (t - 8.0)).max(0.0)
            }
        };
        let a = |t: f64| {
            if (0.0..4.0).contains(&t) {
                0.25
            } else if (8.0..12.0).contains(&t) {
                -0.25
            } else {
                0.0
            }
        };
        let (mut r, mut y, mut x) = (0.0, 0.0, 0.0);
        let mut f = TravelFit::default();
        for i in 0..13_000 {
            let t = i as f64 * dt;
            // The drive's speed: the delayed reference through the lag.
            y += (k * v(t - dead) - y) * dt / lag;
            x += y * dt;
            r += v(t - dead) * dt;
            if i % 10 == 0 && r > 0.0 {
                f.add(x, r, v(t - dead), a(t - dead));
            }
        }
        let t = f.travel().unwrap();
        assert!((t.ratio - k).abs() < 2e-3, "{t:?}");
        assert!((t.delay_error_s - lag).abs() < 5e-3, "{t:?}");
        let g = lag * lag / 2.0;
        assert!((t.lag_term_s2 - g).abs() < 0.3 * g, "{t:?}");
    }
}
