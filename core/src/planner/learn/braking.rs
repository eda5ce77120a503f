//! The learned braking-distance model `d_b(v_b, a) = k·v_b²/(2a) + τ_b·v_b + s_b`.
//!
//! # Why this shape
//! Stage 5 ramps the reference from `v_b` to 0 at `a = v_c/t1(rope)`. What the laser
//! sees from the brake command to standstill is, on a drive with an effective delay
//! `τ` (dead time + motor lag + the laser/PLC latency, the same delay stage 1 shows)
//! running at `k` × its reference, and a mechanical brake that slides `s` after it
//! engages: `k·v_b·τ + k·v_b²/(2a) + s`. The ramp part is known exactly (the planner
//! commands `a`, and measures `k`), so it is taken out of every measurement; what is
//! fitted is the "coast" `c(v_b) = d_b − k·v_b²/(2a) = τ_b·v_b + s_b`, which does
//! not depend on the rope. One measurement at `v_min` therefore fixes `d_b(v_min, a)`
//! at every rope length, which is what the 4→5 switch needs; the split between `τ_b`
//! and `s_b` (which matters only for short moves braking from below `v_min`) is
//! regularised towards `τ_b` = the learned drive delay and `s_b` = 0, and refined by
//! measurements at other `v_b` (short moves).
//!
//! The configured table stays in the fit as one pseudo-measurement of the coast at
//! `v_min` (weight of a measurement with [`TABLE_SIGMA_M`]): a right table keeps the
//! model right against noisy measurements, a wrong one is outvoted after one or two
//! moves. A measurement's weight falls with the length of its brake ramp `v_b/a`
//! (beyond [`NOMINAL_BRAKE_S`]): slow ramps spend long in the drive's low-speed
//! chatter band and their distances scatter by centimetres.
//!
//! Patching table cells instead would teach only the one cell a move brakes at, would
//! not transfer between rope lengths, and would keep the table's shape, which for the
//! paper's Table 1 is not the physical one (it grows like 0.2·v, its implied coast is
//! negative above 0.1 m/s).
//!
//! The fit is a weighted least-squares with exponential forgetting (memory of
//! [`MEMORY_MOVES`] moves, so the model follows a crane that changes slowly) over
//! sums that are O(1) to update and that persist whole.

use serde::{Deserialize, Serialize};

/// Measurement noise assumed for one braking distance (laser reading at the switch,
/// brake slide, chatter), m, for a brake ramp up to [`NOMINAL_BRAKE_S`] long.
const MEASUREMENT_SIGMA_M: f64 = 0.0015;
/// Brake-ramp duration up to which a measurement has the full weight, s (the paper's
/// 0.1 m/s at 0.25 m/s²); longer ramps scale the noise with their duration.
pub const NOMINAL_BRAKE_S: f64 = 0.4;
/// Weight of the configured table's coast at v_min, as a measurement of this noise, m.
pub const TABLE_SIGMA_M: f64 = 0.005;
/// Prior spread of `τ_b` around the learned drive delay, s. Wide: the priors only
/// split what the data cannot (τ_b against s_b at one speed); they must not pull the
/// observed coast at v_min away from the table and the measurements.
const PRIOR_DELAY_SIGMA_S: f64 = 0.15;
/// Prior spread of the slide `s_b` around 0, m.
const PRIOR_SLIDE_SIGMA_M: f64 = 0.01;
/// Forgetting: one measurement's weight decays by this factor per later measurement.
const FORGET: f64 = 0.8;
/// Effective memory of the fit, moves (1 / (1 − [`FORGET`])).
pub const MEMORY_MOVES: f64 = 1.0 / (1.0 - FORGET);

/// Plausible range of the fitted `τ_b`, s.
pub const DELAY_RANGE_S: (f64, f64) = (0.0, 1.0);
/// Plausible range of the fitted slide `s_b`, m.
pub const SLIDE_RANGE_M: (f64, f64) = (-0.02, 0.05);

/// The fitted braking model and the sums it was fitted from (persisted whole).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakingFit {
    /// Fitted coast time `τ_b`, s.
    pub delay_s: f64,
    /// Fitted constant part `s_b` (brake slide), m.
    pub slide_m: f64,
    /// Prior centre of `τ_b` used by the last solve (the learned drive delay), s.
    pub prior_delay_s: f64,
    /// The configured table's (v_min m/s, coast m): its pseudo-measurement.
    pub table_coast: (f64, f64),
    /// Σw, Σw·v, Σw·v², Σw·c, Σw·v·c over the measurements (with forgetting).
    pub sums: [f64; 5],
    /// Braking measurements taught since the last reset.
    pub measurements: u32,
}

impl BrakingFit {
    /// A fit with no measurement yet (only used as the start of [`Self::learn`]).
    fn empty(prior_delay_s: f64, table_coast: (f64, f64)) -> Self {
        Self {
            delay_s: prior_delay_s,
            slide_m: 0.0,
            prior_delay_s,
            table_coast,
            sums: [0.0; 5],
            measurements: 0,
        }
    }

    /// The coast `τ_b·v + s_b`, m (v ≥ 0).
    pub fn coast_m(&self, v_mps: f64) -> f64 {
        self.delay_s * v_mps.abs() + self.slide_m
    }

    /// Predicted braking distance from `v_mps` at ramp `a_mps2`, speed ratio `ratio`, m ≥ 0.
    pub fn distance_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        let d = self.coast_m(v_mps) + ratio * v_mps * v_mps / (2.0 * a_mps2);
        if d.is_finite() {
            d.max(0.0)
        } else {
            0.0
        }
    }

    /// Add one measurement: braking from `v_b_mps` at ramp `a_mps2` and ratio `ratio`
    /// took `measured_m`. `prior_delay_s` is the drive delay in use (the prior of `τ_b`),
    /// `table_coast` the configured table's (v_min, coast) (used when starting a fit).
    /// Returns the updated fit, or `None` when the result is outside the plausible
    /// ranges (the measurement is then not taught).
    pub fn learn(
        previous: Option<&Self>,
        (v_b_mps, a_mps2, ratio, measured_m): (f64, f64, f64, f64),
        prior_delay_s: f64,
        table_coast: (f64, f64),
    ) -> Option<Self> {
        let inputs = [v_b_mps, a_mps2, ratio, measured_m, prior_delay_s];
        if !inputs.iter().all(|x| x.is_finite()) || v_b_mps <= 0.0 || a_mps2 <= 0.0 {
            return None;
        }
        let mut fit = previous
            .copied()
            .unwrap_or_else(|| Self::empty(prior_delay_s, table_coast));
        let c = measured_m - ratio * v_b_mps * v_b_mps / (2.0 * a_mps2);
        let sigma = MEASUREMENT_SIGMA_M * (v_b_mps / a_mps2 / NOMINAL_BRAKE_S).max(1.0);
        let w = 1.0 / (sigma * sigma);
        for s in &mut fit.sums {
            *s *= FORGET;
        }
        let v = v_b_mps;
        for (s, add) in fit
            .sums
            .iter_mut()
            .zip([w, w * v, w * v * v, w * c, w * v * c])
        {
            *s += add;
        }
        fit.measurements = fit.measurements.saturating_add(1);
        fit.prior_delay_s = prior_delay_s;
        let solved = fit.solve()?;
        solved.plausible().then_some(solved)
    }

    /// Solve the regularised normal equations for (τ_b, s_b), the table's
    /// pseudo-measurement included.
    fn solve(mut self) -> Option<Self> {
        let (vt, ct) = self.table_coast;
        let wt = 1.0 / (TABLE_SIGMA_M * TABLE_SIGMA_M);
        let [sw, sv, svv, sc, svc] = self.sums;
        let (sw, sv, svv, sc, svc) = (
            sw + wt,
            sv + wt * vt,
            svv + wt * vt * vt,
            sc + wt * ct,
            svc + wt * vt * ct,
        );
        let lt = 1.0 / (PRIOR_DELAY_SIGMA_S * PRIOR_DELAY_SIGMA_S);
        let ls = 1.0 / (PRIOR_SLIDE_SIGMA_M * PRIOR_SLIDE_SIGMA_M);
        // [svv + lt, sv; sv, sw + ls] · [τ; s] = [svc + lt·τp; sc]
        let (m11, m12, m22) = (svv + lt, sv, sw + ls);
        let (r1, r2) = (svc + lt * self.prior_delay_s, sc);
        let det = m11 * m22 - m12 * m12;
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        self.delay_s = (r1 * m22 - m12 * r2) / det;
        self.slide_m = (m11 * r2 - m12 * r1) / det;
        Some(self)
    }

    /// Every number finite and the fitted parameters inside their ranges.
    pub fn plausible(&self) -> bool {
        let finite = self.sums.iter().all(|s| s.is_finite())
            && self.table_coast.0.is_finite()
            && self.table_coast.1.is_finite()
            && self.delay_s.is_finite()
            && self.slide_m.is_finite()
            && self.prior_delay_s.is_finite();
        finite
            && self.sums[0] >= 0.0
            && self.sums[2] >= 0.0
            && (DELAY_RANGE_S.0..=DELAY_RANGE_S.1).contains(&self.delay_s)
            && (SLIDE_RANGE_M.0..=SLIDE_RANGE_M.1).contains(&self.slide_m)
            && (DELAY_RANGE_S.0..=DELAY_RANGE_S.1).contains(&self.prior_delay_s)
    }

    /// The fit re-solved from its own sums matches its stored parameters (a restored
    /// state whose numbers were edited or corrupted does not).
    pub fn consistent(&self) -> bool {
        self.measurements > 0
            && self.plausible()
            && self.solve().is_some_and(|s| {
                (s.delay_s - self.delay_s).abs() <= 1e-6 + 1e-6 * self.delay_s.abs()
                    && (s.slide_m - self.slide_m).abs() <= 1e-7 + 1e-6 * self.slide_m.abs()
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: f64 = 0.25;

    fn crane(v: f64, tau: f64, slide: f64, k: f64) -> f64 {
        k * (v * tau + v * v / (2.0 * A)) + slide
    }

    /// The paper's table at v_min: 0.020 m, essentially the ramp part alone.
    fn paper_table_coast() -> (f64, f64) {
        (0.1, 0.020 - 0.01 / (2.0 * A))
    }

    fn learn(prev: Option<&BrakingFit>, v: f64, a: f64, k: f64, d: f64) -> Option<BrakingFit> {
        BrakingFit::learn(prev, (v, a, k, d), 0.2, paper_table_coast())
    }

    #[test]
    fn two_measurements_outvote_a_table_half_the_real_distance() {
        let d = crane(0.1, 0.2, 0.001, 0.98);
        let one = learn(None, 0.1, A, 0.98, d).unwrap();
        let two = learn(Some(&one), 0.1, A, 0.98, d).unwrap();
        let e1 = (one.distance_m(0.1, A, 0.98) - d).abs();
        let e2 = (two.distance_m(0.1, A, 0.98) - d).abs();
        assert!(e1 < 0.005 && e2 < 0.0025 && e2 < e1, "{e1} {e2}");
        // Another rope (another a): the ramp part is exchanged exactly.
        let a2 = 0.1;
        let want = d - 0.98 * 0.01 / (2.0 * A) + 0.98 * 0.01 / (2.0 * a2);
        assert!((two.distance_m(0.1, a2, 0.98) - want).abs() < 0.0025);
        assert!(two.consistent());
    }

    #[test]
    fn a_right_table_stays_right_against_a_slow_noisy_brake() {
        let right = crane(0.1, 0.2, 0.001, 1.0);
        let table = (0.1, right - 0.01 / (2.0 * A));
        // A creep-only move's slow ramp (a = 0.025: 4 s in the chatter band), 1 cm off.
        let slow = 0.025;
        let d = right - 0.01 / (2.0 * A) + 0.01 / (2.0 * slow) + 0.01;
        let f = BrakingFit::learn(None, (0.1, slow, 1.0, d), 0.2, table).unwrap();
        assert!((f.distance_m(0.1, A, 1.0) - right).abs() < 0.001, "{f:?}");
    }

    #[test]
    fn noisy_measurements_average_and_other_speeds_refine_the_slope() {
        let (tau, slide) = (0.3, 0.002);
        let mut fit = None;
        let noise = [
            0.0012, -0.0009, 0.0004, -0.0013, 0.0008, 0.0, -0.0004, 0.001,
        ];
        for (i, n) in noise.iter().enumerate() {
            let v = [0.1, 0.05, 0.1, 0.07][i % 4];
            let d = crane(v, tau, slide, 1.0) + n;
            fit = learn(fit.as_ref(), v, A, 1.0, d);
            assert!(fit.is_some());
        }
        let f = fit.unwrap();
        let e = f.distance_m(0.1, A, 1.0) - crane(0.1, tau, slide, 1.0);
        // Priors 0.1 s and a table 3 cm off still pull a little.
        assert!(e.abs() < 2.5e-3, "{e} {f:?}");
        assert!((f.distance_m(0.05, A, 1.0) - crane(0.05, tau, slide, 1.0)).abs() < 2e-3);
        assert_eq!(f.measurements, 8);
    }

    #[test]
    fn implausible_and_non_finite_measurements_are_refused() {
        assert!(learn(None, 0.1, A, 1.0, 1.5).is_none());
        assert!(learn(None, 0.1, A, 1.0, f64::NAN).is_none());
        assert!(learn(None, 0.0, A, 1.0, 0.02).is_none());
        assert!(learn(None, 0.1, 0.0, 1.0, 0.02).is_none());
        let mut f = learn(None, 0.1, A, 1.0, 0.04).unwrap();
        assert!(f.consistent());
        f.slide_m += 0.01;
        assert!(!f.consistent(), "edited parameters are detected");
    }
}
