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
//!
//! Fed with the part of the profile the reference is in ([`RatioWindow`]), not the
//! planner's stage: the fits know the reference, not the state machine.

use super::poly::Fit;
use super::ramp::{DelayFit, RampFit};
use super::reference::Segment;
use super::sample::Fresh;
use std::cell::OnceCell;

/// Cruise samples are used from this long after the cruise starts, s.
const CRUISE_SETTLE_S: f64 = 1.0;
/// Minimum cruise fitting span, s.
const CRUISE_MIN_SPAN_S: f64 = 0.5;
/// Accepted speed ratios (measured / commanded); outside it an estimate is
/// distrusted. The one range every ratio estimate and restore is checked against.
pub const RATIO_RANGE: (f64, f64) = (0.85, 1.15);

/// The part of the profile a laser reading was taken in, as the ratio fits see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RatioWindow {
    /// The reference ramps up from rest (stage 1).
    RampUp,
    /// Constant speed after the ramp up (stage 2).
    Cruise,
    /// The reference ramps down from the cruise (stage 3).
    RampDown,
    /// Constant creep speed (stage 4).
    Creep,
    /// Anything else (braking, stopping, standing): not fitted.
    Other,
}

/// The estimator; reset at every move start.
///
/// The step reads the ratio several times a cycle (three in the cruise), so each
/// fit's ratio is solved at the first read after the fit took a sample and kept
/// until its next one (`OnceCell`): a read that finds nothing new solves nothing,
/// and a fit nobody reads (the direct profile's cruise) is never solved.
#[derive(Debug, Clone, Default)]
pub struct SpeedRatio {
    accel: RampFit,
    /// `accel`'s curvature ratio ([`RampFit::ratio`]). Until the cruise's line is
    /// long enough every read falls back to it, and its parabola is the dearest
    /// solve of the step.
    accel_ratio: OnceCell<Option<f64>>,
    decel: RampFit,
    cruise: SpeedLine,
    creep: SpeedLine,
    /// The fresh-sample rule over the readings fed to the cruise or creep fit.
    plain: Fresh,
    prior: Option<f64>,
}

/// A constant-speed stage's line fit (cruise or creep) and the ratio it shows.
#[derive(Debug, Clone, Default)]
struct SpeedLine {
    fit: Fit,
    /// The stage's reference speed at the last sample, m/s.
    v_mps: f64,
    /// [`Self::ratio`], solved at its first read after a sample.
    ratio: OnceCell<Option<f64>>,
}

impl SpeedLine {
    fn add(&mut self, now_s: f64, travelled_m: f64, v_mps: f64) {
        self.fit.add(now_s, travelled_m);
        self.v_mps = v_mps;
        self.ratio = OnceCell::new();
    }

    /// Slope over the stage's reference speed once the fit spans
    /// [`CRUISE_MIN_SPAN_S`].
    fn ratio(&self) -> Option<f64> {
        *self.ratio.get_or_init(|| {
            (self.fit.span_s() >= CRUISE_MIN_SPAN_S && self.v_mps > 0.0)
                .then(|| self.fit.slope().map(|s| s / self.v_mps))
                .flatten()
        })
    }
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
    /// not the default 1. The prior is asked first: with one there is no fit to
    /// solve (a short move asks every cycle of its ramp up, whose fit changes with
    /// every sample).
    pub fn measured(&self) -> bool {
        self.prior.is_some() || self.fitted().is_some()
    }

    /// Replace the prior (a restored or forgotten learned state); `None` = 1.
    pub fn set_prior(&mut self, prior: Option<f64>) {
        self.prior = prior.filter(|k| Self::plausible(*k));
    }

    /// True for a ratio inside the accepted range [`RATIO_RANGE`] (never NaN or
    /// infinite: the range is finite).
    pub fn plausible(k: f64) -> bool {
        (RATIO_RANGE.0..=RATIO_RANGE.1).contains(&k)
    }

    /// Feed one laser value: `travelled_m` along the move direction, stamped `now_s`
    /// (its first arrival, [`super::sample::LaserAge`]; the fits' time axis, so the
    /// delays they read run from the reference to the value's arrival). Samples below
    /// `v_min_mps` (the chatter band) are not used; `window` is the part of the
    /// profile the reference is in.
    pub fn observe(
        &mut self,
        window: RatioWindow,
        now_s: f64,
        seg: Segment,
        v_min_mps: f64,
        travelled_m: f64,
    ) {
        if !travelled_m.is_finite() {
            return;
        }
        match window {
            RatioWindow::RampUp if seg.accel_mps2 > 0.0 => {
                self.accel.observe(seg, now_s, v_min_mps, travelled_m);
                self.accel_ratio = OnceCell::new();
            }
            RatioWindow::RampDown if seg.accel_mps2 < 0.0 => {
                self.decel.observe(seg, now_s, v_min_mps, travelled_m);
            }
            // A value read again is the same laser sample (a PLC link): it is taken
            // at its first appearance only, as in the ramp fits.
            RatioWindow::Cruise | RatioWindow::Creep if !self.plain.is_fresh(travelled_m) => {}
            RatioWindow::Cruise if now_s >= seg.t0_s + CRUISE_SETTLE_S => {
                self.cruise.add(now_s, travelled_m, seg.v0_mps);
                self.plain.take(travelled_m);
            }
            RatioWindow::Creep if now_s >= seg.t0_s + CRUISE_SETTLE_S => {
                self.creep.add(now_s, travelled_m, seg.v0_mps);
                self.plain.take(travelled_m);
            }
            _ => {}
        }
    }

    /// This move's fitted ratio (cruise slope, else creep slope, else stage-1
    /// curvature), `None` without a usable fit.
    pub fn fitted(&self) -> Option<f64> {
        self.fitted_slope()
            .or_else(|| *self.accel_ratio.get_or_init(|| self.accel.ratio()))
            .filter(|k| Self::plausible(*k))
    }

    /// This move's ratio from a speed slope (cruise, else creep), not from a ramp's
    /// curvature; `None` without one.
    fn fitted_slope(&self) -> Option<f64> {
        self.cruise.ratio().or_else(|| self.creep.ratio())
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
        self.accel.delay_fit().map(|f| f.delay_s)
    }

    /// The effective delay of this move's stage-3 ramp (cruise speed down to v_min):
    /// the zero of the fitted speed line `x' = k·(v_c − a·(t − t2 − D))` relative to
    /// where the reference line `v_c − a·(t − t2)` reaches 0, s. This is the delay the
    /// 2→3 switch compensates, on the very ramp it compensates it for. `None` without
    /// a trustworthy fit (as [`Self::stage1_delay_s`]).
    pub fn stage3_delay_s(&self) -> Option<f64> {
        self.decel.delay_fit().map(|f| f.delay_s)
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
#[path = "ratio_tests.rs"]
mod tests;
