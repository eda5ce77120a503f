//! Plant parameters: a 32 t-class overhead crane axis near the paper's test crane.

use serde::{Deserialize, Serialize};

use super::PlantError;

/// Everything that makes one simulated crane axis differ from another.
///
/// The default is the paper's test crane as far as it is described (rope 4 m, load 2 t,
/// 100–200 ms drive delay, chatter below 0.08 m/s, laser positioning); the rest are
/// realistic values for an asynchronous motor behind a VFD.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// Initial rope length (suspension point to load centre), m.
    pub rope_length_m: f64,
    /// Trolley (or bridge) mass, kg; only used for the drive-force diagnostic,
    /// since the VFD imposes the trolley velocity.
    pub trolley_mass_kg: f64,
    /// Load mass, kg (force diagnostic only, see `trolley_mass_kg`).
    pub load_mass_kg: f64,
    /// Pure transport delay between the speed reference and the drive's reaction, s.
    pub dead_time_s: f64,
    /// VFD ramp generator limit, m/s².
    pub ramp_limit_mps2: f64,
    /// First-order lag of motor + mechanics behind the ramp output, s (0 = none).
    pub lag_time_constant_s: f64,
    /// Asynchronous-motor slip under load: steady speed is this fraction below the
    /// reference (0.02 → 2 % low).
    pub load_slip_fraction: f64,
    /// Below this |reference| (and above 0) the drive cannot hold speed smoothly, m/s.
    pub chatter_below_mps: f64,
    /// Peak speed fluctuation added inside the chatter band, m/s.
    pub chatter_amplitude_mps: f64,
    /// Frequency of the chatter fluctuation, Hz.
    pub chatter_frequency_hz: f64,
    /// The mechanical brake engages when the delayed reference is 0 and |speed| is below
    /// this, m/s.
    pub brake_engage_speed_mps: f64,
    /// Largest extra slide after the brake engages, m (drawn uniformly in [0, max]).
    pub brake_slide_max_m: f64,
    /// Hardest deceleration the brake can give, m/s² (bounds a short slide).
    pub brake_decel_max_mps2: f64,
    /// Wheel slip against the rail: the encoder counts this fraction more than the true
    /// travel while the wheels drive, and nothing while the brake slides the wheels.
    pub wheel_slip_fraction: f64,
    /// Laser rangefinder resolution, m (0 = unquantised).
    pub laser_resolution_m: f64,
    /// Laser white-noise standard deviation, m.
    pub laser_noise_sigma_m: f64,
    /// Laser sampling rate, Hz; the value is held between samples.
    pub laser_rate_hz: f64,
    /// Largest RK4 substep, s (≤ 1 ms).
    pub max_substep_s: f64,
    /// Seed of every random effect (noise, chatter phase, brake slide).
    pub seed: u64,
    /// Initial trolley position, m.
    pub initial_position_m: f64,
    /// Initial sway angle, rad.
    pub initial_sway_rad: f64,
    /// Pendulum damping ratio ζ (air drag, rope); 0 = undamped.
    pub pendulum_damping_ratio: f64,
    /// +1, or −1 for a drive wired with the wrong sign (it runs against the
    /// reference): the commissioning mistake the daemon's fault 11 catches.
    pub drive_sign: f64,
    /// Sway sensor sampling period, s; 0 = no sensor.
    pub sway_sensor_period_s: f64,
    /// Age of a sway sensor sample when the PLC gets it, s.
    pub sway_sensor_latency_s: f64,
    /// Sway sensor noise, uniform in ±this, m.
    pub sway_sensor_noise_m: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            rope_length_m: 4.0,
            trolley_mass_kg: 12_000.0,
            load_mass_kg: 2_000.0,
            dead_time_s: 0.15,
            ramp_limit_mps2: 0.5,
            lag_time_constant_s: 0.12,
            load_slip_fraction: 0.02,
            chatter_below_mps: 0.08,
            chatter_amplitude_mps: 0.02,
            chatter_frequency_hz: 2.5,
            brake_engage_speed_mps: 0.01,
            brake_slide_max_m: 0.002,
            brake_decel_max_mps2: 3.0,
            wheel_slip_fraction: 0.004,
            laser_resolution_m: 1e-4,
            laser_noise_sigma_m: 5e-4,
            laser_rate_hz: 500.0,
            max_substep_s: 1e-3,
            seed: 1,
            initial_position_m: 0.0,
            initial_sway_rad: 0.0,
            pendulum_damping_ratio: 0.0,
            drive_sign: 1.0,
            sway_sensor_period_s: 0.0,
            sway_sensor_latency_s: 0.06,
            sway_sensor_noise_m: 0.001,
        }
    }
}

impl PlantParams {
    /// A textbook plant for sway-free proofs: no delay, no lag, no slip, no noise, no
    /// chatter, no brake slide, unquantised laser. The ramp limit is high so that the
    /// controller's 10 ms reference staircase reaches the trolley almost unchanged.
    pub fn ideal(rope_length_m: f64) -> Self {
        Self {
            rope_length_m,
            dead_time_s: 0.0,
            ramp_limit_mps2: 20.0,
            lag_time_constant_s: 0.0,
            load_slip_fraction: 0.0,
            chatter_amplitude_mps: 0.0,
            brake_engage_speed_mps: 1e-6,
            brake_slide_max_m: 0.0,
            brake_decel_max_mps2: 100.0,
            wheel_slip_fraction: 0.0,
            laser_resolution_m: 0.0,
            laser_noise_sigma_m: 0.0,
            ..Self::default()
        }
    }

    /// Refuse values the model cannot run with.
    pub fn validate(&self) -> Result<(), PlantError> {
        fn check(ok: bool, name: &'static str, why: &'static str) -> Result<(), PlantError> {
            if ok {
                Ok(())
            } else {
                Err(PlantError::InvalidParam { name, why })
            }
        }
        let finite = [
            ("rope_length_m", self.rope_length_m),
            ("trolley_mass_kg", self.trolley_mass_kg),
            ("load_mass_kg", self.load_mass_kg),
            ("dead_time_s", self.dead_time_s),
            ("ramp_limit_mps2", self.ramp_limit_mps2),
            ("lag_time_constant_s", self.lag_time_constant_s),
            ("load_slip_fraction", self.load_slip_fraction),
            ("chatter_below_mps", self.chatter_below_mps),
            ("chatter_amplitude_mps", self.chatter_amplitude_mps),
            ("chatter_frequency_hz", self.chatter_frequency_hz),
            ("brake_engage_speed_mps", self.brake_engage_speed_mps),
            ("brake_slide_max_m", self.brake_slide_max_m),
            ("brake_decel_max_mps2", self.brake_decel_max_mps2),
            ("wheel_slip_fraction", self.wheel_slip_fraction),
            ("laser_resolution_m", self.laser_resolution_m),
            ("laser_noise_sigma_m", self.laser_noise_sigma_m),
            ("laser_rate_hz", self.laser_rate_hz),
            ("max_substep_s", self.max_substep_s),
            ("initial_position_m", self.initial_position_m),
            ("initial_sway_rad", self.initial_sway_rad),
            ("pendulum_damping_ratio", self.pendulum_damping_ratio),
            ("sway_sensor_period_s", self.sway_sensor_period_s),
            ("sway_sensor_latency_s", self.sway_sensor_latency_s),
            ("sway_sensor_noise_m", self.sway_sensor_noise_m),
        ];
        for (name, v) in finite {
            check(v.is_finite(), name, "must be finite")?;
        }
        check(self.rope_length_m > 0.0, "rope_length_m", "must be > 0")?;
        check(
            self.sway_sensor_period_s == 0.0 || (0.005..=1.0).contains(&self.sway_sensor_period_s),
            "sway_sensor_period_s",
            "must be 0 (no sensor) or in [0.005, 1] s",
        )?;
        check(
            (0.0..=1.0).contains(&self.sway_sensor_latency_s),
            "sway_sensor_latency_s",
            "must be in [0, 1] s",
        )?;
        check(
            (0.0..=0.1).contains(&self.sway_sensor_noise_m),
            "sway_sensor_noise_m",
            "must be in [0, 0.1] m",
        )?;
        check(
            self.drive_sign == 1.0 || self.drive_sign == -1.0,
            "drive_sign",
            "must be 1 or -1",
        )?;
        check(self.trolley_mass_kg > 0.0, "trolley_mass_kg", "must be > 0")?;
        check(self.load_mass_kg >= 0.0, "load_mass_kg", "must be ≥ 0")?;
        check(
            (0.0..=2.0).contains(&self.dead_time_s),
            "dead_time_s",
            "must be in [0, 2]",
        )?;
        check(self.ramp_limit_mps2 > 0.0, "ramp_limit_mps2", "must be > 0")?;
        check(
            (0.0..=5.0).contains(&self.lag_time_constant_s),
            "lag_time_constant_s",
            "must be in [0, 5]",
        )?;
        check(
            (0.0..0.5).contains(&self.load_slip_fraction),
            "load_slip_fraction",
            "must be in [0, 0.5)",
        )?;
        check(
            self.chatter_below_mps >= 0.0,
            "chatter_below_mps",
            "must be ≥ 0",
        )?;
        check(
            self.chatter_amplitude_mps >= 0.0,
            "chatter_amplitude_mps",
            "must be ≥ 0",
        )?;
        check(
            self.chatter_frequency_hz > 0.0,
            "chatter_frequency_hz",
            "must be > 0",
        )?;
        check(
            self.brake_engage_speed_mps > 0.0,
            "brake_engage_speed_mps",
            "must be > 0",
        )?;
        check(
            self.brake_slide_max_m >= 0.0,
            "brake_slide_max_m",
            "must be ≥ 0",
        )?;
        check(
            self.brake_decel_max_mps2 > 0.0,
            "brake_decel_max_mps2",
            "must be > 0",
        )?;
        check(
            (0.0..0.5).contains(&self.wheel_slip_fraction),
            "wheel_slip_fraction",
            "must be in [0, 0.5)",
        )?;
        check(
            self.laser_resolution_m >= 0.0,
            "laser_resolution_m",
            "must be ≥ 0",
        )?;
        check(
            self.laser_noise_sigma_m >= 0.0,
            "laser_noise_sigma_m",
            "must be ≥ 0",
        )?;
        check(
            (1.0..=100_000.0).contains(&self.laser_rate_hz),
            "laser_rate_hz",
            "must be in [1, 100000]",
        )?;
        check(
            self.max_substep_s > 0.0 && self.max_substep_s <= 1e-3,
            "max_substep_s",
            "must be in (0, 0.001]",
        )?;
        check(
            self.initial_sway_rad.abs() < 1.5,
            "initial_sway_rad",
            "must be within ±1.5 rad",
        )?;
        check(
            (0.0..=1.0).contains(&self.pendulum_damping_ratio),
            "pendulum_damping_ratio",
            "must be in [0, 1]",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_and_ideal_validate() {
        assert_eq!(PlantParams::default().validate(), Ok(()));
        assert_eq!(PlantParams::ideal(4.0).validate(), Ok(()));
    }

    #[test]
    fn bad_values_are_refused() {
        let p = PlantParams {
            rope_length_m: 0.0,
            ..PlantParams::default()
        };
        assert!(matches!(
            p.validate(),
            Err(PlantError::InvalidParam {
                name: "rope_length_m",
                ..
            })
        ));
        let p = PlantParams {
            laser_noise_sigma_m: f64::NAN,
            ..PlantParams::default()
        };
        assert!(p.validate().is_err());
        let p = PlantParams {
            max_substep_s: 0.01,
            ..PlantParams::default()
        };
        assert!(p.validate().is_err());
    }

    #[test]
    fn serde_refuses_unknown_keys_and_fills_defaults() {
        let p: PlantParams = toml::from_str("dead_time_s = 0.2").expect("parse");
        assert_eq!(p.dead_time_s, 0.2);
        assert_eq!(p.rope_length_m, 4.0);
        assert!(toml::from_str::<PlantParams>("bogus = 1").is_err());
    }
}
