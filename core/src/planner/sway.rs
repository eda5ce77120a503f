//! Model sway estimate: the linearised pendulum `θ'' = −ω²θ − a/l` driven by the
//! commanded trolley acceleration (the phase-plane circles of paper eq. 3).
//!
//! Integrated in closed form per step for a constant acceleration over the step,
//! so the estimate does not depend on the cycle time.

use super::G_MPS2;

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwayModel {
    theta_rad: f64,
    rate_radps: f64,
}

impl SwayModel {
    /// A load swinging at `theta_rad`, `rate_radps` (tests: a pendulum to check a
    /// cancellation on).
    pub fn swinging(theta_rad: f64, rate_radps: f64) -> Self {
        Self {
            theta_rad,
            rate_radps,
        }
    }
    pub fn theta_rad(&self) -> f64 {
        self.theta_rad
    }
    pub fn rate_radps(&self) -> f64 {
        self.rate_radps
    }
    /// Phase-plane radius about the origin, rad: the sway amplitude if the trolley
    /// stopped accelerating now.
    pub fn amplitude_rad(&self, rope_length_m: f64) -> f64 {
        let omega = (G_MPS2 / rope_length_m).sqrt();
        let r = self.theta_rad.hypot(self.rate_radps / omega);
        if r.is_finite() {
            r
        } else {
            0.0
        }
    }
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Advance by `dt_s` with constant acceleration `accel_mps2`. Invalid inputs
    /// leave the state unchanged.
    pub fn step(&mut self, accel_mps2: f64, dt_s: f64, rope_length_m: f64) {
        let valid = dt_s > 0.0
            && dt_s.is_finite()
            && accel_mps2.is_finite()
            && rope_length_m > 0.0
            && rope_length_m.is_finite();
        if !valid {
            return;
        }
        let omega = (G_MPS2 / rope_length_m).sqrt();
        let centre = -accel_mps2 / G_MPS2;
        let (s, c) = (omega * dt_s).sin_cos();
        let phi = self.theta_rad - centre;
        let theta = centre + phi * c + self.rate_radps / omega * s;
        let rate = -phi * omega * s + self.rate_radps * c;
        if theta.is_finite() && rate.is_finite() {
            self.theta_rad = theta;
            self.rate_radps = rate;
        }
    }
}

/// The swing the load has when a move is commanded, as the axis's sway estimate
/// ([`crate::planner::estimate::SwayObserver`]) knows it, for the move to cancel
/// while it accelerates (`online::direct_start`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartSway {
    /// Sway angle and rate at the command's `now_s`, rad, rad/s (load ahead of the
    /// trolley in + positive).
    pub theta_rad: f64,
    pub rate_radps: f64,
    /// How long after the reference the trolley answers it (effective delay plus the
    /// half-cycle hold), s.
    pub lead_s: f64,
    /// Trolley speed / reference speed.
    pub ratio: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_period_of_constant_acceleration_returns_to_rest() {
        let l = 4.0;
        let t1 = crate::planner::profile::sway_period_s(l);
        let mut m = SwayModel::default();
        let n = 401;
        for _ in 0..n {
            m.step(0.25, t1 / n as f64, l);
        }
        assert!(m.amplitude_rad(l) < 1e-12);
        // Half a period: the peak 2a/g.
        let mut h = SwayModel::default();
        h.step(0.25, t1 / 2.0, l);
        assert!((h.theta_rad() + 2.0 * 0.25 / G_MPS2).abs() < 1e-12);
    }

    #[test]
    fn ignores_invalid_inputs() {
        let mut m = SwayModel::default();
        m.step(f64::NAN, 0.01, 4.0);
        m.step(1.0, 0.01, -1.0);
        m.step(1.0, f64::NAN, 4.0);
        assert_eq!(m, SwayModel::default());
    }
}
