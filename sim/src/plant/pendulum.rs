//! The load pendulum of PAPER.md eqs. (1)–(2).
//!
//! The VFD imposes the trolley velocity, so the trolley acceleration `x''` is an input
//! here and eq. (2) alone gives the sway: `θ'' = −(x'' cos θ + g sin θ + 2 l' θ')/l`
//! (plus an optional viscous damping term `−2ζωθ'`). The `2 l' θ'` term is the hoist
//! (rope speed `l'`, + paying out): hoisting while the load swings changes its angular
//! momentum `l²θ'`, paying out damps the angle, hauling in excites it. Eq. (1) then only
//! tells which force the drive had to deliver, which [`drive_force_n`] reports as a
//! diagnostic.

use crane_core::planner::G_MPS2;

/// Natural angular frequency ω = sqrt(g/l), rad/s.
pub fn natural_frequency_radps(rope_length_m: f64) -> f64 {
    (G_MPS2 / rope_length_m).sqrt()
}

/// Small-angle sway period t1 = 2π sqrt(l/g), s.
pub fn period_s(rope_length_m: f64) -> f64 {
    std::f64::consts::TAU / natural_frequency_radps(rope_length_m)
}

/// θ'' from eq. (2) with the trolley acceleration as input, fixed rope.
pub fn angular_accel_radps2(
    sway_rad: f64,
    sway_rate_radps: f64,
    trolley_accel_mps2: f64,
    rope_length_m: f64,
    damping_ratio: f64,
) -> f64 {
    angular_accel_hoisting_radps2(
        sway_rad,
        sway_rate_radps,
        trolley_accel_mps2,
        rope_length_m,
        0.0,
        damping_ratio,
    )
}

/// θ'' of the pendulum whose rope changes length at `rope_speed_mps` (+ lengthening):
/// `−(x'' cos θ + g sin θ + 2 l' θ')/l − 2ζωθ'` (point load on a massless rope; the
/// rope's acceleration l'' does not enter the angular equation).
pub fn angular_accel_hoisting_radps2(
    sway_rad: f64,
    sway_rate_radps: f64,
    trolley_accel_mps2: f64,
    rope_length_m: f64,
    rope_speed_mps: f64,
    damping_ratio: f64,
) -> f64 {
    let omega = natural_frequency_radps(rope_length_m);
    -(trolley_accel_mps2 * sway_rad.cos()
        + G_MPS2 * sway_rad.sin()
        + 2.0 * rope_speed_mps * sway_rate_radps)
        / rope_length_m
        - 2.0 * damping_ratio * omega * sway_rate_radps
}

/// Drive force from eq. (1): `(M+m) x'' + m l θ'' cos θ − m l θ'² sin θ`, N.
#[allow(clippy::too_many_arguments)]
pub fn drive_force_n(
    trolley_mass_kg: f64,
    load_mass_kg: f64,
    rope_length_m: f64,
    trolley_accel_mps2: f64,
    sway_rad: f64,
    sway_rate_radps: f64,
    sway_accel_radps2: f64,
) -> f64 {
    (trolley_mass_kg + load_mass_kg) * trolley_accel_mps2
        + load_mass_kg * rope_length_m * sway_accel_radps2 * sway_rad.cos()
        - load_mass_kg * rope_length_m * sway_rate_radps * sway_rate_radps * sway_rad.sin()
}

/// Pendulum energy per unit load mass about the suspension point (trolley at rest), J/kg.
pub fn energy_per_kg(sway_rad: f64, sway_rate_radps: f64, rope_length_m: f64) -> f64 {
    0.5 * rope_length_m * rope_length_m * sway_rate_radps * sway_rate_radps
        + G_MPS2 * rope_length_m * (1.0 - sway_rad.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_period_for_four_metres() {
        assert!((period_s(4.0) - 4.012).abs() < 1e-3);
    }

    #[test]
    fn hanging_load_is_at_rest() {
        assert_eq!(angular_accel_radps2(0.0, 0.0, 0.0, 4.0, 0.0), 0.0);
        // Accelerating the trolley forward swings the load backwards.
        assert!(angular_accel_radps2(0.0, 0.0, 0.25, 4.0, 0.0) < 0.0);
    }

    #[test]
    fn hoisting_conserves_angular_momentum_at_small_angles() {
        // Free swing while paying out at 0.5 m/s from 3 m: l²θ' changes only by the
        // gravity torque; over a short interval with θ ≈ 0 it is conserved.
        let (mut th, mut rate, mut l) = (0.0f64, 0.05f64, 3.0f64);
        let (ldot, dt) = (0.5, 1e-5);
        let h0 = l * l * rate;
        for _ in 0..2000 {
            let acc = angular_accel_hoisting_radps2(th, rate, 0.0, l, ldot, 0.0);
            rate += acc * dt;
            th += rate * dt;
            l += ldot * dt;
        }
        let h1 = l * l * rate;
        let torque = G_MPS2 * l * th.sin() * 0.02; // ∫ g l sin θ dt, θ small
        assert!((h1 - h0).abs() <= torque.abs() + 1e-6, "{h0} {h1}");
        // Paying out damps the angular rate more than the fixed rope does.
        let fixed = angular_accel_radps2(0.0, 0.05, 0.0, 3.0, 0.0);
        let paying_out = angular_accel_hoisting_radps2(0.0, 0.05, 0.0, 3.0, 0.5, 0.0);
        assert!(paying_out < fixed);
    }

    #[test]
    fn force_of_a_rigid_acceleration() {
        let f = drive_force_n(1000.0, 500.0, 4.0, 1.0, 0.0, 0.0, 0.0);
        assert_eq!(f, 1500.0);
    }
}
