//! The learned braking-distance model
//! `d_b(v_b, a) = k·v_b²/(2a) + v_b·(τ_b + γ_b·a) + s_b` (brake from steady speed).
//!
//! # Why this shape
//! Stage 5 ramps the reference from `v_b` to 0 at `a`. What the laser sees from the
//! brake command to standstill is, on a drive with an effective delay `τ` (dead time +
//! motor lag + the laser/PLC latency, the same delay stage 1 shows) running at `k` ×
//! its reference, and a mechanical brake that slides `s` after it engages:
//! `k·v_b·τ + k·v_b²/(2a) + s`. The ramp part is known exactly (the planner commands
//! `a`, and measures `k`), so it is taken out of every measurement; what is fitted is
//! the "coast" `c(v_b, a) = d_b − k·v_b²/(2a) = v_b·(τ_b + γ_b·a) + s_b`, which does
//! not depend on the rope.
//!
//! **Why the coast time depends on the ramp rate (`γ_b`).** A linear drive (dead
//! time, first-order lag) coasts `k·v_b·τ` whatever the ramp: the lag's output
//! integrates to its input. What does not integrate away is nonlinear: a ramp close
//! to the drive's own ramp-generator limit cannot follow the low-speed chatter's
//! downward swings (the speed stays high longer), a brake that engages below a speed
//! threshold cuts a tail whose length grows with the ramp. Measured on the simulated
//! plant (`cargo run --release -p crane-sim --example braking_shape_tables`, VFD ramp limit 0.5 m/s²): from steady speed
//! the coast beyond `k·v_b·τ` is 0.4–0.8 mm for ramps of 0.02–0.1 m/s² and grows to
//! 2–3.7 mm at 0.5 m/s² (v_b = 0.1 m/s), about proportionally to `v_b·a` (0.06 m/s
//! shows 60–70 % of it). A coast fitted without `γ_b` from the fast brakes of short
//! ropes (a0 = v_max/t1 meets the drive's limit at rope 1 m) is 2–3 mm too long for
//! a short move braked over a whole period (a ≈ 0.03 m/s²); the first-order term
//! `γ_b·a` of the coast time carries it. Where all measurements share one ramp, the
//! prior `γ_b` = 0 keeps today's behaviour. Every effect it carries lengthens the
//! coast at a faster ramp, so the fit holds `γ_b ≥ 0`: a short brake at the ramp
//! limit next to one slow brake is scatter, not a coast that shrinks with the ramp
//! (free, it made the next fast brake's prediction fall below the short one).
//!
//! **A brake commanded while the reference still ramps up** (the short profile
//! brakes at its peak) travels `k·a_in·τ²/2` less than from steady speed: during the
//! delay the trolley is still on the up-ramp, `a_in·τ` below `v_b`
//! (`planner::profile::ramp_in_m`; measured: within 0.6 mm of this). This is
//! kinematics the planner knows (its ramp and its delay), not learned: a measurement
//! is converted to steady speed before it is fitted, and the prediction for such a
//! brake subtracts it again.
//!
//! The split between `τ_b`, `γ_b` and `s_b` is regularised towards `τ_b` = the
//! learned drive delay, `γ_b` = 0 and `s_b` = 0, and refined by measurements at other
//! speeds and ramps (short moves brake from below `v_min` at slow ramps).
//!
//! The configured table stays in the fit as one pseudo-measurement of the coast at
//! `v_min` (weight of a measurement with [`TABLE_SIGMA_M`], less the more it disagrees
//! with the measurements: σ² = [`TABLE_SIGMA_M`]² + disagreement²): a right table
//! keeps the model right against noisy measurements, a wrong one is outvoted by the
//! first move (the paper's table 2× off pulled a first lesson 1.7 mm towards it). It is placed at the measurements' mean ramp, so that only measurements at
//! different ramps decide `γ_b` (placed at its own ramp, the paper's table 2× off
//! would read as a coast that shrinks steeply with the ramp). Every measurement has the same weight: on the
//! simulated plant the scatter of slow ramps (5 s in the chatter band) is no larger
//! than that of fast ones (standard deviation of 5-brake means 0.2–0.7 mm against
//! 0.4–1.0 mm).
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

use super::lsq::solve_spd;

/// Measurement noise assumed for one braking distance (laser reading at the switch,
/// brake slide, chatter), m.
const MEASUREMENT_SIGMA_M: f64 = 0.0015;
/// Weight of the configured table's coast at v_min, as a measurement of this noise, m.
pub const TABLE_SIGMA_M: f64 = 0.005;
/// Prior spread of `τ_b` around the learned drive delay, s. Wide: the priors only
/// split what the data cannot (τ_b against s_b at one speed); they must not pull the
/// observed coast at v_min away from the table and the measurements.
const PRIOR_DELAY_SIGMA_S: f64 = 0.15;
/// Prior spread of `γ_b` around 0, s per m/s² (0.1: 5 ms more coast at 0.05 m/s²).
const PRIOR_RAMP_DELAY_SIGMA: f64 = 0.1;
/// Prior spread of the slide `s_b` around 0, m.
const PRIOR_SLIDE_SIGMA_M: f64 = 0.01;
/// Forgetting: one measurement's weight decays by this factor per later measurement.
pub const FORGET: f64 = 0.8;
/// Effective memory of the fit, moves (1 / (1 − [`FORGET`])).
pub const MEMORY_MOVES: f64 = 1.0 / (1.0 - FORGET);

/// Plausible range of the fitted `τ_b`, s.
pub const DELAY_RANGE_S: (f64, f64) = (0.0, 1.0);
/// Plausible range of the fitted `γ_b`, s per m/s² (at 0.5 m/s²: −0.1 to +0.2 s).
pub const RAMP_DELAY_RANGE: (f64, f64) = (-0.2, 0.4);
/// Plausible range of the fitted slide `s_b`, m.
pub const SLIDE_RANGE_M: (f64, f64) = (-0.02, 0.05);

/// One braking from steady speed: `v_b`, the ramp `a`, the speed ratio in use and
/// the distance from the brake command to standstill (a brake off an up-ramp is
/// converted first, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakeMeasurement {
    pub v_b_mps: f64,
    pub a_mps2: f64,
    pub ratio: f64,
    pub distance_m: f64,
}

/// The configured table's coast at one point: the fit's pseudo-measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableCoast {
    /// v_min, m/s.
    pub v_mps: f64,
    /// The table's ramp `v_max/t1(table rope)`, m/s².
    pub a_mps2: f64,
    /// The table's distance there less its ramp part, m.
    pub coast_m: f64,
}

/// The fitted braking model and the sums it was fitted from (persisted whole).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakingFit {
    /// Fitted coast time at a slow ramp `τ_b`, s.
    pub delay_s: f64,
    /// Fitted growth of the coast time with the ramp rate `γ_b`, s per m/s².
    pub ramp_delay_s_per_mps2: f64,
    /// Fitted constant part `s_b` (brake slide), m.
    pub slide_m: f64,
    /// Prior centre of `τ_b` used by the last solve (the learned drive delay), s.
    pub prior_delay_s: f64,
    /// The configured table's pseudo-measurement.
    pub table_coast: TableCoast,
    /// Σw·φφᵀ over the measurements (with forgetting), φ = (v, v·a, 1).
    pub normal: [[f64; 3]; 3],
    /// Σw·φ·c over the measurements (with forgetting).
    pub rhs: [f64; 3],
    /// Braking measurements taught since the last reset.
    pub measurements: u32,
}

/// The regressors of the coast `c = θ·φ`, θ = (τ_b, γ_b, s_b).
fn regressors(v_mps: f64, a_mps2: f64) -> [f64; 3] {
    [v_mps, v_mps * a_mps2, 1.0]
}

impl BrakingFit {
    /// A fit with no measurement yet (only used as the start of [`Self::learn`]).
    fn empty(prior_delay_s: f64, table_coast: TableCoast) -> Self {
        Self {
            delay_s: prior_delay_s,
            ramp_delay_s_per_mps2: 0.0,
            slide_m: 0.0,
            prior_delay_s,
            table_coast,
            normal: [[0.0; 3]; 3],
            rhs: [0.0; 3],
            measurements: 0,
        }
    }

    /// The coast `v·(τ_b + γ_b·a) + s_b` from steady speed `v` at ramp `a`, m.
    pub fn coast_m(&self, v_mps: f64, a_mps2: f64) -> f64 {
        let v = v_mps.abs();
        v * (self.delay_s + self.ramp_delay_s_per_mps2 * a_mps2.abs()) + self.slide_m
    }

    /// Predicted braking distance from `v_mps` at ramp `a_mps2`, speed ratio `ratio`, m ≥ 0.
    pub fn distance_m(&self, v_mps: f64, a_mps2: f64, ratio: f64) -> f64 {
        let d = self.coast_m(v_mps, a_mps2) + ratio * v_mps * v_mps / (2.0 * a_mps2);
        if d.is_finite() {
            d.max(0.0)
        } else {
            0.0
        }
    }

    /// Add one measurement. `prior_delay_s` is the drive delay in use (the prior of
    /// `τ_b`), `table_coast` the configured table's (used when starting a fit).
    /// Returns the updated fit, or `None` when the result is outside the plausible
    /// ranges (the measurement is then not taught).
    pub fn learn(
        previous: Option<&Self>,
        m: BrakeMeasurement,
        prior_delay_s: f64,
        table_coast: TableCoast,
    ) -> Option<Self> {
        let inputs = [m.v_b_mps, m.a_mps2, m.ratio, m.distance_m, prior_delay_s];
        if !inputs.iter().all(|x| x.is_finite()) || m.v_b_mps <= 0.0 || m.a_mps2 <= 0.0 {
            return None;
        }
        let mut fit = previous
            .copied()
            .unwrap_or_else(|| Self::empty(prior_delay_s, table_coast));
        let c = m.distance_m - m.ratio * m.v_b_mps * m.v_b_mps / (2.0 * m.a_mps2);
        let w = 1.0 / (MEASUREMENT_SIGMA_M * MEASUREMENT_SIGMA_M);
        let phi = regressors(m.v_b_mps, m.a_mps2);
        for i in 0..3 {
            for j in i..3 {
                let s = FORGET * fit.normal[i][j] + w * phi[i] * phi[j];
                fit.normal[i][j] = s;
                fit.normal[j][i] = s;
            }
            fit.rhs[i] = FORGET * fit.rhs[i] + w * phi[i] * c;
        }
        fit.measurements = fit.measurements.saturating_add(1);
        fit.prior_delay_s = prior_delay_s;
        let solved = fit.solve()?;
        solved.plausible().then_some(solved)
    }

    /// Solve the regularised normal equations for (τ_b, γ_b, s_b), the table's
    /// pseudo-measurement included, with `γ_b ≥ 0`: every effect the ramp term
    /// carries lengthens the coast at a faster ramp (module docs), so a fit that
    /// reads a shorter coast at the faster ramp has read scatter (a fast brake 1.5 mm
    /// short of its mean, next to one slow one) and is solved again with `γ_b` = 0.
    fn solve(self) -> Option<Self> {
        let free = self.solve_with(false)?;
        if free.ramp_delay_s_per_mps2 >= 0.0 {
            return Some(free);
        }
        self.solve_with(true)
    }

    /// [`Self::solve`] with `γ_b` free or held at 0 (`pin_ramp`).
    fn solve_with(mut self, pin_ramp: bool) -> Option<Self> {
        let t = self.table_coast;
        // The table is a coast at one ramp: taken as ramp-independent, it is placed at
        // the measurements' mean ramp (v²-weighted), so that it never decides γ_b (a
        // wrong table would otherwise read as a steep ramp dependence).
        let mean_a = if self.normal[0][0] > 0.0 {
            self.normal[0][1] / self.normal[0][0]
        } else {
            t.a_mps2
        };
        let phi_t = regressors(t.v_mps, mean_a);
        let prior = [self.prior_delay_s, 0.0, 0.0];
        let lambda = [
            PRIOR_DELAY_SIGMA_S,
            PRIOR_RAMP_DELAY_SIGMA,
            PRIOR_SLIDE_SIGMA_M,
        ]
        .map(|s| 1.0 / (s * s));
        let mut m = self.normal;
        let mut r = self.rhs;
        for i in 0..3 {
            m[i][i] += lambda[i];
            r[i] += lambda[i] * prior[i];
        }
        let pin = |m: &mut [[f64; 3]; 3], r: &mut [f64; 3]| {
            if pin_ramp {
                m[1] = [0.0, 1.0, 0.0];
                m[0][1] = 0.0;
                m[2][1] = 0.0;
                r[1] = 0.0;
            }
        };
        pin(&mut m, &mut r);
        // The table's weight falls with its disagreement `e` with what the
        // measurements say there (σ² = TABLE_SIGMA² + e²): a right table steadies
        // noisy measurements, one that is centimetres off (the paper's table on
        // another crane) no longer pulls the first lessons a few mm towards it.
        let e = solve_spd(&m, &r).map_or(0.0, |th| {
            t.coast_m - (0..3).map(|i| th[i] * phi_t[i]).sum::<f64>()
        });
        let wt = 1.0 / (TABLE_SIGMA_M * TABLE_SIGMA_M + e * e);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += wt * phi_t[i] * phi_t[j];
            }
            r[i] += wt * phi_t[i] * t.coast_m;
        }
        pin(&mut m, &mut r);
        let [tau, gamma, slide] = solve_spd(&m, &r)?;
        self.delay_s = tau;
        self.ramp_delay_s_per_mps2 = gamma;
        self.slide_m = slide;
        Some(self)
    }

    /// Every number finite, the sums a possible normal matrix, and the fitted
    /// parameters inside their ranges.
    pub fn plausible(&self) -> bool {
        let t = self.table_coast;
        let finite = self.normal.iter().flatten().all(|s| s.is_finite())
            && self.rhs.iter().all(|s| s.is_finite())
            && [t.v_mps, t.a_mps2, t.coast_m].iter().all(|x| x.is_finite())
            && [
                self.delay_s,
                self.ramp_delay_s_per_mps2,
                self.slide_m,
                self.prior_delay_s,
            ]
            .iter()
            .all(|x| x.is_finite());
        let in_range = |x: f64, (lo, hi): (f64, f64)| (lo..=hi).contains(&x);
        finite
            && (0..3).all(|i| self.normal[i][i] >= 0.0)
            && (0..3).all(|i| (0..3).all(|j| self.normal[i][j] == self.normal[j][i]))
            && in_range(self.delay_s, DELAY_RANGE_S)
            && in_range(self.ramp_delay_s_per_mps2, RAMP_DELAY_RANGE)
            && in_range(self.slide_m, SLIDE_RANGE_M)
            && in_range(self.prior_delay_s, DELAY_RANGE_S)
    }

    /// The fit re-solved from its own sums matches its stored parameters (a restored
    /// state whose numbers were edited or corrupted does not). A state saved before
    /// `γ_b ≥ 0` was enforced (its parameters follow the free solve) is consistent
    /// too: [`Self::resolved`] brings it under today's rule.
    pub fn consistent(&self) -> bool {
        let close = |a: f64, b: f64, abs: f64| (a - b).abs() <= abs + 1e-6 * b.abs();
        let matches = |s: Self| {
            close(s.delay_s, self.delay_s, 1e-6)
                && close(s.ramp_delay_s_per_mps2, self.ramp_delay_s_per_mps2, 1e-6)
                && close(s.slide_m, self.slide_m, 1e-7)
        };
        self.measurements > 0
            && self.plausible()
            && (self.solve().is_some_and(matches) || self.solve_with(false).is_some_and(matches))
    }

    /// The parameters today's solve gives from the stored sums (the same fit for a
    /// state saved by this build; `γ_b` held at 0 for an older one that read it
    /// negative). `None` when they are not plausible.
    pub fn resolved(self) -> Option<Self> {
        self.solve().filter(Self::plausible)
    }
}

#[cfg(test)]
#[path = "braking_tests.rs"]
mod tests;
