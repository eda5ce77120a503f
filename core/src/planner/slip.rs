//! Online estimate of the drive's speed ratio (measured / commanded speed).
//!
//! An asynchronous motor runs a few percent below its reference under load (slip).
//! The laser switches still land on the right position, but every travelled part
//! of the profile takes longer, so the creep stage runs past one sway period and
//! sway remains (≈0.3° per 1 % slip on the paper's move). The 2→3 switch therefore
//! scales the distances it reserves by this ratio, and so does the brake distance
//! where its ramp differs from the table's. It is fitted from the laser: the slope
//! of position during cruise (else during creep), or, when those are too short, the
//! curvature of position during the second part of stage 1 (all insensitive to the
//! drive's delay and lag). Samples below v_min are skipped: inside the chatter band
//! the drive does not hold a ratio. Without enough data the previous move's ratio
//! is used (1 on the first move).

use super::profile::Segment;
use super::Stage;

/// Cruise samples are used from this long after the cruise starts, s.
const CRUISE_SETTLE_S: f64 = 1.0;
/// Minimum cruise fitting span, s.
const CRUISE_MIN_SPAN_S: f64 = 0.5;
/// Stage-1 samples are used from this fraction of t1 on.
const ACCEL_FROM_FRACTION: f64 = 0.35;
/// Accepted ratio range; outside it the estimate is distrusted.
pub(crate) const RATIO_RANGE: (f64, f64) = (0.85, 1.15);

/// Least-squares sums of x against powers of (t − t_ref), with `t_ref` near the middle
/// of the fitted span (time-centred, for conditioning).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Fit {
    t_ref: Option<f64>,
    /// The first sample's x: subtracted from every x (conditioning far from the start).
    x_ref: Option<f64>,
    n: f64,
    st: [f64; 5],
    sx: [f64; 3],
    sxx: f64,
    t_min: f64,
    t_max: f64,
}

/// A solved parabola x = c0 + c1·u + c2·u², u = t − t_ref, with its covariance.
#[derive(Debug, Clone, Copy)]
struct Parabola {
    t_ref: f64,
    c: [f64; 3],
    /// σ̂²·(XᵀX)⁻¹.
    cov: [[f64; 3]; 3],
    /// Residual standard deviation, m.
    sigma_m: f64,
}

fn det3(a: [[f64; 3]; 3]) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

impl Fit {
    /// Start the sums at `t_ref` (the middle of the expected span); without it the
    /// first sample's time is used.
    pub(crate) fn centred(t_ref: f64) -> Self {
        Self {
            t_ref: Some(t_ref),
            ..Self::default()
        }
    }
    pub(crate) fn add(&mut self, t: f64, x: f64) {
        let t_ref = *self.t_ref.get_or_insert(t);
        let u = t - t_ref;
        let x = x - *self.x_ref.get_or_insert(x);
        if self.n == 0.0 {
            self.t_min = t;
        }
        self.t_max = t;
        self.n += 1.0;
        self.sxx += x * x;
        let mut p = 1.0;
        for k in 0..5 {
            self.st[k] += p;
            if k < 3 {
                self.sx[k] += p * x;
            }
            p *= u;
        }
    }
    fn span_s(&self) -> f64 {
        if self.n > 0.0 {
            self.t_max - self.t_min
        } else {
            0.0
        }
    }
    /// Samples added.
    pub(crate) fn samples(&self) -> f64 {
        self.n
    }
    /// The span of evenly spaced samples with the same spread in time, √12·σ_t, s:
    /// unlike [`Self::span_s`], a few stray samples at either end do not stretch it.
    pub(crate) fn spread_span_s(&self) -> f64 {
        let [n, s1, s2, ..] = self.st;
        let var = n * s2 - s1 * s1;
        if n > 0.0 && var > 0.0 {
            (12.0 * var).sqrt() / n
        } else {
            0.0
        }
    }
    /// Slope of the straight-line fit.
    pub(crate) fn slope(&self) -> Option<f64> {
        let [n, s1, s2, ..] = self.st;
        let det = n * s2 - s1 * s1;
        (det.abs() > 1e-12).then(|| (n * self.sx[1] - s1 * self.sx[0]) / det)
    }
    /// The least-squares parabola's second derivative `x''` (twice its curvature
    /// coefficient), with its standard error and the residual standard deviation:
    /// (m/s², m/s², m). `None` when the samples cannot determine a parabola.
    pub(crate) fn second_derivative(&self) -> Option<(f64, f64, f64)> {
        let p = self.parabola()?;
        Some((2.0 * p.c[2], 2.0 * p.cov[2][2].max(0.0).sqrt(), p.sigma_m))
    }
    /// The least-squares parabola (Cramer's rule and the adjugate), `None` when the
    /// samples cannot determine one.
    fn parabola(&self) -> Option<Parabola> {
        let s = self.st;
        let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
        let d = det3(m);
        if !(d.is_finite() && d.abs() > 1e-12) || self.n < 4.0 {
            return None;
        }
        let mut inv = [[0.0; 3]; 3];
        for (i, row) in inv.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                // Cofactor of m[j][i] (m is symmetric, so of m[i][j]).
                let (r0, r1) = match i {
                    0 => (1, 2),
                    1 => (0, 2),
                    _ => (0, 1),
                };
                let (c0, c1) = match j {
                    0 => (1, 2),
                    1 => (0, 2),
                    _ => (0, 1),
                };
                let minor = m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
                let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
                *v = sign * minor / d;
            }
        }
        let mut c = [0.0; 3];
        for (ci, row) in c.iter_mut().zip(inv) {
            *ci = row.iter().zip(self.sx).map(|(a, b)| a * b).sum();
        }
        let explained: f64 = c.iter().zip(self.sx).map(|(a, b)| a * b).sum();
        let rss = (self.sxx - explained).max(0.0);
        let var = rss / (self.n - 3.0);
        let cov = inv.map(|row| row.map(|v| v * var));
        Some(Parabola {
            t_ref: self.t_ref.unwrap_or(0.0),
            c,
            cov,
            sigma_m: var.sqrt(),
        })
    }
}

/// Laser readings more than this (plus [`OUTLIER_AGE_S`] of travel) away from the last
/// accepted reading moved on at the reference speed are outliers (not fitted), m.
const OUTLIER_GATE_M: f64 = 0.01;
/// Age jitter of a laser value tolerated by the outlier gate (a PLC link), s.
const OUTLIER_AGE_S: f64 = 0.03;
/// More consecutive outliers than this: the stage-1 fit is broken for this move.
const MAX_CONSECUTIVE_OUTLIERS: u32 = 3;
/// Largest residual standard deviation of a usable stage-1 fit, m. The laser's noise
/// is ~0.5 mm; a PLC link whose value age jitters by ±10 ms adds up to ±10 mm at 1 m/s.
const MAX_RESIDUAL_M: f64 = 0.01;
/// Largest standard error of a usable delay estimate, s (≈ 2 ms on a laser read
/// directly, ≈ 10 ms through a PLC link with ±10 ms age jitter).
const MAX_DELAY_SE_S: f64 = 0.02;
/// Least travel inside the fitted window, m.
const MIN_RAMP_TRAVEL_M: f64 = 0.05;

/// A ramp fit: position against time while the reference ramps at a known rate
/// (stage 1 up from 0, stage 3 down from the cruise speed), gated against outliers.
#[derive(Debug, Clone, Copy, Default)]
struct RampFit {
    fit: Fit,
    /// The ramp's signed acceleration, m/s².
    accel_mps2: f64,
    /// When the ramp's reference line passes speed 0 (`t0 − v0/a`), s: the delay is
    /// the fitted speed line's zero relative to it.
    t_zero_s: f64,
    /// The ramp's duration, s.
    len_s: f64,
    /// The last accepted (t, x).
    last: Option<(f64, f64)>,
    outliers: u32,
    consecutive_outliers: u32,
    broken: bool,
    x_min: f64,
    x_max: f64,
}

impl RampFit {
    /// Feed a sample of the ramp `seg` if it lies in the fitted window: from
    /// [`ACCEL_FROM_FRACTION`] of the ramp to its end, at a reference ≥ `v_min_mps`.
    fn observe(&mut self, seg: Segment, now_s: f64, v_min_mps: f64, x: f64) {
        let len = seg.t_end_s - seg.t0_s;
        if seg.accel_mps2 != 0.0
            && now_s >= seg.t0_s + ACCEL_FROM_FRACTION * len
            && now_s <= seg.t_end_s
            && seg.speed_at(now_s) >= v_min_mps
        {
            self.add(seg, now_s, x);
        }
    }

    fn add(&mut self, seg: Segment, now_s: f64, x: f64) {
        if self.broken {
            return;
        }
        if self.fit.n == 0.0 {
            let len = seg.t_end_s - seg.t0_s;
            let from = seg.t0_s + ACCEL_FROM_FRACTION * len;
            let mid = 0.5 * (from + seg.t_end_s);
            self.fit = Fit::centred(mid);
            self.accel_mps2 = seg.accel_mps2;
            self.t_zero_s = seg.t0_s - seg.v0_mps / seg.accel_mps2;
            self.len_s = len;
            self.x_min = x;
            self.x_max = x;
        }
        if let Some((tb, xb)) = self.last {
            // The same value again while moving is the same PLC sample seen twice
            // (its age jittered across a cycle): no new information.
            if x == xb {
                return;
            }
            // Predicted from the reference speed (the drive's delay and slip change
            // it by < 1 mm per cycle). A value whose age jitters by up to
            // OUTLIER_AGE_S is off by that much travel: tolerated, a glitch is not.
            let v = seg.speed_at(now_s);
            let predicted = xb + v * (now_s - tb);
            if (x - predicted).abs() > OUTLIER_GATE_M + v * OUTLIER_AGE_S {
                self.outliers += 1;
                self.consecutive_outliers += 1;
                if self.consecutive_outliers > MAX_CONSECUTIVE_OUTLIERS {
                    self.broken = true;
                }
                return;
            }
        }
        self.consecutive_outliers = 0;
        self.last = Some((now_s, x));
        self.x_min = self.x_min.min(x);
        self.x_max = self.x_max.max(x);
        self.fit.add(now_s, x);
    }

    /// Whether the window holds enough clean samples to fit.
    fn enough(&self) -> bool {
        self.accel_mps2 != 0.0
            && !self.broken
            && self.fit.n >= 20.0
            && f64::from(self.outliers) <= 0.1 * self.fit.n
            && self.fit.span_s() >= 0.5 * (1.0 - ACCEL_FROM_FRACTION) * self.len_s
            && self.x_max - self.x_min >= MIN_RAMP_TRAVEL_M
    }

    /// `p` when it is good enough to trust: a small residual and the ramp's sign of
    /// curvature.
    fn trusted(&self, p: Parabola) -> Option<Parabola> {
        (p.sigma_m <= MAX_RESIDUAL_M && p.c[2] * self.accel_mps2 > 0.0).then_some(p)
    }

    /// Measured / commanded speed from the curvature: x'' = k·a.
    fn ratio(&self) -> Option<f64> {
        let p = self.enough().then(|| self.fit.parabola()).flatten()?;
        self.trusted(p).map(|p| 2.0 * p.c[2] / self.accel_mps2)
    }

    /// Effective delay: the zero of the fitted speed line relative to the reference
    /// ramp's zero (for stage 1 the parabola's vertex relative to the ramp start), s;
    /// `None` when untrustworthy (the parabola's residual and curvature sign, the
    /// vertex's standard error). The samples are timed by their arrival
    /// ([`crate::planner::LaserSample`]), so a PLC whose cycle stalls or drifts
    /// against the controller's no longer steps their age inside the window (the
    /// one-age-step fit that once made up for it, `slip/age_step.rs`, was dropped
    /// with the stamps: see docs/PLC.md). (A check that the window's two halves
    /// agree was dropped too: the age steps made it refuse 3 of 10 first moves.)
    fn delay_s(&self) -> Option<f64> {
        self.delay_fit().map(|f| f.delay_s)
    }

    /// [`Self::delay_s`] with the fit's quality (see [`DelayFit`]).
    fn delay_fit(&self) -> Option<DelayFit> {
        let p = self.enough().then(|| self.fit.parabola()).flatten()?;
        let (vertex_s, se) = vertex(&self.trusted(p)?)?;
        let delay = vertex_s - self.t_zero_s;
        (delay.is_finite() && se <= MAX_DELAY_SE_S).then_some(DelayFit {
            delay_s: delay,
            se_s: se,
            residual_m: p.sigma_m,
            ramp_ratio: 2.0 * p.c[2] / self.accel_mps2,
            span_s: self.fit.spread_span_s(),
        })
    }
}

/// The parabola's vertex and its standard error, in the fit's time, s.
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

/// One ramp's trusted delay fit with its quality: what a lesson weighs it by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayFit {
    /// The effective delay (as [`SpeedRatio::stage1_delay_s`]), s.
    pub delay_s: f64,
    /// Its standard error from the fit's residual and span (the vertex's), s.
    pub se_s: f64,
    /// The parabola's residual standard deviation, m.
    pub residual_m: f64,
    /// Measured / commanded speed from the ramp's curvature, `2·c2/a`.
    pub ramp_ratio: f64,
    /// The fitted samples' spread in time ([`Fit::spread_span_s`]), s.
    pub span_s: f64,
}

/// The estimator; reset at every move start.
#[derive(Debug, Clone, Copy, Default)]
pub struct SpeedRatio {
    accel: RampFit,
    decel: RampFit,
    cruise: Fit,
    cruise_mps: f64,
    creep: Fit,
    creep_mps: f64,
    /// The last reading fed to the cruise or creep fit.
    last_plain_m: Option<f64>,
    prior: Option<f64>,
}

impl SpeedRatio {
    /// Start a new move: the fits restart, the last fitted ratio becomes the prior
    /// (slip is a property of the drive and load, so the previous move is the best
    /// guess until this one has data).
    pub fn reset(&mut self) {
        let prior = self.fitted().or(self.prior);
        *self = Self::default();
        self.prior = prior;
    }

    /// True when [`Self::ratio`] is a measured value (this move's fit or a prior),
    /// not the default 1.
    pub fn measured(&self) -> bool {
        self.fitted().or(self.prior).is_some()
    }

    /// Replace the prior (a restored or forgotten learned state); `None` = 1.
    pub fn set_prior(&mut self, prior: Option<f64>) {
        self.prior = prior.filter(|k| Self::plausible(*k));
    }

    /// True for a ratio inside the accepted range [`RATIO_RANGE`].
    pub fn plausible(k: f64) -> bool {
        k.is_finite() && (RATIO_RANGE.0..=RATIO_RANGE.1).contains(&k)
    }

    /// Feed one laser value: `travelled_m` along the move direction, stamped `now_s`
    /// (its first arrival, [`crate::planner::LaserSample`]; the fits' time axis, so the
    /// delays they read run from the reference to the value's arrival). Samples below
    /// `v_min_mps` (the chatter band) are not used.
    pub fn observe(
        &mut self,
        stage: Stage,
        now_s: f64,
        seg: Segment,
        v_min_mps: f64,
        travelled_m: f64,
    ) {
        if !travelled_m.is_finite() {
            return;
        }
        match stage {
            Stage::Accelerate if seg.accel_mps2 > 0.0 => {
                self.accel.observe(seg, now_s, v_min_mps, travelled_m);
            }
            Stage::Decelerate if seg.accel_mps2 < 0.0 => {
                self.decel.observe(seg, now_s, v_min_mps, travelled_m);
            }
            // A value read again is the same laser sample (a PLC link): it is taken
            // at its first appearance only, as in the ramp fits.
            Stage::Cruise | Stage::Creep if self.last_plain_m == Some(travelled_m) => {}
            Stage::Cruise if now_s >= seg.t0_s + CRUISE_SETTLE_S => {
                self.cruise.add(now_s, travelled_m);
                self.cruise_mps = seg.v0_mps;
                self.last_plain_m = Some(travelled_m);
            }
            Stage::Creep if now_s >= seg.t0_s + CRUISE_SETTLE_S => {
                self.creep.add(now_s, travelled_m);
                self.creep_mps = seg.v0_mps;
                self.last_plain_m = Some(travelled_m);
            }
            _ => {}
        }
    }

    /// This move's fitted ratio (cruise slope, else creep slope, else stage-1
    /// curvature), `None` without a usable fit.
    pub fn fitted(&self) -> Option<f64> {
        self.fitted_slope()
            .or_else(|| self.accel.ratio())
            .filter(|k| Self::plausible(*k))
    }

    /// This move's ratio from a speed slope (cruise, else creep), not from a ramp's
    /// curvature; `None` without one.
    fn fitted_slope(&self) -> Option<f64> {
        let slope = |fit: &Fit, v: f64| {
            (fit.span_s() >= CRUISE_MIN_SPAN_S && v > 0.0)
                .then(|| fit.slope().map(|s| s / v))
                .flatten()
        };
        let cruise = slope(&self.cruise, self.cruise_mps);
        cruise.or_else(|| slope(&self.creep, self.creep_mps))
    }

    /// A ratio measured without any ramp's curvature: this move's cruise or creep
    /// slope, else the prior (earlier moves'); what a ramp fit's curvature is checked
    /// against ([`DelayFit::ramp_ratio`]). `None` when there is none.
    pub fn slope_ratio(&self) -> Option<f64> {
        self.fitted_slope()
            .filter(|k| Self::plausible(*k))
            .or(self.prior)
    }

    /// The effective delay of this move's stage-1 ramp: the vertex of the laser's
    /// parabola `x = k·a/2·(t − t0 − D)² + K` relative to the ramp start `t0`, s (it
    /// holds the dead time, the lag's time constant, the reference hold and the
    /// laser's latency). `None` without a trustworthy fit (too few samples, too short
    /// a span or travel, outliers, residual or standard error too large).
    pub fn stage1_delay_s(&self) -> Option<f64> {
        self.accel.delay_s()
    }

    /// The effective delay of this move's stage-3 ramp (cruise speed down to v_min):
    /// the zero of the fitted speed line `x' = k·(v_c − a·(t − t2 − D))` relative to
    /// where the reference line `v_c − a·(t − t2)` reaches 0, s. This is the delay the
    /// 2→3 switch compensates, on the very ramp it compensates it for. `None` without
    /// a trustworthy fit (as [`Self::stage1_delay_s`]).
    pub fn stage3_delay_s(&self) -> Option<f64> {
        self.decel.delay_s()
    }

    /// [`Self::stage1_delay_s`] with its fit's quality.
    pub fn stage1_delay_fit(&self) -> Option<DelayFit> {
        self.accel.delay_fit()
    }

    /// [`Self::stage3_delay_s`] with its fit's quality.
    pub fn stage3_delay_fit(&self) -> Option<DelayFit> {
        self.decel.delay_fit()
    }

    /// Measured / commanded speed; the previous move's when this one has no fit yet,
    /// 1 when never measured.
    pub fn ratio(&self) -> f64 {
        self.fitted().or(self.prior).unwrap_or(1.0)
    }
}

#[cfg(test)]
#[path = "slip_tests.rs"]
mod tests;
