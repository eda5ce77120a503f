//! The ramp fit: position against time while the reference ramps at a known rate
//! (stage 1 up from 0, stage 3 down from the cruise speed), gated against outliers.
//! Its parabola's curvature is the speed ratio `x'' = k·a`; the zero of its speed
//! line relative to the reference line's zero is the effective delay ([`DelayFit`]).

use super::poly::{Fit, Parabola};
use super::reference::Segment;
use super::sample::Fresh;

/// Ramp samples are used from this fraction of the ramp on.
pub const ACCEL_FROM_FRACTION: f64 = 0.35;
/// Laser readings more than this (plus [`OUTLIER_AGE_S`] of travel) away from the last
/// accepted reading moved on at the reference speed are outliers (not fitted), m.
const OUTLIER_GATE_M: f64 = 0.01;
/// Age jitter of a laser value tolerated by the outlier gate (a PLC link), s.
const OUTLIER_AGE_S: f64 = 0.03;
/// More consecutive outliers than this: the ramp fit is broken for this move.
const MAX_CONSECUTIVE_OUTLIERS: u32 = 3;
/// Largest residual standard deviation of a usable ramp fit, m. The laser's noise
/// is ~0.5 mm; a PLC link whose value age jitters by ±10 ms adds up to ±10 mm at 1 m/s.
const MAX_RESIDUAL_M: f64 = 0.01;
/// Largest standard error of a usable delay estimate, s (≈ 2 ms on a laser read
/// directly, ≈ 10 ms through a PLC link with ±10 ms age jitter).
const MAX_DELAY_SE_S: f64 = 0.02;
/// Least travel inside the fitted window, m.
const MIN_RAMP_TRAVEL_M: f64 = 0.05;

/// One ramp's trusted delay fit with its quality: what a lesson weighs it by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayFit {
    /// The effective delay ([`RampFit::delay_fit`]), s.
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

/// The fit of one reference ramp (see the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct RampFit {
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
    /// The fresh-sample rule over the accepted readings.
    fresh: Fresh,
    outliers: u32,
    consecutive_outliers: u32,
    broken: bool,
    x_min: f64,
    x_max: f64,
}

impl RampFit {
    /// Feed a sample of the ramp `seg` if it lies in the fitted window: from
    /// [`ACCEL_FROM_FRACTION`] of the ramp to its end, at a reference ≥ `v_min_mps`.
    pub fn observe(&mut self, seg: Segment, now_s: f64, v_min_mps: f64, x: f64) {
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
        if self.fit.samples() == 0.0 {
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
            if !self.fresh.is_fresh(x) {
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
        self.fresh.take(x);
        self.x_min = self.x_min.min(x);
        self.x_max = self.x_max.max(x);
        self.fit.add(now_s, x);
    }

    /// Whether the window holds enough clean samples to fit.
    fn enough(&self) -> bool {
        let n = self.fit.samples();
        self.accel_mps2 != 0.0
            && !self.broken
            && n >= 20.0
            && f64::from(self.outliers) <= 0.1 * n
            && self.fit.span_s() >= 0.5 * (1.0 - ACCEL_FROM_FRACTION) * self.len_s
            && self.x_max - self.x_min >= MIN_RAMP_TRAVEL_M
    }

    /// `p` when it is good enough to trust: a small residual and the ramp's sign of
    /// curvature.
    fn trusted(&self, p: Parabola) -> Option<Parabola> {
        (p.sigma_m <= MAX_RESIDUAL_M && p.c[2] * self.accel_mps2 > 0.0).then_some(p)
    }

    /// Measured / commanded speed from the curvature: x'' = k·a.
    pub fn ratio(&self) -> Option<f64> {
        let p = self.enough().then(|| self.fit.parabola()).flatten()?;
        self.trusted(p).map(|p| 2.0 * p.c[2] / self.accel_mps2)
    }

    /// The effective delay: the zero of the fitted speed line relative to the
    /// reference ramp's zero (for stage 1 the parabola's vertex relative to the ramp
    /// start), s, with the fit's quality; `None` when untrustworthy (the parabola's
    /// residual and curvature sign, the vertex's standard error). The samples are
    /// timed by their arrival, so a PLC whose cycle stalls or drifts against the
    /// controller's does not step their age inside the window.
    pub fn delay_fit(&self) -> Option<DelayFit> {
        let p = self.enough().then(|| self.fit.parabola()).flatten()?;
        let (vertex_s, se) = self.trusted(p)?.vertex()?;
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
