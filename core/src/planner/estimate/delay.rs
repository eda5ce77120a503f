//! How delay fits become the delay in use: each fit is a measurement with its own
//! variance, the fits of all moves are summarised by inverse-variance weights, and the
//! summary is weighed against the configured `dead_time_s`, which is either right
//! (to within a commissioning's accuracy) or wrong by an unlisted lag.
//!
//! **Why not the latest fit, or a plain mean of fits.** At rope 1 m (a0 = v_max/t1 at
//! the drive's ramp limit) a move's residual sway changes by about 0.03° per ms of
//! delay error, and the fits scatter there by more than their own standard errors
//! say: over 27 cranes of the envelope (`sim/tests/closed_loop.rs`, 8 m moves, the
//! sway-optimal delay found by a 2 ms sweep) stage 3's fit read +2.8 ± 3.0 ms from the
//! optimum at 1 m (+1.0 ± 2.6 at 2 m, +0.8 ± 2.4 at 4 m) with standard errors of
//! 1.2–2.7 ms, and the same crane read the same bias move after move. Stage 1's fit
//! read +16 ± 16 ms (up to +45) at 1 m, where the ramp generator at its limit never
//! makes up the speed lost in the low-speed chatter band, and +0.2–0.8 ± 2–3 ms at
//! 2–4 m. A right config taught by such fits was made worse: 3 of the envelope's
//! moves at 1 m, 0.34–0.41° against 0.11–0.32° with learning off.
//!
//! **A fit's variance** ([`fit_variance_s2`]) is its standard error squared (from its
//! residual and span: [`super::ramp::DelayFit::se_s`]), for stage 1 plus a
//! term for a ramp at the drive's limit. That limit is not configured, but it shows:
//! the drive then accelerates at its own rate, not k·a, so the ramp's curvature
//! reads a ratio above the slope-measured one (+0.2–2.3 % on the biased fits at 1 m,
//! within ±0.1 % on the right ones). Each 0.1 % of excess beyond
//! [`CURVATURE_TOLERANCE`] adds [`CURVATURE_EXCESS_S`]·0.001 s of standard error; with
//! no slope-measured ratio yet (a first move's 1→2 transition) stage 1 carries
//! [`STAGE1_UNCHECKED_SD_S`].
//!
//! **The fits' summary** ([`DelayFits`]) is a mean with a variance, updated by each fit
//! with inverse-variance weights (a Kalman filter on a constant: the drive may drift
//! by [`DRIFT_PER_MOVE_SD_S`] between moves, so old lessons lose weight), and a fit
//! whose disagreement exceeds [`OUTLIER_SIGMAS`] of its expected spread is taken at
//! that spread only (Huber): one outlying fit moves the summary by at most
//! `K·OUTLIER_SIGMAS·√S` (K its gain, S the expected spread's variance), for fits of
//! 2 ms standard error after five agreeing moves ≈ 2.5 ms (a gain of 0.39), whatever
//! its error.
//!
//! **The delay in use** ([`delay_in_use_s`]): the posterior mean of a two-component
//! prior on the configured value `c` (right: N(c, [`CONFIG_RIGHT_SD_S`]²), or wrong by
//! an unlisted lag, and then anywhere in the plausible range [`delay_bounds_s`]; even
//! odds) given the summary as one measurement of variance `P +` [`FIT_BIAS_SD_S`]²
//! (the shared bias does not average away over moves). A summary within about two of its spreads of the config keeps
//! it (mostly); one well beyond wins: with a 2 ms summary the config keeps ≥ 60 % of
//! its weight up to 6 ms of disagreement, and a 20 ms disagreement moves the delay
//! more than 19 ms. The posterior moves smoothly between the two, so a summary never
//! flips the delay in use by a threshold.

use super::ramp::DelayFit;

/// Standard deviation of a right configured delay (commissioned from a step
/// response), s.
pub const CONFIG_RIGHT_SD_S: f64 = 0.003;
/// A wrong configured delay (an unlisted motor lag, a guessed value) says nothing:
/// the delay is then anywhere in [`delay_bounds_s`] (at least this wide), s.
pub const CONFIG_WRONG_MIN_RANGE_S: f64 = 0.1;
/// Prior odds that the configured delay is right.
pub const CONFIG_RIGHT_PRIOR: f64 = 0.5;
/// Model error the fits on one crane share (it does not average away over moves), s:
/// the rms of stage 3's fit against the sway-optimal delay, 4.1 ms at rope 1 m.
pub const FIT_BIAS_SD_S: f64 = 0.004;
/// Curvature excess (ramp ratio over the slope ratio, relative) tolerated before a
/// stage-1 fit is suspected of a ramp at the drive's limit.
pub const CURVATURE_TOLERANCE: f64 = 0.0015;
/// Stage-1 standard error added per unit of curvature excess beyond the tolerance, s
/// (0.1 % → 10 ms; the biased fits read 16–45 ms long at 0.2–2.3 %).
pub const CURVATURE_EXCESS_S: f64 = 10.0;
/// Stage-1 standard error added while no slope-measured ratio can check its
/// curvature, s (its rms error at rope 1 m is 22 ms, at 2–4 m 2–3 ms).
pub const STAGE1_UNCHECKED_SD_S: f64 = 0.010;
/// How much the drive's delay may drift between two moves, s.
pub const DRIFT_PER_MOVE_SD_S: f64 = 0.001;
/// Least standard error of one fit, s (the 10 ms cycle's time resolution; a
/// noise-free fit would otherwise claim certainty).
pub const MIN_FIT_SE_S: f64 = 0.0005;
/// Disagreements beyond this many expected spreads count only this much.
pub const OUTLIER_SIGMAS: f64 = 2.5;
/// Variance a restored summary carries per move it was learned from (its fits'
/// variances are not persisted: a typical 2 ms fit, two fits per move), s².
const RESTORED_FIT_VAR_S2: f64 = 0.002 * 0.002 / 2.0;
/// At most this many moves' weight is credited to a restored summary.
const RESTORED_MOVES_MAX: u16 = 5;

/// The accepted range of a learned delay for a configured `dead_time_s`, s: where a
/// wrong config's delay may lie (the "wrong" component of the prior, module docs).
pub fn delay_bounds_s(config_delay_s: f64) -> (f64, f64) {
    let c = config_delay_s.max(0.0);
    ((0.5 * c - 0.05).max(0.0), 2.0 * c + 0.25)
}

/// Which ramp a fit came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ramp {
    /// Stage 1, up from rest (may meet the drive's ramp limit).
    Stage1,
    /// Stage 3, cruise down to the creep.
    Stage3,
}

/// The variance of one delay fit as a measurement of the delay the 2→3 switch needs,
/// s²; `slope_ratio` is a speed ratio measured from a speed slope (this move's or an
/// earlier one's), `None` when there is none yet.
pub fn fit_variance_s2(fit: &DelayFit, ramp: Ramp, slope_ratio: Option<f64>) -> f64 {
    let se = fit.se_s.max(MIN_FIT_SE_S);
    let se2 = se * se;
    if ramp == Ramp::Stage3 {
        return se2;
    }
    let extra_s = match slope_ratio {
        Some(k) if k > 0.0 => {
            let excess = (fit.ramp_ratio / k - 1.0 - CURVATURE_TOLERANCE).max(0.0);
            CURVATURE_EXCESS_S * excess
        }
        _ => STAGE1_UNCHECKED_SD_S,
    };
    se2 + extra_s * extra_s
}

/// The summary of every delay fit learned from: a mean and its variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayFits {
    pub mean_s: f64,
    pub var_s2: f64,
}

impl DelayFits {
    /// A summary restored from a persisted delay learned over `moves` moves.
    pub fn restored(mean_s: f64, moves: u16) -> Self {
        let n = moves.clamp(1, RESTORED_MOVES_MAX);
        Self {
            mean_s,
            var_s2: RESTORED_FIT_VAR_S2 / f64::from(n),
        }
    }

    /// The summary one move later (before its fits are folded in): the drive may have
    /// drifted.
    pub fn next_move(self) -> Self {
        Self {
            var_s2: self.var_s2 + DRIFT_PER_MOVE_SD_S * DRIFT_PER_MOVE_SD_S,
            ..self
        }
    }

    /// Fold in one fit `delay_s` of variance `var_s2` (inverse-variance weights; a
    /// disagreement beyond [`OUTLIER_SIGMAS`] of the expected spread counts as that).
    pub fn with_fit(self, delay_s: f64, var_s2: f64) -> Self {
        let s = self.var_s2 + var_s2;
        let k = self.var_s2 / s;
        let bound = OUTLIER_SIGMAS * s.sqrt();
        let innovation = (delay_s - self.mean_s).clamp(-bound, bound);
        Self {
            mean_s: self.mean_s + k * innovation,
            var_s2: (1.0 - k) * self.var_s2,
        }
    }

    /// `summary` after one more move (its drift) with that move's fits folded in,
    /// each `(delay_s, var_s2)`; `None` when the move brought none (the summary is
    /// then left as it was).
    pub fn after_move(summary: Option<Self>, fits: &[Option<(f64, f64)>]) -> Option<Self> {
        let mut next = summary.map(Self::next_move);
        let mut taught = false;
        for &(delay_s, var_s2) in fits.iter().flatten() {
            next = Some(Self::fold(next, delay_s, var_s2));
            taught = true;
        }
        next.filter(|_| taught)
    }

    /// A summary of one fit, or `summary` with it folded in.
    pub fn fold(summary: Option<Self>, delay_s: f64, var_s2: f64) -> Self {
        match summary {
            Some(s) => s.with_fit(delay_s, var_s2),
            None => Self {
                mean_s: delay_s,
                var_s2,
            },
        }
    }
}

/// The delay to use given the configured `config_s` and the fits' summary: the
/// posterior mean under the two-component prior on the config (module docs), s.
pub fn delay_in_use_s(config_s: f64, fits: DelayFits) -> f64 {
    let v = fits.var_s2.max(0.0) + FIT_BIAS_SD_S * FIT_BIAS_SD_S;
    let d = fits.mean_s - config_s;
    // "Right": N(c, σ_r²), so the disagreement is N(0, σ_r² + v) and the posterior
    // mean shrinks it towards the config.
    let spread = CONFIG_RIGHT_SD_S * CONFIG_RIGHT_SD_S + v;
    let log_right = -0.5 * d * d / spread - 0.5 * (std::f64::consts::TAU * spread).ln();
    let mean_right = config_s + d * (CONFIG_RIGHT_SD_S * CONFIG_RIGHT_SD_S) / spread;
    // "Wrong": anywhere in the plausible range (uniform), so the summary itself.
    let (lo, hi) = delay_bounds_s(config_s);
    let log_wrong = -(hi - lo).max(CONFIG_WRONG_MIN_RANGE_S).ln();
    // Weight of "right" from the log-likelihoods (no overflow for any d).
    let odds = CONFIG_RIGHT_PRIOR.ln() - (1.0 - CONFIG_RIGHT_PRIOR).ln() + log_right - log_wrong;
    let w_right = 1.0 / (1.0 + (-odds).exp());
    let used = w_right * mean_right + (1.0 - w_right) * fits.mean_s;
    if used.is_finite() {
        used
    } else {
        config_s
    }
}

#[cfg(test)]
#[path = "delay_tests.rs"]
mod tests;
