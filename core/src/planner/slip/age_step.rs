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
//! with `u_v` the vertex (`u − u_v` is the speed's shape; taken from the plain parabola,
//! then refined [`STEP_REFINEMENTS`] times from the stepped fit's own). Linear in its 4 parameters, it is solved
//! from the running sums snapshotted at the checkpoints (no sample is stored), and
//! every sample still informs the curvature and the speed line. The best `t_s` is
//! taken when it explains [`STEP_F`] times the residual variance more than the plain
//! parabola and leaves at most 1/[`STEP_RSS_RATIO`] of its residual; then `δ = −γ/(2·c2)` and the delay is the vertex of the age in effect at
//! the window's end (the one the laser switches see from now on), or that before
//! the step when less than [`LATER_SIDE_SHARE`] of the samples follow it.
//!
//! Measured (`sim/tests/plc_stall.rs`: 30 first moves, stalls of 14–61 ms in stage 1,
//! the controller on a fixed cycle grid as the daemon is): moves over 0.3° 5 → 1,
//! stage 1 against stage 3 44 → 28 ms apart at worst. With controller cycles whose
//! jitter accumulates (the age wanders instead of stepping) no step passes the test
//! and the figures are today's; accepting steps at 1.6× lowered the fixed-grid misses
//! to 0 but raised these from 4 to 6 of 30. The stage-3 fits, with no stall, show
//! F ≤ 12: noise does not make a step up.

use super::{Fit, Parabola};

/// Step instants tried across the fitted window.
pub(super) const CHECKPOINTS: usize = 64;
/// Least share of the fitted samples on either side of a step.
const MIN_SIDE_SHARE: f64 = 0.03;
/// A step is taken when it lowers the residual sum of squares by more than this many
/// residual variances (1 more parameter, the best of up to 63 instants: pure noise
/// reaches ≈ 12).
const STEP_F: f64 = 20.0;
/// ... and when it leaves at most 1/this of the plain parabola's residual sum of
/// squares: a clean step explains most of the misfit; an age that wanders (clock
/// jitter accumulating) is not one step, and one parabola averages it best.
const STEP_RSS_RATIO: f64 = 2.0;
/// Times the step's shape is refined from the stepped fit's vertex.
const STEP_REFINEMENTS: usize = 3;
/// The age after the step gives the delay when that many of the samples follow it.
const LATER_SIDE_SHARE: f64 = 1.0 / 3.0;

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

/// The parabola with a step, solved.
struct Stepped {
    rss: f64,
    theta: [f64; 4],
    inv: [[f64; 4]; 4],
    n_after: f64,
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
        while self.next_s <= now_s {
            self.next_s += self.step_s;
        }
    }

    /// The vertex of the laser's parabola over `total` (all samples), in the fit's
    /// time, and its standard error, s; with an age step in the samples, the vertex
    /// of the age to trust (see the module docs).
    pub(super) fn vertex_s(&self, total: &Fit) -> Option<(f64, f64)> {
        let single = total.parabola()?;
        let [_, c1, c2] = single.c;
        if c2 == 0.0 {
            return None;
        }
        let n = total.n;
        let rss_single = single.sigma_m * single.sigma_m * (n - 3.0);
        // The step's shape needs the vertex, which the step biases: refine it from
        // the stepped fit's (the age before the step) a few times.
        let mut u_v = -c1 / (2.0 * c2);
        let mut best = None;
        for _ in 0..STEP_REFINEMENTS {
            best = self.at[..self.len]
                .iter()
                .filter(|a| a.n >= MIN_SIDE_SHARE * n && n - a.n >= MIN_SIDE_SHARE * n)
                .filter_map(|a| stepped(a, total, u_v))
                .min_by(|x, y| x.rss.total_cmp(&y.rss));
            match &best {
                Some(s) if s.theta[2] != 0.0 => u_v = -s.theta[1] / (2.0 * s.theta[2]),
                _ => break,
            }
        }
        let plain = || vertex(&single);
        let Some(s) = best else {
            return plain();
        };
        let var = s.rss.max(0.0) / (n - 4.0);
        if !(rss_single - s.rss > STEP_F * var && rss_single > STEP_RSS_RATIO * s.rss) {
            return plain();
        }
        let [_, b, a, g] = s.theta;
        if a == 0.0 {
            return None;
        }
        let later = s.n_after >= LATER_SIDE_SHARE * n;
        // u = −b/(2a) (+ δ = −g/(2a) for the later age), and its gradient.
        let k = if later { 1.0 } else { 0.0 };
        let u = -(b + k * g) / (2.0 * a);
        let grad = [
            0.0,
            -1.0 / (2.0 * a),
            (b + k * g) / (2.0 * a * a),
            -k / (2.0 * a),
        ];
        let mut v = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                v += grad[i] * grad[j] * s.inv[i][j] * var;
            }
        }
        let t_ref = total.t_ref?;
        (v.is_finite() && v >= 0.0).then(|| (t_ref + u, v.sqrt()))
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

/// The parabola plus a step `γ·(u − u_v)` on the samples after `before` (the sums up
/// to the step; `total` all sums).
fn stepped(before: &Fit, total: &Fit, u_v: f64) -> Option<Stepped> {
    // Sums over the samples after the step.
    let s: [f64; 5] = std::array::from_fn(|k| total.st[k] - before.st[k]);
    let sx: [f64; 2] = std::array::from_fn(|k| total.sx[k] - before.sx[k]);
    // Σ h·u^k with h = u − u_v, k = 0..2; Σ h²; Σ h·x.
    let h: [f64; 3] = std::array::from_fn(|k| s[k + 1] - u_v * s[k]);
    let hh = s[2] - 2.0 * u_v * s[1] + u_v * u_v * s[0];
    let hx = sx[1] - u_v * sx[0];
    let t = total.st;
    let m = [
        [t[0], t[1], t[2], h[0]],
        [t[1], t[2], t[3], h[1]],
        [t[2], t[3], t[4], h[2]],
        [h[0], h[1], h[2], hh],
    ];
    let rhs = [total.sx[0], total.sx[1], total.sx[2], hx];
    let inv = invert(m)?;
    let theta: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| inv[i][j] * rhs[j]).sum());
    let explained: f64 = theta.iter().zip(rhs).map(|(t, r)| t * r).sum();
    let rss = total.sxx - explained;
    rss.is_finite().then_some(Stepped {
        rss,
        theta,
        inv,
        n_after: s[0],
    })
}

/// Gauss–Jordan inverse with partial pivoting; `None` when (nearly) singular.
fn invert<const N: usize>(mut m: [[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut inv: [[f64; N]; N] =
        std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        let p = m[pivot][col];
        if p.is_nan() || p.abs() <= 1e-12 * scale {
            return None;
        }
        m.swap(col, pivot);
        inv.swap(col, pivot);
        let p = m[col][col];
        for k in 0..N {
            m[col][k] /= p;
            inv[col][k] /= p;
        }
        for r in 0..N {
            if r != col {
                let f = m[r][col];
                for k in 0..N {
                    m[r][k] -= f * m[col][k];
                    inv[r][k] -= f * inv[col][k];
                }
            }
        }
    }
    Some(inv)
}
