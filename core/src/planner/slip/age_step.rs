//! A ramp fit that allows one step in the laser value's age.
//!
//! The controller stamps a laser value with the cycle it reads it in, so the value's
//! age is the time from the PLC's scan to the controller's next cycle, which depends
//! on the two clocks' phase. When the PLC's cycle stalls (a PLC, or crane-sim under
//! load, running late) or drifts across a controller cycle, it resumes at a new phase
//! and the age steps by up to one cycle for the rest of the ramp: past the step the
//! laser follows the same parabola shifted in time, `x(t − δ) ≈ x(t) − x'(t)·δ`. One
//! parabola fitted across the step is pulled out of shape, and its vertex (the delay),
//! extrapolated 1–3 s back from the window, moves by 3 to 17 times δ: a 10 ms step
//! read the first move's delay 20–60 ms off.
//!
//! So the fit also tries, at each of [`CHECKPOINTS`] instants `t_s` across the
//! window, the parabola plus that step: `x = c0 + c1·u + c2·u² + γ·H(t − t_s)·(u − u_v)`
//! with `u_v` the vertex (`u − u_v` is the speed's shape; taken from the plain
//! parabola, then refined [`STEP_REFINEMENTS`] times from the stepped fit's own).
//! Linear in its 4 parameters, it is solved from the running sums snapshotted at the
//! checkpoints (no sample is stored), and every sample still informs the curvature
//! and the speed line. The best `t_s` is taken when it explains [`STEP_F`] times the
//! residual variance more than the plain parabola and leaves at most
//! 1/[`STEP_RSS_RATIO`] of its residual; then `δ = −γ/(2·c2)` and the delay is the
//! vertex at the samples' mean age.
//!
//! **One step only.** When a second step, fitted with the first in place, would also
//! pass [`STEP_F`] (and is not at the next checkpoint: one step between two
//! checkpoints shows as two there), the age did not step once but moved several times (repeated
//! stalls, or a clock whose phase wanders): then the plain parabola is used. Fits
//! with 2–4 steps were tried and dropped: on six stalls in stage 1 they left 14 of 30
//! first moves over 0.3° where one parabola leaves 8, and a wandering phase 13 where
//! it leaves 4 (steps near the window's ends trade off against the curvature).
//!
//! Measured (`sim/tests/plc_stall.rs`, 30 first moves each, moves over 0.3°, one
//! parabola → this fit): one stall of 14–61 ms in stage 1, the controller on a fixed
//! grid as the daemon is: 5 → 1; six stalls: 8 → 9; with controller cycles whose jitter
//! accumulates (the runner's model): 4 → 4 and 5 → 5. The stage-3 fits, with no stall,
//! show F ≤ 12: noise does not make a step up.
//!
//! Cost: about 1 500 solves of a 5×5 system (≈ 0.5 ms, release build, 2 shared
//! cores at load 3), once at the end of each ramp (twice per move), in the control
//! cycle; nothing is allocated.

use super::{Fit, Parabola};

/// Step instants tried across the fitted window.
pub(super) const CHECKPOINTS: usize = 64;
/// Steps fitted: one to use, a second to tell one step from several.
const MAX_STEPS: usize = 2;
/// Parameters of the largest model: the parabola and its steps.
const DIM: usize = 3 + MAX_STEPS;
/// Least share of the fitted samples after a step, and before the first one.
const MIN_SIDE_SHARE: f64 = 0.03;
/// A step counts when it lowers the residual sum of squares by more than this many
/// residual variances (1 more parameter, the best of up to 63 instants: pure noise
/// reaches ≈ 12).
const STEP_F: f64 = 20.0;
/// Least residual variance the [`STEP_F`] test assumes, m² (0.1 mm: a laser's
/// resolution; on noise-free numbers any split would otherwise count).
const MIN_VARIANCE_M2: f64 = 1e-8;
/// ... and the step is used only when it leaves at most 1/this of the plain
/// parabola's residual sum of squares: it explains most of the misfit.
const STEP_RSS_RATIO: f64 = 2.0;
/// Times the steps' shape is refined from the stepped fit's vertex.
const STEP_REFINEMENTS: usize = 3;

/// The fit's running sums as they stood at each checkpoint.
#[derive(Debug, Clone, Copy)]
pub(super) struct Checkpoints {
    at: [Fit; CHECKPOINTS],
    len: usize,
    next_s: f64,
    step_s: f64,
}

impl Default for Checkpoints {
    fn default() -> Self {
        Self {
            at: [Fit::default(); CHECKPOINTS],
            len: 0,
            next_s: f64::INFINITY,
            step_s: 0.0,
        }
    }
}

/// The parabola with steps after the checkpoints `steps[..count]`, solved.
#[derive(Clone, Copy)]
struct Stepped {
    steps: [usize; MAX_STEPS],
    count: usize,
    rss: f64,
    theta: [f64; DIM],
    inv: [[f64; DIM]; DIM],
}

impl Checkpoints {
    /// Checkpoints spread evenly over the window `from_s..to_s`.
    pub(super) fn over(from_s: f64, to_s: f64) -> Self {
        let step_s = (to_s - from_s) / CHECKPOINTS as f64;
        Self {
            next_s: from_s + step_s,
            step_s,
            ..Self::default()
        }
    }

    /// Call before `fit` takes the sample at `now_s`: snapshots the sums when a
    /// checkpoint has passed.
    pub(super) fn before_add(&mut self, fit: &Fit, now_s: f64) {
        if now_s < self.next_s || self.len >= CHECKPOINTS || self.step_s <= 0.0 {
            return;
        }
        if fit.n > 0.0 {
            self.at[self.len] = *fit;
            self.len += 1;
        }
        // Past every checkpoint `now_s` has reached (at most the window's 64 in a
        // window's samples). Bounded: a step too small to move `next_s` on (a
        // window of a few ulps) ends the snapshots instead of spinning in the cycle.
        for _ in 0..2 * CHECKPOINTS + 2 {
            if self.next_s > now_s {
                return;
            }
            self.next_s += self.step_s;
        }
        self.step_s = 0.0;
    }

    /// The vertex of the laser's parabola over `total` (all samples), in the fit's
    /// time, and its standard error, s; with one age step in the samples, the vertex
    /// at the samples' mean age (see the module docs).
    pub(super) fn vertex_s(&self, total: &Fit) -> Option<(f64, f64)> {
        let single = total.parabola()?;
        let [_, c1, c2] = single.c;
        if c2 == 0.0 {
            return None;
        }
        let n = total.n;
        let rss_single = single.sigma_m * single.sigma_m * (n - 3.0);
        let plain = || vertex(&single);
        if std::env::var_os("NO_AGE_STEP").is_some() {
            return plain();
        }
        // The steps' shape needs the vertex, which the steps bias: refine it from
        // the stepped fit's (the age before the first step) a few times.
        let mut u_v = -c1 / (2.0 * c2);
        let mut best = None;
        for _ in 0..STEP_REFINEMENTS {
            best = self.greedy_steps(total, u_v, rss_single);
            match &best {
                Some(s) if s.theta[2] != 0.0 => u_v = -s.theta[1] / (2.0 * s.theta[2]),
                _ => break,
            }
        }
        let Some(s) = best else {
            return plain();
        };
        // Several steps: the plain parabola (see the module docs). Two at adjacent
        // checkpoints are one step between them.
        let apart = s.count > 1 && s.steps[0].abs_diff(s.steps[1]) > 1;
        let explains = rss_single > STEP_RSS_RATIO * s.rss;
        if apart || !explains {
            return plain();
        }
        let dim = 3 + s.count;
        let var = s.rss.max(0.0) / (n - dim as f64);
        let (b, a) = (s.theta[1], s.theta[2]);
        if a == 0.0 {
            return None;
        }
        // u = −(b + Σ γ_j·f_j)/(2a), f_j the share of samples after step j: the
        // vertex at the mean age. Its gradient for the standard error.
        let mut grad = [0.0; DIM];
        let mut num = b;
        for j in 0..s.count {
            let f = (n - self.at[s.steps[j]].n) / n;
            num += s.theta[3 + j] * f;
            grad[3 + j] = -f / (2.0 * a);
        }
        let u = -num / (2.0 * a);
        grad[1] = -1.0 / (2.0 * a);
        grad[2] = num / (2.0 * a * a);
        let mut v = 0.0;
        for i in 0..dim {
            for j in 0..dim {
                v += grad[i] * grad[j] * s.inv[i][j] * var;
            }
        }
        let t_ref = total.t_ref?;
        (v.is_finite() && v >= 0.0).then(|| (t_ref + u, v.sqrt()))
    }

    /// Steps added one at a time (up to [`MAX_STEPS`]), each at the checkpoint that
    /// lowers the residual most, while that passes [`STEP_F`], then each moved to
    /// where it fits best with the others in place; `None` when not even one passes.
    fn greedy_steps(&self, total: &Fit, u_v: f64, rss_single: f64) -> Option<Stepped> {
        let n = total.n;
        let mut best: Option<Stepped> = None;
        for count in 1..=MAX_STEPS {
            let rss_before = best.map_or(rss_single, |b| b.rss);
            let chosen = best.map_or([0; MAX_STEPS], |b| b.steps);
            let candidate = (0..self.len)
                .filter(|&c| {
                    let after = n - self.at[c].n;
                    after >= MIN_SIDE_SHARE * n
                        && self.at[c].n >= MIN_SIDE_SHARE * n
                        && !chosen[..count - 1].contains(&c)
                })
                .filter_map(|c| {
                    let mut steps = chosen;
                    steps[count - 1] = c;
                    self.stepped(total, u_v, steps, count)
                })
                .min_by(|x, y| x.rss.total_cmp(&y.rss))?;
            let var = (candidate.rss.max(0.0) / (n - (3 + count) as f64)).max(MIN_VARIANCE_M2);
            let counts = rss_before - candidate.rss > STEP_F * var;
            if !counts {
                break;
            }
            best = Some(candidate);
        }
        // Steps placed while others were not yet modelled can sit a checkpoint off:
        // move each to where it fits best with the others in place.
        let mut best = best?;
        for _ in 0..STEP_REFINEMENTS {
            for j in 0..best.count {
                let current = best;
                for c in 0..self.len {
                    let after = n - self.at[c].n;
                    if after < MIN_SIDE_SHARE * n
                        || self.at[c].n < MIN_SIDE_SHARE * n
                        || current.steps[..current.count].contains(&c)
                    {
                        continue;
                    }
                    let mut steps = current.steps;
                    steps[j] = c;
                    if let Some(s) = self.stepped(total, u_v, steps, current.count) {
                        if s.rss < best.rss {
                            best = s;
                        }
                    }
                }
            }
        }
        Some(best)
    }

    /// The parabola plus `γ_j·(u − u_v)` on the samples after each checkpoint in
    /// `steps[..count]` (`total`: all sums).
    fn stepped(
        &self,
        total: &Fit,
        u_v: f64,
        steps: [usize; MAX_STEPS],
        count: usize,
    ) -> Option<Stepped> {
        let dim = 3 + count;
        let t = total.st;
        let mut m = [[0.0; DIM]; DIM];
        let mut rhs = [0.0; DIM];
        for i in 0..3 {
            m[i][..3].copy_from_slice(&t[i..3 + i]);
            rhs[i] = total.sx[i];
        }
        // Sums over the samples after checkpoint c, with h = u − u_v.
        let after = |c: usize| -> ([f64; 3], f64, f64) {
            let a = &self.at[c];
            let s: [f64; 5] = std::array::from_fn(|k| t[k] - a.st[k]);
            let sx: [f64; 2] = std::array::from_fn(|k| total.sx[k] - a.sx[k]);
            let h: [f64; 3] = std::array::from_fn(|k| s[k + 1] - u_v * s[k]);
            let hh = s[2] - 2.0 * u_v * s[1] + u_v * u_v * s[0];
            (h, hh, sx[1] - u_v * sx[0])
        };
        for j in 0..count {
            let (h, _, hx) = after(steps[j]);
            for (i, hi) in h.iter().enumerate() {
                m[i][3 + j] = *hi;
                m[3 + j][i] = *hi;
            }
            rhs[3 + j] = hx;
            for k in 0..count {
                // Both steps apply after the later of the two checkpoints.
                let (_, hh, _) = after(steps[j].max(steps[k]));
                m[3 + j][3 + k] = hh;
            }
        }
        let inv = invert(m, dim)?;
        let mut theta = [0.0; DIM];
        for i in 0..dim {
            theta[i] = (0..dim).map(|j| inv[i][j] * rhs[j]).sum();
        }
        let explained: f64 = (0..dim).map(|i| theta[i] * rhs[i]).sum();
        let rss = total.sxx - explained;
        rss.is_finite().then_some(Stepped {
            steps,
            count,
            rss,
            theta,
            inv,
        })
    }
}

/// The plain parabola's vertex and its standard error, in the fit's time, s.
fn vertex(p: &Parabola) -> Option<(f64, f64)> {
    let [_, b, a] = p.c;
    if a == 0.0 {
        return None;
    }
    let u_v = -b / (2.0 * a);
    // Gradient of u_v with respect to (c1, c2), then its standard error.
    let (g1, g2) = (-1.0 / (2.0 * a), b / (2.0 * a * a));
    let var = g1 * g1 * p.cov[1][1] + g2 * g2 * p.cov[2][2] + 2.0 * g1 * g2 * p.cov[1][2];
    let t = p.t_ref + u_v;
    (var.is_finite() && var >= 0.0 && t.is_finite()).then(|| (t, var.sqrt()))
}

/// Gauss–Jordan inverse of the top-left `dim`×`dim` block, with partial pivoting;
/// `None` when (nearly) singular.
fn invert(mut m: [[f64; DIM]; DIM], dim: usize) -> Option<[[f64; DIM]; DIM]> {
    let mut inv = [[0.0; DIM]; DIM];
    for (i, row) in inv.iter_mut().enumerate().take(dim) {
        row[i] = 1.0;
    }
    let scale = m[..dim]
        .iter()
        .flat_map(|r| r[..dim].iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    for col in 0..dim {
        let pivot = (col..dim).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        let p = m[pivot][col];
        if p.is_nan() || p.abs() <= 1e-12 * scale {
            return None;
        }
        m.swap(col, pivot);
        inv.swap(col, pivot);
        let p = m[col][col];
        for k in 0..dim {
            m[col][k] /= p;
            inv[col][k] /= p;
        }
        for r in 0..dim {
            if r != col {
                let f = m[r][col];
                for k in 0..dim {
                    m[r][k] -= f * m[col][k];
                    inv[r][k] -= f * inv[col][k];
                }
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A window too short for its checkpoints to be told apart (`next_s + step_s ==
    /// next_s`) ends the snapshots; it must not spin in the control cycle.
    #[test]
    fn a_window_of_a_few_ulps_does_not_spin() {
        let mut c = Checkpoints::over(100.0, 100.0 + 1e-13);
        let mut fit = Fit::default();
        fit.add(100.0, 0.0);
        c.before_add(&fit, 100.0 + 1e-13);
        c.before_add(&fit, 100.0 + 1e-13);
        assert!(c.len <= 1);
        // A normal window still takes a snapshot per checkpoint passed.
        let mut c = Checkpoints::over(0.0, 0.64);
        for i in 0..=64 {
            let t = 0.01 * f64::from(i) + 0.005;
            c.before_add(&fit, t);
        }
        assert_eq!(c.len, CHECKPOINTS);
    }
}
