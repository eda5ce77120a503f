//! VFD + asynchronous motor + mechanical brake, as seen from the trolley velocity.
//!
//! Chain: reference → dead time (delay line) → slip scaling (+ chatter inside the low-speed
//! band) → ramp generator (rate limit) → first-order lag → trolley speed. At standstill
//! the mechanical brake engages and the trolley slides a small random distance.
//! Everything is symmetric in the sign of the reference.

use std::collections::VecDeque;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::PlantParams;

/// Longest slide after the brake engages, s.
const MAX_SLIDE_S: f64 = 0.5;

/// What the wheels are doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum DriveMode {
    /// The VFD drives the trolley.
    Running,
    /// The brake has engaged and the trolley slides to a stop at a constant deceleration.
    Sliding { decel_mps2: f64 },
    /// Brake holding, trolley at rest.
    Held,
}

#[derive(Debug, Clone)]
pub(crate) struct Drive {
    dead_time_s: f64,
    /// (time applied, reference) — the reference in force from that time on.
    delay_line: VecDeque<(f64, f64)>,
    /// Output of the ramp generator, m/s.
    pub(crate) ramp_out_mps: f64,
    /// Trolley speed (lag state), m/s.
    pub(crate) speed_mps: f64,
    pub(crate) mode: DriveMode,
    /// Active chatter (amplitude, phase) while the reference is inside the band.
    chatter: Option<(f64, f64)>,
}

impl Drive {
    pub(crate) fn new(p: &PlantParams) -> Self {
        let mut delay_line = VecDeque::new();
        delay_line.push_back((f64::NEG_INFINITY, 0.0));
        Self {
            dead_time_s: p.dead_time_s,
            delay_line,
            ramp_out_mps: 0.0,
            speed_mps: 0.0,
            mode: DriveMode::Held,
            chatter: None,
        }
    }

    /// Record a reference applied from `now_s` on.
    pub(crate) fn push_reference(&mut self, now_s: f64, speed_ref_mps: f64) {
        if let Some(&(_, last)) = self.delay_line.back() {
            if last == speed_ref_mps {
                return;
            }
        }
        self.delay_line.push_back((now_s, speed_ref_mps));
    }

    /// The reference the drive reacts to at `now_s` (the one sent `dead_time_s` ago).
    /// Drops entries that can no longer matter.
    pub(crate) fn delayed_reference(&mut self, now_s: f64) -> f64 {
        let seen_s = now_s - self.dead_time_s + 1e-12;
        while self.delay_line.len() > 1 && self.delay_line.get(1).is_some_and(|e| e.0 <= seen_s) {
            self.delay_line.pop_front();
        }
        self.delay_line.front().map_or(0.0, |e| e.1)
    }

    /// Ramp-generator target for this substep: reference less load slip, plus the
    /// low-speed fluctuation while |reference| is inside the chatter band.
    pub(crate) fn ramp_target_mps(
        &mut self,
        p: &PlantParams,
        now_s: f64,
        delayed_ref_mps: f64,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let base = delayed_ref_mps * (1.0 - p.load_slip_fraction);
        let in_band = delayed_ref_mps != 0.0 && delayed_ref_mps.abs() < p.chatter_below_mps;
        if !in_band || p.chatter_amplitude_mps <= 0.0 {
            self.chatter = None;
            return base;
        }
        // Stick-slip: the speed fluctuates between about 0 and twice the reference,
        // never reversing, by at most the configured amplitude.
        let (drawn_amp, phase) = *self.chatter.get_or_insert_with(|| {
            let amp = p.chatter_amplitude_mps * rng.random_range(0.5..=1.0);
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            (amp, phase)
        });
        let amp = drawn_amp.min(base.abs());
        base + amp * (std::f64::consts::TAU * p.chatter_frequency_hz * now_s + phase).sin()
    }

    /// Decide brake engagement / release at the start of a substep.
    pub(crate) fn update_mode(
        &mut self,
        p: &PlantParams,
        delayed_ref_mps: f64,
        rng: &mut ChaCha8Rng,
    ) {
        match self.mode {
            DriveMode::Held | DriveMode::Sliding { .. } if delayed_ref_mps != 0.0 => {
                // Brake released: the ramp continues from the current speed.
                self.ramp_out_mps = self.speed_mps;
                self.mode = DriveMode::Running;
            }
            DriveMode::Running
                if delayed_ref_mps == 0.0
                    && self.speed_mps.abs() < p.brake_engage_speed_mps
                    && self.ramp_out_mps.abs() < p.brake_engage_speed_mps =>
            {
                let v = self.speed_mps.abs();
                if v == 0.0 {
                    self.mode = DriveMode::Held;
                    self.ramp_out_mps = 0.0;
                    return;
                }
                let slide_m = if p.brake_slide_max_m > 0.0 {
                    rng.random_range(0.0..=p.brake_slide_max_m)
                } else {
                    0.0
                };
                // A brake that engages at a crawl stops it within MAX_SLIDE_S (it does
                // not creep the whole drawn slide at micrometres per second).
                let decel = if slide_m > 0.0 {
                    (v * v / (2.0 * slide_m))
                        .max(v / MAX_SLIDE_S)
                        .min(p.brake_decel_max_mps2)
                } else {
                    p.brake_decel_max_mps2
                };
                self.ramp_out_mps = 0.0;
                self.mode = DriveMode::Sliding { decel_mps2: decel };
            }
            _ => {}
        }
    }
}

/// Ramp-generator output `s` seconds into a substep that started at `r0` towards `target`.
pub(crate) fn ramp_at(r0_mps: f64, target_mps: f64, ramp_limit_mps2: f64, s: f64) -> f64 {
    let step = ramp_limit_mps2 * s;
    r0_mps + (target_mps - r0_mps).clamp(-step, step)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_returns_old_reference() {
        let p = PlantParams::default();
        let mut d = Drive::new(&p);
        d.push_reference(0.0, 0.5);
        assert_eq!(d.delayed_reference(0.1), 0.0);
        assert_eq!(d.delayed_reference(0.15), 0.5);
        d.push_reference(1.0, -0.2);
        assert_eq!(d.delayed_reference(1.1), 0.5);
        assert_eq!(d.delayed_reference(1.2), -0.2);
    }

    #[test]
    fn ramp_is_rate_limited_and_symmetric() {
        assert!((ramp_at(0.0, 1.0, 0.5, 0.1) - 0.05).abs() < 1e-12);
        assert!((ramp_at(0.0, -1.0, 0.5, 0.1) + 0.05).abs() < 1e-12);
        assert_eq!(ramp_at(0.0, 0.01, 0.5, 0.1), 0.01);
    }
}
