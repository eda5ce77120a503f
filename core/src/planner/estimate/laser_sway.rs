//! [`LaserSway`]: the sway the trolley's *measured* motion gave the load, from laser
//! positions alone (no sway sensor).
//!
//! The load hangs at `y = x + l·θ`; linearised, `ÿ = ω²·(x − y)`: the load is an
//! undamped oscillator driven by the trolley *position*, so no differentiation of the
//! laser is needed. Between two fresh samples `x` is taken as linear, and the step is
//! integrated in closed form (the relative offset `z = y − x` turns freely at ω; the
//! slope enters `ż`). The load starts at rest under the trolley.
//!
//! The sway is then `θ = (y − x)/l`, `θ̇ = (ẏ − ẋ)/l` with `x`, `ẋ` the caller's
//! smoothed trolley position and speed at the last sample (a cruise line fit): the
//! raw last sample would put its noise straight into θ. The laser's noise itself
//! drives the oscillator only weakly: σ = 0.5 mm at 100 Hz moves `ẏ` by about
//! `ω²·σ·√N·h` ≈ 1 mm/s after 4 s at rope 1 m (0.02°).
//!
//! What it is for: the difference between this and the planner's model (driven by
//! the reference) is the sway the drive's departures from the reference made —
//! chatter, a ramp limit, slip — which the model cannot know.

/// The load's pendulum state seen from the laser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserSway {
    omega_radps: f64,
    rope_length_m: f64,
    /// Last fresh sample `(t_s, x_m)`.
    last: (f64, f64),
    /// Slope of the last piece, m/s.
    slope_mps: f64,
    /// Load position and speed at `last.0`.
    y_m: f64,
    y_rate_mps: f64,
}

/// The sway at one instant: angle (rad) and rate (rad/s), load ahead of the trolley
/// positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwayState {
    pub at_s: f64,
    pub theta_rad: f64,
    pub rate_radps: f64,
}

impl SwayState {
    /// Amplitude of the free swing, rad.
    pub fn amplitude_rad(&self, omega_radps: f64) -> f64 {
        self.theta_rad.hypot(self.rate_radps / omega_radps)
    }
}

impl LaserSway {
    /// A load at rest under the trolley at `x_m`, time `t_s`, on a rope of
    /// `rope_length_m` swinging at `omega_radps` (`√(g/l)`, the caller's); `None`
    /// unless both are positive and finite and the sample is finite.
    pub fn at_rest(rope_length_m: f64, omega_radps: f64, t_s: f64, x_m: f64) -> Option<Self> {
        let ok = rope_length_m.is_finite() && rope_length_m > 0.0;
        let ok = ok && omega_radps.is_finite() && omega_radps > 0.0;
        if !(ok && t_s.is_finite() && x_m.is_finite()) {
            return None;
        }
        Some(Self {
            omega_radps,
            rope_length_m,
            last: (t_s, x_m),
            slope_mps: 0.0,
            y_m: x_m,
            y_rate_mps: 0.0,
        })
    }

    /// A trolley at rest at `x_m`, time `t_s`, under a load swinging at `theta_rad`,
    /// `rate_radps` (a move that starts from a swinging load); `None` as
    /// [`Self::at_rest`] or for a non-finite swing.
    pub fn swinging(
        rope_length_m: f64,
        omega_radps: f64,
        t_s: f64,
        x_m: f64,
        theta_rad: f64,
        rate_radps: f64,
    ) -> Option<Self> {
        let mut s = Self::at_rest(rope_length_m, omega_radps, t_s, x_m)?;
        if !(theta_rad.is_finite() && rate_radps.is_finite()) {
            return None;
        }
        s.y_m = x_m + rope_length_m * theta_rad;
        s.y_rate_mps = rope_length_m * rate_radps;
        Some(s)
    }

    pub fn omega_radps(&self) -> f64 {
        self.omega_radps
    }

    /// Time of the last sample taken, s.
    pub fn last_s(&self) -> f64 {
        self.last.0
    }

    /// Take a fresh laser sample. Samples not after the last one, or not finite,
    /// are ignored (the caller's fresh-sample rule decides what is new).
    pub fn add(&mut self, t_s: f64, x_m: f64) {
        let h = t_s - self.last.0;
        if !(h > 0.0 && h.is_finite() && x_m.is_finite()) {
            return;
        }
        let (x0, w) = (self.last.1, self.omega_radps);
        let v = (x_m - x0) / h;
        let (z0, zr0) = (self.y_m - x0, self.y_rate_mps - v);
        let (s, c) = (w * h).sin_cos();
        let z1 = z0 * c + zr0 / w * s;
        let zr1 = -z0 * w * s + zr0 * c;
        self.y_m = z1 + x_m;
        self.y_rate_mps = zr1 + v;
        self.last = (t_s, x_m);
        self.slope_mps = v;
    }

    /// The sway at the last sample, with the trolley there at `x_m` moving at
    /// `v_mps` (smoothed by the caller).
    pub fn state(&self, x_m: f64, v_mps: f64) -> SwayState {
        SwayState {
            at_s: self.last.0,
            theta_rad: (self.y_m - x_m) / self.rope_length_m,
            rate_radps: (self.y_rate_mps - v_mps) / self.rope_length_m,
        }
    }

    /// The sway at the last sample taking the raw sample and the last piece's slope
    /// as the trolley's state (noisy; for noise-free inputs and tests).
    pub fn raw_state(&self) -> SwayState {
        self.state(self.last.1, self.slope_mps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn omega(l: f64) -> f64 {
        (G / l).sqrt()
    }

    /// Trolley motion with an acceleration profile, the laser sampled every `h`;
    /// beside it the reference pendulum `θ'' = −ω²θ − a/l` (fine Euler–Cromer steps):
    /// `(observer, θ, θ̇)`.
    fn drive(a: impl Fn(f64) -> f64, l: f64, t_end: f64, h: f64) -> (LaserSway, f64, f64) {
        let w = omega(l);
        let mut obs = LaserSway::at_rest(l, w, 0.0, 2.0).unwrap();
        let (mut x, mut v, mut t) = (2.0, 0.0, 0.0);
        let (mut th, mut thr) = (0.0, 0.0);
        let sub = 200;
        while t < t_end - 1e-12 {
            for _ in 0..sub {
                let dt = h / sub as f64;
                let acc = a(t);
                x += v * dt + 0.5 * acc * dt * dt;
                v += acc * dt;
                thr += (-w * w * th - acc / l) * dt;
                th += thr * dt;
                t += dt;
            }
            obs.add(t, x);
        }
        (obs, th, thr)
    }

    #[test]
    fn matches_the_reference_driven_pendulum_on_a_clean_laser() {
        // A ramp that is not one period long leaves a swing; both must agree.
        let l = 1.0;
        let (obs, th, thr) = drive(|t| if t < 1.3 { 0.5 } else { 0.0 }, l, 4.0, 0.01);
        let v = 0.5 * 1.3;
        let st = obs.state(obs.last.1, v);
        assert!((st.theta_rad - th).abs() < 2e-4, "{st:?} {th} {thr}");
        assert!((st.rate_radps - thr).abs() < 6e-4, "{st:?} {th} {thr}");
        assert!(th.hypot(thr / omega(l)) > 0.01);
    }

    #[test]
    fn a_one_period_ramp_leaves_no_swing() {
        let l = 4.0;
        let t1 = std::f64::consts::TAU / omega(l);
        let (obs, _, _) = drive(|t| if t < t1 { 0.25 } else { 0.0 }, l, t1 + 1.5, 0.01);
        let st = obs.state(obs.last.1, 0.25 * t1);
        assert!(st.amplitude_rad(obs.omega_radps()) < 3e-4, "{st:?}");
    }

    #[test]
    fn laser_noise_moves_the_estimate_little() {
        // A fixed-seed LCG: uniform in [−1, 1).
        let mut seed: u64 = 7;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let l = 1.0;
        let mut obs = LaserSway::at_rest(l, omega(l), 0.0, 0.0).unwrap();
        for j in 1..=400 {
            obs.add(j as f64 * 0.01, uniform() * 0.0009);
        }
        let st = obs.state(0.0, 0.0);
        // ≤ 0.05° from ±0.9 mm of uniform noise over 4 s.
        assert!(
            st.amplitude_rad(obs.omega_radps()) < 0.05f64.to_radians(),
            "{st:?}"
        );
    }

    #[test]
    fn bad_inputs_change_nothing() {
        assert!(LaserSway::at_rest(0.0, 1.0, 0.0, 0.0).is_none());
        assert!(LaserSway::at_rest(1.0, 0.0, 0.0, 0.0).is_none());
        assert!(LaserSway::at_rest(1.0, 3.0, f64::NAN, 0.0).is_none());
        let mut obs = LaserSway::at_rest(1.0, 3.0, 1.0, 0.0).unwrap();
        let before = obs;
        obs.add(1.0, 0.1);
        obs.add(0.5, 0.1);
        obs.add(2.0, f64::NAN);
        assert_eq!(obs, before);
    }
}
