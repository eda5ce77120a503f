//! A short move's trim. A move too short to cruise decides its deceleration while
//! the drive's delay is still unmeasured (0.5 m at rope 4 m decides 1 s in, with
//! 9 cm travelled; the travel fit needs about 13 cm to read the delay within
//! 10 ms), so it decides with the configured delay, and the warp can move its stop
//! by a few millimetres at most. A drive that lags its `dead_time_s` by 50 ms then
//! stops 6–9 mm long. But the ZV-shaped triangle is two pulses, and the second has
//! not started its own deceleration when the fit has the delay: the trim moves that
//! deceleration by `Δ`, changing the travel by `A·2·a_b·u_d·Δ` (`A` the last
//! impulse's amplitude, `a_b` the base rate, `u_d` its decelerate start).
//!
//! The two pulses then differ, and the second no longer cancels all of the first's
//! sway: the acceleration differs by `2·A·a_b` over `Δ` at `u_d` and by `−A·a_b`
//! over `2Δ` at `2·u_d`, which leaves `θ = 4·A·a_b·|Δ|·|sin(ω·u_d/2)|/(l·ω)` (the
//! pendulum `θ'' + ω²θ = −a/l`). So a millimetre of trim costs
//! `θ/δ = 2·|sin(ω·u_d/2)|·ω/(g·u_d)` of sway: 0.013°/mm for 0.5 m at rope 4 m, but
//! 0.046°/mm at rope 1 m, where the chatter band and the drive's ramp limit already
//! leave up to 0.23° and the fit reads the ratio 3–5 % off. A move is trimmed only
//! where a millimetre costs at most [`TRIM_PRICE_MAX_RAD_PER_M`] (0.02°), and the
//! trim is bounded so it leaves at most [`TRIM_SWAY_BUDGET_RAD`] (0.1°, about ±8 mm
//! at rope 4 m); a move that is not trimmed uses the configured (or learned) delay
//! as before.

use super::direct_move::DirectMove;
use crate::planner::G_MPS2;

/// Largest sway the trim may leave, rad (0.1°).
pub(super) const TRIM_SWAY_BUDGET_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;
/// Largest sway a millimetre of trim may cost, rad/m (0.02° per mm).
pub(super) const TRIM_PRICE_MAX_RAD_PER_M: f64 = 0.02 * std::f64::consts::PI / 180.0 / 1e-3;

impl DirectMove {
    /// A move that decelerates before its base reached the peak speed (no cruise).
    pub(super) fn is_short(&self) -> bool {
        let b = self.mv.base;
        b.decel_at_s
            .is_some_and(|ud| b.speed_at_decel(ud) < b.v_cap * (1.0 - 1e-9))
    }

    /// Sway per metre of trim (module docs), rad/m; `None` for a move that is not short.
    pub(super) fn trim_price_rad_per_m(&self) -> Option<f64> {
        let ud = self.mv.base.decel_at_s.filter(|_| self.is_short())?;
        let w = std::f64::consts::TAU / self.period_s();
        let price = 2.0 * (0.5 * w * ud).sin().abs() * w / (G_MPS2 * ud);
        price.is_finite().then_some(price)
    }

    /// Whether this move is trimmed: short, and a millimetre cheap enough in sway.
    pub(super) fn trims(&self) -> bool {
        self.trim_price_rad_per_m()
            .is_some_and(|p| p <= TRIM_PRICE_MAX_RAD_PER_M)
    }

    /// Profile time at which the last impulse's deceleration starts, s.
    pub(super) fn last_decel_s(&self) -> Option<f64> {
        let ud = self.mv.last_base().decel_at_s?;
        Some(self.mv.shaper.duration_s() + ud)
    }

    /// The trim that makes `excess_m` (predicted − remaining travel, at the trim in
    /// use; `ratio` the drive's measured / commanded speed) zero, within the sway
    /// budget, the base's peak speed, and not before now; `None` once the last
    /// deceleration has started, or for a move that is not trimmed.
    pub(super) fn trim_for(&self, excess_m: f64, ratio: f64) -> Option<f64> {
        let ud = self.mv.base.decel_at_s?;
        let last_at = self.last_decel_s()?;
        if !self.trims() || self.s >= last_at {
            return None;
        }
        let b = self.mv.base;
        let amp = self.mv.shaper.last_amplitude();
        let ud2 = ud + self.mv.trim_s;
        let slope_m_per_s = ratio * amp * 2.0 * b.a_b * ud2 / self.warp;
        if !(slope_m_per_s.is_finite() && slope_m_per_s > 0.0) {
            return None;
        }
        let want = self.mv.trim_s - excess_m / slope_m_per_s;
        let w = std::f64::consts::TAU / self.period_s();
        let rope_m = G_MPS2 / (w * w);
        let sin = (0.5 * w * ud).sin().abs().max(0.1);
        let budget = TRIM_SWAY_BUDGET_RAD * rope_m * w / (4.0 * amp * b.a_b * sin);
        let earliest = self.s - self.mv.shaper.duration_s() - ud;
        let latest = b.v_cap / b.a_b - ud;
        let trim = want.clamp(-budget, budget).min(latest).max(earliest);
        trim.is_finite().then_some(trim)
    }
}

#[cfg(test)]
mod tests {
    use super::super::direct_move::{Base, ShapedMove};
    use super::*;
    use crate::planner::shaper::{Shaper, ShaperKind};

    fn short_move(trim_s: f64) -> ShapedMove {
        ShapedMove {
            shaper: Shaper::new(ShaperKind::Zv, PERIOD_S).unwrap(),
            base: Base {
                a_b: 0.5,
                v_cap: 1.0,
                decel_at_s: Some(1.0),
            },
            a_lim_mps2: 0.25,
            dip: None,
            trim_s,
            start: None,
        }
    }

    /// The shaper's period, s, and the rope of that period, m.
    const PERIOD_S: f64 = 4.0;
    fn rope_m() -> f64 {
        crate::planner::G_MPS2 * (PERIOD_S / std::f64::consts::TAU).powi(2)
    }

    /// The reference's residual sway on the pendulum `θ'' + ω²θ = −a/l`, rad.
    fn residual_sway_rad(mv: &ShapedMove, rope_m: f64) -> f64 {
        let w = (crate::planner::G_MPS2 / rope_m).sqrt();
        let (mut th, mut om, dt) = (0.0f64, 0.0f64, 1e-4);
        let end = mv.end_s() + 0.5;
        let mut t = 0.0;
        while t < end {
            let a = mv.accel(t);
            om += (-w * w * th - a / rope_m) * dt;
            th += om * dt;
            t += dt;
        }
        (th * th + (om / w).powi(2)).sqrt()
    }

    #[test]
    fn the_trim_moves_the_travel_as_predicted_and_its_sway_stays_in_the_bound() {
        let base = short_move(0.0);
        let travel = |m: &ShapedMove| m.area(m.end_s() + 1.0);
        for trim in [-0.02, -0.01, 0.01, 0.02] {
            let m = short_move(trim);
            let want = base.shaper.last_amplitude() * 2.0 * 0.5 * (1.0 + trim / 2.0) * trim;
            assert!(
                (travel(&m) - travel(&base) - want).abs() < 1e-9,
                "{trim}: {} vs {want}",
                travel(&m) - travel(&base)
            );
            // The untrimmed move is sway-free; the trimmed one within the formula.
            assert!(residual_sway_rad(&base, rope_m()) < 1e-4);
            let w = std::f64::consts::TAU / PERIOD_S;
            let bound = 4.0 * 0.5 * 0.5 * trim.abs() * (0.5 * w).sin() / (rope_m() * w);
            let got = residual_sway_rad(&m, rope_m());
            assert!(
                (got - bound).abs() < 0.1 * bound + 1e-5,
                "{trim}: {got} vs {bound}"
            );
        }
    }

    #[test]
    fn the_trim_is_bounded_by_the_sway_budget_and_frozen_once_the_last_pulse_decelerates() {
        let mut d = DirectMove::at_start(short_move(0.0), 0.0);
        d.s = 1.5;
        // 10 cm too long: far beyond the budget, so the bound applies.
        let trim = d.trim_for(0.10, 1.0).unwrap();
        assert!(trim < 0.0);
        d.mv.trim_s = trim;
        let got = residual_sway_rad(&d.mv, rope_m());
        assert!(got <= TRIM_SWAY_BUDGET_RAD * 1.1, "{got}");
        // 2 mm long: a small trim that takes it off.
        d.mv.trim_s = 0.0;
        let small = d.trim_for(0.002, 1.0).unwrap();
        assert!(
            (small + 0.002 / (0.5 * 2.0 * 0.5 * 1.0)).abs() < 1e-12,
            "{small}"
        );
        // Past the last pulse's decelerate start (2 + 1 s): no trim.
        d.s = 3.01;
        assert_eq!(d.trim_for(0.002, 1.0), None);
        // At rope 1 m (period 2 s, the base twice as steep) a millimetre costs
        // 0.046°: not trimmed; nor is a move with a cruise.
        d.s = 0.9;
        d.mv.shaper = Shaper::new(ShaperKind::Zv, 2.0).unwrap();
        d.mv.base.a_b = 1.0;
        d.mv.base.decel_at_s = Some(0.7);
        assert!(!d.trims(), "{:?}", d.trim_price_rad_per_m());
        assert_eq!(d.trim_for(0.002, 1.0), None);
        d.mv = short_move(0.0);
        d.mv.base.decel_at_s = Some(3.0);
        assert!(!d.is_short() && !d.trims());
    }
}
