//! Least-squares sums over the laser readings of one stage of a move, for the brake
//! decision's own speed ratio ([`super::creep_slope`], [`super::ramp_ratio`]).

use super::poly::Fit;
use super::sample::Fresh;

/// [`Fit`]'s sums of (t, travelled) over one stage, keyed by a time of that stage (a
/// reading of another stage restarts them); a value read again unchanged (the same
/// PLC sample) is taken once, a non-finite one not at all.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SegmentFit {
    key_s: f64,
    fit: Fit,
    fresh: Fresh,
}

impl SegmentFit {
    /// Feed a reading of the stage keyed `key_s`; new sums are time-centred on
    /// `centre_s` (else on their first sample).
    pub fn observe(&mut self, key_s: f64, centre_s: Option<f64>, now_s: f64, x_m: f64) {
        if self.key_s != key_s {
            *self = Self {
                key_s,
                fit: centre_s.map_or_else(Fit::default, Fit::centred),
                fresh: Fresh::default(),
            };
        }
        if !(now_s.is_finite() && self.fresh.is_fresh(x_m)) {
            return;
        }
        self.fresh.take(x_m);
        self.fit.add(now_s, x_m);
    }

    /// The sums of the stage keyed `key_s` when they hold at least `min_samples`
    /// over a spread span ([`Fit::spread_span_s`]) of at least `min_span_s`.
    pub fn fit(&self, key_s: f64, min_samples: f64, min_span_s: f64) -> Option<&Fit> {
        (self.key_s == key_s
            && self.fit.samples() >= min_samples
            && self.fit.spread_span_s() >= min_span_s)
            .then_some(&self.fit)
    }
}
