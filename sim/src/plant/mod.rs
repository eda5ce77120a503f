//! Simulated crane axis: trolley drive, load pendulum and laser rangefinder.
//!
//! Pure, seeded and reproducible (no I/O, no clocks): the same [`PlantParams`] and the
//! same sequence of `step` calls give bit-identical results. Used by the closed-loop
//! [`crate::runner`], by commissioning (measured braking table, dead time) and by
//! crane-sim.
//!
//! # Layout
//! - [`params`]: [`PlantParams`], presets and validation.
//! - [`pendulum`]: eq. (2) with the trolley acceleration as input; period, energy.
//! - `drive`: dead time, slip, chatter, ramp generator, lag, mechanical brake.
//! - `laser`: 500 Hz sampling, noise, 0.1 mm quantisation, hold.
//! - [`commissioning`]: what an engineer measures on the crane to configure the planner.

pub mod commissioning;
mod drive;
mod laser;
pub mod params;
pub mod pendulum;
mod sway_sensor;

pub use params::PlantParams;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use drive::{ramp_at, Drive, DriveMode};
use laser::Laser;
use sway_sensor::SwaySensor;

/// Why a plant could not be built or changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlantError {
    #[error("invalid plant parameter `{name}`: {why}")]
    InvalidParam {
        name: &'static str,
        why: &'static str,
    },
}

/// Integrated state: trolley position and speed, sway angle and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    x_m: f64,
    v_mps: f64,
    theta_rad: f64,
    rate_radps: f64,
}

/// One simulated crane axis.
#[derive(Debug, Clone)]
pub struct Plant {
    p: PlantParams,
    rng: ChaCha8Rng,
    time_s: f64,
    rope_length_m: f64,
    /// Hoisting in progress: (rope length to reach, signed rope speed m/s).
    hoist: Option<(f64, f64)>,
    s: State,
    encoder_m: f64,
    drive: Drive,
    laser: Laser,
    /// Last trolley acceleration and sway acceleration (force diagnostic).
    last_accel_mps2: f64,
    last_sway_accel_radps2: f64,
    /// The sway sensor, when the parameters give it a period.
    sway_sensor: Option<SwaySensor>,
    /// A gust on the load: horizontal acceleration (m/s², + towards larger positions)
    /// until a time.
    gust: Option<(f64, f64)>,
}

impl Plant {
    /// Build a plant at rest (brake held) at `initial_position_m`.
    pub fn new(params: PlantParams) -> Result<Self, PlantError> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        let mut laser = Laser::new(
            params.laser_rate_hz,
            params.laser_resolution_m,
            params.laser_noise_sigma_m,
        );
        laser.sample(params.initial_position_m, &mut rng);
        Ok(Self {
            rng,
            time_s: 0.0,
            rope_length_m: params.rope_length_m,
            hoist: None,
            s: State {
                x_m: params.initial_position_m,
                v_mps: 0.0,
                theta_rad: params.initial_sway_rad,
                rate_radps: 0.0,
            },
            encoder_m: params.initial_position_m,
            drive: Drive::new(&params),
            laser,
            last_accel_mps2: 0.0,
            last_sway_accel_radps2: 0.0,
            sway_sensor: (params.sway_sensor_period_s > 0.0).then(|| {
                SwaySensor::new(
                    params.sway_sensor_period_s,
                    params.sway_sensor_latency_s,
                    params.sway_sensor_noise_m,
                )
            }),
            gust: None,
            p: params,
        })
    }

    /// The parameters this plant was built with.
    pub fn params(&self) -> &PlantParams {
        &self.p
    }

    /// Advance simulated time by `dt_s` with `speed_ref_mps` held as the drive reference.
    ///
    /// A non-finite reference is taken as 0 (what a drive does with a lost reference);
    /// a non-positive or non-finite `dt_s` does nothing.
    pub fn step(&mut self, dt_s: f64, speed_ref_mps: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let speed_ref = if speed_ref_mps.is_finite() {
            speed_ref_mps * self.params().drive_sign
        } else {
            0.0
        };
        self.drive.push_reference(self.time_s, speed_ref);
        let end_s = self.time_s + dt_s;
        // Substeps end exactly on laser sample instants so the laser sees the state
        // at its own sampling time.
        while end_s - self.time_s > 1e-12 {
            let to_sample = self.laser.next_sample_s() - self.time_s;
            let mut h = self.p.max_substep_s.min(end_s - self.time_s);
            if to_sample > 1e-12 {
                h = h.min(to_sample);
            }
            // The hoist stops exactly on a substep boundary.
            if let Some((to_m, speed)) = self.hoist {
                let left_s = (to_m - self.rope_length_m) / speed;
                if left_s > 1e-12 {
                    h = h.min(left_s);
                }
            }
            self.substep(h);
            self.end_hoist_if_done();
            if let Some(sensor) = self.sway_sensor.as_mut() {
                let offset_m = self.rope_length_m * self.s.theta_rad.sin();
                sensor.advance(self.time_s, offset_m, &mut self.rng);
            }
            if self.gust.is_some_and(|(_, until)| self.time_s >= until) {
                self.gust = None;
            }
            if self.laser.next_sample_s() - self.time_s <= 1e-9 {
                self.laser.sample(self.s.x_m, &mut self.rng);
            }
        }
    }

    fn substep(&mut self, h: f64) {
        let dref = self.drive.delayed_reference(self.time_s);
        self.drive.update_mode(&self.p, dref, &mut self.rng);
        let x0 = self.s.x_m;
        match self.drive.mode {
            DriveMode::Running => {
                let target = self
                    .drive
                    .ramp_target_mps(&self.p, self.time_s, dref, &mut self.rng);
                let r0 = self.drive.ramp_out_mps;
                // RK4 cannot see a kink inside a substep: split where the ramp ends.
                let t_reach = (target - r0).abs() / self.p.ramp_limit_mps2;
                if t_reach > 0.0 && t_reach < h {
                    self.run_segment(t_reach, r0, target);
                    self.run_segment(h - t_reach, target, target);
                } else {
                    self.run_segment(h, r0, target);
                }
                self.encoder_m += (self.s.x_m - x0) * (1.0 + self.p.wheel_slip_fraction);
            }
            DriveMode::Sliding { decel_mps2 } => {
                let dir = self.s.v_mps.signum();
                let t_stop = self.s.v_mps.abs() / decel_mps2;
                let a = -dir * decel_mps2;
                if t_stop <= h {
                    self.integrate(t_stop, |_, st| (st.v_mps, a));
                    self.s.v_mps = 0.0;
                    self.drive.mode = DriveMode::Held;
                    self.integrate(h - t_stop, |_, _| (0.0, 0.0));
                } else {
                    self.integrate(h, |_, st| (st.v_mps, a));
                }
                // Locked wheels slide on the rail: the encoder does not count.
            }
            DriveMode::Held => {
                self.integrate(h, |_, _| (0.0, 0.0));
                self.s.v_mps = 0.0;
            }
        }
        self.drive.speed_mps = self.s.v_mps;
    }

    /// Drive-running segment of length `h` whose ramp output starts at `r0` and moves
    /// towards `target` without reaching it before the end (or is already there).
    fn run_segment(&mut self, h: f64, r0: f64, target: f64) {
        let ramp = self.p.ramp_limit_mps2;
        let tau = self.p.lag_time_constant_s;
        if tau > 0.0 {
            self.integrate(h, |s, st| {
                (st.v_mps, (ramp_at(r0, target, ramp, s) - st.v_mps) / tau)
            });
        } else {
            // Within a segment the ramp slope is constant (the kink is a segment end).
            let slope = if target != r0 {
                ramp.copysign(target - r0)
            } else {
                0.0
            };
            self.integrate(h, |s, _| (ramp_at(r0, target, ramp, s), slope));
            self.s.v_mps = ramp_at(r0, target, ramp, h);
        }
        self.drive.ramp_out_mps = ramp_at(r0, target, ramp, h);
    }

    /// Snap to the hoist's end once reached (substeps end there).
    fn end_hoist_if_done(&mut self) {
        if let Some((to_m, speed)) = self.hoist {
            if (to_m - self.rope_length_m) * speed <= 1e-9 {
                self.rope_length_m = to_m;
                self.hoist = None;
            }
        }
    }

    /// RK4 over `h` with `kin(s, state) -> (trolley speed, trolley accel)`.
    fn integrate(&mut self, h: f64, kin: impl Fn(f64, &State) -> (f64, f64)) {
        if h <= 0.0 {
            return;
        }
        let l0 = self.rope_length_m;
        let ldot = self.rope_speed_mps();
        let zeta = self.p.pendulum_damping_ratio;
        // A gust accelerating the load is, to the pendulum, the trolley accelerating
        // the other way.
        let gust = self.gust.map_or(0.0, |(g, _)| g);
        let deriv = |s: f64, st: &State| -> (State, f64) {
            let (v, a) = kin(s, st);
            let l = l0 + ldot * s;
            let th_acc = pendulum::angular_accel_hoisting_radps2(
                st.theta_rad,
                st.rate_radps,
                a - gust,
                l,
                ldot,
                zeta,
            );
            (
                State {
                    x_m: v,
                    v_mps: a,
                    theta_rad: st.rate_radps,
                    rate_radps: th_acc,
                },
                a,
            )
        };
        let add = |st: &State, k: &State, f: f64| State {
            x_m: st.x_m + f * k.x_m,
            v_mps: st.v_mps + f * k.v_mps,
            theta_rad: st.theta_rad + f * k.theta_rad,
            rate_radps: st.rate_radps + f * k.rate_radps,
        };
        let s0 = self.s;
        let (k1, a1) = deriv(0.0, &s0);
        let (k2, _) = deriv(0.5 * h, &add(&s0, &k1, 0.5 * h));
        let (k3, _) = deriv(0.5 * h, &add(&s0, &k2, 0.5 * h));
        let (k4, _) = deriv(h, &add(&s0, &k3, h));
        let comb = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) * h / 6.0;
        self.s = State {
            x_m: s0.x_m + comb(k1.x_m, k2.x_m, k3.x_m, k4.x_m),
            v_mps: s0.v_mps + comb(k1.v_mps, k2.v_mps, k3.v_mps, k4.v_mps),
            theta_rad: s0.theta_rad + comb(k1.theta_rad, k2.theta_rad, k3.theta_rad, k4.theta_rad),
            rate_radps: s0.rate_radps
                + comb(k1.rate_radps, k2.rate_radps, k3.rate_radps, k4.rate_radps),
        };
        self.last_accel_mps2 = a1;
        self.last_sway_accel_radps2 = k1.rate_radps;
        self.rope_length_m = l0 + ldot * h;
        self.time_s += h;
    }

    /// Simulated time since construction, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    /// What the PLC reads: the last laser sample (noisy, quantised, held), m.
    pub fn laser_position_m(&self) -> f64 {
        self.laser.value_m()
    }
    /// Number of laser samples taken so far (including the one at t = 0).
    pub fn laser_samples(&self) -> u64 {
        self.laser.samples()
    }
    /// The true trolley position, m.
    pub fn true_position_m(&self) -> f64 {
        self.s.x_m
    }
    /// The wheel encoder (drifts by wheel slip), m.
    pub fn encoder_position_m(&self) -> f64 {
        self.encoder_m
    }
    /// True trolley speed, m/s.
    pub fn trolley_speed_mps(&self) -> f64 {
        self.s.v_mps
    }
    /// Trolley acceleration at the start of the last substep, m/s².
    pub fn trolley_accel_mps2(&self) -> f64 {
        self.last_accel_mps2
    }
    /// Drive force from eq. (1) at the start of the last substep, N.
    pub fn drive_force_n(&self) -> f64 {
        pendulum::drive_force_n(
            self.p.trolley_mass_kg,
            self.p.load_mass_kg,
            self.rope_length_m,
            self.last_accel_mps2,
            self.s.theta_rad,
            self.s.rate_radps,
            self.last_sway_accel_radps2,
        )
    }
    /// Sway angle θ, rad (+ when the load trails behind a trolley moving to −).
    pub fn sway_rad(&self) -> f64 {
        self.s.theta_rad
    }
    /// Sway rate θ', rad/s.
    pub fn sway_rate_radps(&self) -> f64 {
        self.s.rate_radps
    }
    /// Current rope length, m.
    pub fn rope_length_m(&self) -> f64 {
        self.rope_length_m
    }
    /// Set the rope length at once (takes effect from the next substep; a hoisting in
    /// progress ends). An instant change adds no `2 l' θ'` impulse: use [`Self::hoist_to`]
    /// for a rope that changes while the load swings.
    pub fn set_rope_length_m(&mut self, rope_length_m: f64) -> Result<(), PlantError> {
        check_rope_length(rope_length_m)?;
        self.rope_length_m = rope_length_m;
        self.hoist = None;
        Ok(())
    }
    /// Start hoisting towards `rope_length_m` at `speed_mps` (> 0, the magnitude; the
    /// sign follows the direction): the rope changes continuously over the following
    /// steps with the `2 l' θ'` term in the pendulum, and stops at the new length.
    pub fn hoist_to(&mut self, rope_length_m: f64, speed_mps: f64) -> Result<(), PlantError> {
        check_rope_length(rope_length_m)?;
        if !(speed_mps.is_finite() && speed_mps > 0.0) {
            return Err(PlantError::InvalidParam {
                name: "hoist_speed_mps",
                why: "must be finite and > 0",
            });
        }
        let d = rope_length_m - self.rope_length_m;
        self.hoist = (d != 0.0).then_some((rope_length_m, speed_mps.copysign(d)));
        Ok(())
    }
    /// Rope speed, m/s (+ paying out, lengthening; 0 when not hoisting).
    pub fn rope_speed_mps(&self) -> f64 {
        self.hoist.map_or(0.0, |(_, v)| v)
    }
    /// What the PLC reads from the sway sensor: the load's offset from below the
    /// trolley (m, NaN = no valid reading) and the sample counter; `None` without one.
    pub fn sway_sensor(&self) -> Option<(f64, u16)> {
        self.sway_sensor.as_ref().map(SwaySensor::reading)
    }
    /// Fault injection: the sway sensor's counter stops (the value holds) until `t_s`.
    pub fn freeze_sway_sensor_until(&mut self, t_s: f64) {
        if let Some(s) = self.sway_sensor.as_mut() {
            s.freeze_until(t_s);
        }
    }
    /// Fault injection: the sway sensor reads NaN until `t_s`.
    pub fn sway_sensor_nan_until(&mut self, t_s: f64) {
        if let Some(s) = self.sway_sensor.as_mut() {
            s.nan_until(t_s);
        }
    }
    /// A gust: the load is pushed with `accel_mps2` (+ towards larger positions) for
    /// `duration_s` from now.
    pub fn gust(&mut self, accel_mps2: f64, duration_s: f64) {
        if accel_mps2.is_finite() && duration_s.is_finite() && duration_s > 0.0 {
            self.gust = Some((accel_mps2, self.time_s + duration_s));
        }
    }
    /// Residual sway amplitude sqrt(θ² + (θ'/ω)²), rad: the swing the load keeps once
    /// the trolley is still.
    pub fn residual_sway_rad(&self) -> f64 {
        let omega = pendulum::natural_frequency_radps(self.rope_length_m);
        self.s.theta_rad.hypot(self.s.rate_radps / omega)
    }
    /// True when the brake holds the trolley.
    pub fn brake_held(&self) -> bool {
        self.drive.mode == DriveMode::Held
    }
    /// True when the trolley is not moving (brake held, or speed exactly 0).
    pub fn at_standstill(&self) -> bool {
        self.brake_held() || self.s.v_mps == 0.0
    }
}

fn check_rope_length(rope_length_m: f64) -> Result<(), PlantError> {
    if rope_length_m.is_finite() && rope_length_m > 0.0 {
        Ok(())
    } else {
        Err(PlantError::InvalidParam {
            name: "rope_length_m",
            why: "must be finite and > 0",
        })
    }
}

#[cfg(test)]
mod tests;
