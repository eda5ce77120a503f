//! Sway damping at standstill (command 5): a speed pulse of the trolley under the
//! swinging load that takes the swing out (docs/SWAY.md).
//!
//! The pulse is a triangle: `±a` for `d`, then `∓a` for `d` (peak `a·d`, travel
//! `a·d²`), started `t₁` after now. In the rotating frame `P = (θ + iθ̇/ω)·e^{iωt}` it
//! moves the swing by `ΔP = −s·(4·k·a/g)·sin²(ωd/2)·e^{iω(t₁ + d + τ)}` (`s` the
//! pulse's sign, `τ` the drive's delay, `k` its speed ratio): `ΔP = −P₀` gives `d` from
//! the size and `t₁` from the phase; the two signs differ by half a period, so the
//! pulse waits at most that long, and the sign whose travel stays inside the position
//! limits is taken. A swing larger than one pulse can take (`4·k·a/g`) is taken down
//! by a full pulse (`d = T/2`) and the next one is planned from the sensor.

use num_complex::Complex64;
use std::f64::consts::{PI, TAU};

/// What the pulse needs to know.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseInputs {
    /// Sway angle and rate now (trolley time), rad, rad/s.
    pub theta_rad: f64,
    pub rate_radps: f64,
    pub omega_radps: f64,
    /// What the reference is to the trolley: delay (s) and speed ratio.
    pub lead_s: f64,
    pub ratio: f64,
    /// The pulse's acceleration, m/s² (the axis's shaped ramp rate).
    pub accel_mps2: f64,
    /// Where the trolley is, and the range its travel must stay in, m.
    pub position_m: f64,
    pub limits_m: (f64, f64),
}

/// A planned pulse: from `start_in_s` after now, `accel_mps2` (signed) for
/// `half_s`, then the opposite for `half_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    pub start_in_s: f64,
    pub half_s: f64,
    pub accel_mps2: f64,
}

impl Pulse {
    /// The reference `u` seconds after the pulse began, m/s.
    pub fn speed_at(&self, u: f64) -> f64 {
        let h = self.half_s;
        let up = if u <= 0.0 {
            0.0
        } else if u < h {
            u
        } else if u < 2.0 * h {
            2.0 * h - u
        } else {
            0.0
        };
        self.accel_mps2 * up
    }
    /// Signed travel of the reference, m.
    pub fn travel_m(&self) -> f64 {
        self.accel_mps2 * self.half_s * self.half_s
    }
    pub fn duration_s(&self) -> f64 {
        2.0 * self.half_s
    }
}

/// The pulse that cancels the swing (or as much of it as one pulse can); `None` for
/// unusable inputs or when neither sign's travel fits inside the limits.
pub fn plan_pulse(x: PulseInputs) -> Option<Pulse> {
    let w = x.omega_radps;
    let ok = [x.theta_rad, x.rate_radps, x.lead_s, x.position_m]
        .iter()
        .all(|v| v.is_finite())
        && w.is_finite()
        && w > 0.0
        && x.ratio.is_finite()
        && x.ratio > 0.0
        && x.accel_mps2.is_finite()
        && x.accel_mps2 > 0.0;
    if !ok {
        return None;
    }
    let p0 = Complex64::new(x.theta_rad, x.rate_radps / w);
    let reach = 4.0 * x.ratio * x.accel_mps2 / crate::planner::G_MPS2;
    let size = (p0.norm() / reach).min(1.0);
    let half_s = 2.0 * size.sqrt().asin() / w;
    if half_s <= 0.0 {
        return None;
    }
    let mut best: Option<Pulse> = None;
    for (sign, shift) in [(1.0, 0.0), (-1.0, PI)] {
        let phase = p0.arg() + shift;
        let start_in_s = (phase - w * (half_s + x.lead_s)).rem_euclid(TAU) / w;
        let pulse = Pulse {
            start_in_s,
            half_s,
            accel_mps2: sign * x.accel_mps2,
        };
        let end = x.position_m + x.ratio * pulse.travel_m();
        let inside = end >= x.limits_m.0 && end <= x.limits_m.1;
        if inside && best.is_none_or(|b| start_in_s < b.start_in_s) {
            best = Some(pulse);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::G_MPS2;
    use proptest::prelude::*;

    /// The swing amplitude after `pulse` from (θ, θ̇) on a linear pendulum whose
    /// trolley follows the reference `lead_s` late at `ratio`.
    fn residual(x: &PulseInputs, p: &Pulse) -> f64 {
        let l = G_MPS2 / (x.omega_radps * x.omega_radps);
        let mut m = crate::planner::sway::SwayModel::swinging(x.theta_rad, x.rate_radps);
        let h = 1e-4;
        let end = p.start_in_s + p.duration_s() + x.lead_s + 0.1;
        let mut t = 0.0;
        while t < end {
            let v = |t: f64| x.ratio * p.speed_at(t - x.lead_s - p.start_in_s);
            m.step((v(t + h) - v(t)) / h, h, l);
            t += h;
        }
        m.amplitude_rad(l)
    }

    fn inputs(rope_m: f64, amp_deg: f64, phase: f64) -> PulseInputs {
        let w = (G_MPS2 / rope_m).sqrt();
        PulseInputs {
            theta_rad: amp_deg.to_radians() * phase.cos(),
            rate_radps: -amp_deg.to_radians() * w * phase.sin(),
            omega_radps: w,
            lead_s: 0.205,
            ratio: 0.985,
            accel_mps2: 1.0 / (TAU / w),
            position_m: 10.0,
            limits_m: (0.0, 30.0),
        }
    }

    #[test]
    fn two_degrees_at_rope_4_m_in_one_pulse_within_half_a_period() {
        for k in 0..8 {
            let x = inputs(4.0, 2.0, TAU * f64::from(k) / 8.0);
            let p = plan_pulse(x).unwrap();
            let r = residual(&x, &p);
            assert!(r < 0.005f64.to_radians(), "{}° {p:?}", r.to_degrees());
            let period = TAU / x.omega_radps;
            assert!(p.start_in_s <= 0.5 * period + 1e-9, "{p:?}");
            assert!(p.travel_m().abs() < 0.25, "{p:?}");
        }
    }

    #[test]
    fn the_sign_that_fits_the_limits_is_taken_or_none() {
        let x = inputs(4.0, 2.0, 1.0);
        let free = plan_pulse(x).unwrap();
        // Against a limit on the side the quicker pulse would go.
        let lim = if free.accel_mps2 > 0.0 {
            (0.0, 10.05)
        } else {
            (9.95, 30.0)
        };
        let p = plan_pulse(PulseInputs { limits_m: lim, ..x }).unwrap();
        assert_eq!(p.accel_mps2, -free.accel_mps2);
        assert!(residual(&x, &p) < 0.005f64.to_radians());
        assert_eq!(
            plan_pulse(PulseInputs {
                limits_m: (9.99, 10.01),
                ..x
            }),
            None
        );
        assert_eq!(
            plan_pulse(PulseInputs {
                theta_rad: f64::NAN,
                ..x
            }),
            None
        );
        assert_eq!(
            plan_pulse(PulseInputs {
                accel_mps2: 0.0,
                ..x
            }),
            None
        );
    }

    #[test]
    fn a_swing_beyond_one_pulse_is_taken_down_by_a_full_one() {
        let x = inputs(4.0, 8.0, 0.3);
        let p = plan_pulse(x).unwrap();
        let period = TAU / x.omega_radps;
        assert!((p.duration_s() - period).abs() < 1e-9);
        let before = 8f64.to_radians();
        let reach = 4.0 * x.ratio * x.accel_mps2 / G_MPS2;
        let r = residual(&x, &p);
        assert!(
            (r - (before - reach)).abs() < 0.01f64.to_radians(),
            "{}",
            r.to_degrees()
        );
    }

    proptest! {
        #![proptest_config(crate::test_support::proptest_config(48, 0x5a22_da3f))]

        #[test]
        fn any_reachable_swing_is_cancelled(
            rope_m in 1.0f64..10.0,
            amp_deg in 0.1f64..4.0,
            phase in 0.0f64..TAU,
        ) {
            let x = inputs(rope_m, amp_deg, phase);
            let reach = 4.0 * x.ratio * x.accel_mps2 / G_MPS2;
            prop_assume!(amp_deg.to_radians() < reach);
            let p = plan_pulse(x).unwrap();
            prop_assert!(residual(&x, &p) < 0.01f64.to_radians());
        }
    }
}
