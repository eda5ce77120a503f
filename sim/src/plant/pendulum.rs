//! The load pendulum of PAPER.md eqs. (1)–(2).
//!
//! The VFD imposes the trolley velocity, so the trolley acceleration `x''` is an input
//! here and eq. (2) alone gives the sway: `θ'' = −(x'' cos θ + g sin θ)/l` (plus an
//! optional viscous damping term `−2ζωθ'`). Eq. (1) then only tells which force the drive
//! had to deliver, which [`drive_force_n`] reports as a diagnostic.

use crane_core::planner::G_MPS2;

/// Natural angular frequency ω = sqrt(g/l), rad/s.
pub fn natural_frequency_radps(rope_length_m: f64) -> f64 {
    (G_MPS2 / rope_length_m).sqrt()
}

/// Small-angle sway period t1 = 2π sqrt(l/g), s.
pub fn period_s(rope_length_m: f64) -> f64 {
    std::f64::consts::TAU / natural_frequency_radps(rope_length_m)
}

/// θ'' from eq. (2) with the trolley acceleration as input.
pub fn angular_accel_radps2(
    sway_rad: f64,
    sway_rate_radps: f64,
    trolley_accel_mps2: f64,
    rope_length_m: f64,
    damping_ratio: f64,
) -> f64 {
    let omega = natural_frequency_radps(rope_length_m);
    -(trolley_accel_mps2 * sway_rad.cos() + G_MPS2 * sway_rad.sin()) / rope_length_m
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
    fn force_of_a_rigid_acceleration() {
        let f = drive_force_n(1000.0, 500.0, 4.0, 1.0, 0.0, 0.0, 0.0);
        assert_eq!(f, 1500.0);
    }
}
