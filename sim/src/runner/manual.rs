//! Closed-loop manual-mode runs: a scripted joystick through a [`Joystick`] against the
//! simulated [`Plant`], in simulated time (pure, like [`super::run_move`]).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{validate, Hoist, HoistStart, RunError, RunOptions};
use crate::plant::Plant;
use crane_core::planner::manual::Joystick;

/// A scripted joystick: `(from s, request m/s)` in time order, each held until the
/// next; the request is 0 before the first and after `end_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct JoystickScript {
    pub steps: Vec<(f64, f64)>,
    /// The operator lets go here, s.
    pub end_s: f64,
}

impl JoystickScript {
    /// The request at `t_s` after the run's start.
    pub fn request_at(&self, t_s: f64) -> f64 {
        if t_s >= self.end_s {
            return 0.0;
        }
        self.steps
            .iter()
            .take_while(|(from, _)| *from <= t_s)
            .last()
            .map_or(0.0, |s| s.1)
    }
}

/// One cycle of a manual run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManualTraceRow {
    pub t_s: f64,
    /// The operator's request, m/s.
    pub request_mps: f64,
    /// The speed reference sent to the drive, m/s.
    pub speed_ref_mps: f64,
    pub speed_mps: f64,
    pub position_m: f64,
    pub rope_length_m: f64,
    /// True sway angle, degrees.
    pub sway_deg: f64,
    pub limited: bool,
}

/// What a manual run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ManualRunResult {
    /// True position at the end, m.
    pub final_position_m: f64,
    /// Largest true position seen, m.
    pub max_position_m: f64,
    /// Residual sway amplitude after standstill + settle, degrees.
    pub residual_sway_deg: f64,
    /// Largest |θ| while the reference was non-zero, degrees.
    pub max_sway_moving_deg: f64,
    /// From the release (script end) to standstill, s; `None` when not stopped.
    pub stop_time_s: Option<f64>,
    pub trace: Option<Vec<ManualTraceRow>>,
}

/// Run `script` through `joystick` on `plant` until `script.end_s`, then until the axis
/// stands still (or `opts.timeout_s`), then `opts.settle_s` more. `opts.hoist` with
/// [`HoistStart::AfterS`] hoists during the run (a stage trigger never fires here).
pub fn run_manual(
    joystick: &mut Joystick,
    plant: &mut Plant,
    script: &JoystickScript,
    opts: &RunOptions,
) -> Result<ManualRunResult, RunError> {
    validate(opts)?;
    if !(script.end_s.is_finite() && script.end_s >= 0.0)
        || script
            .steps
            .iter()
            .any(|s| !(s.0.is_finite() && s.1.is_finite()))
    {
        return Err(RunError::BadOption("script"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.jitter_seed);
    let t_start = plant.time_s();
    let mut hoist: Option<Hoist> = opts.hoist;
    let mut trace = opts.record_trace.then(Vec::new);
    let (mut max_pos, mut max_moving) = (plant.true_position_m(), 0.0f64);
    let mut stopped_at = None;
    let mut settle_from = None;
    // Arm the follower: the PLC's first reading is the joystick at rest.
    joystick.step(
        t_start,
        0.0,
        plant.laser_position_m(),
        plant.rope_length_m(),
    );
    loop {
        let now = plant.time_s();
        let t = now - t_start;
        if let Some(h) = hoist {
            if matches!(h.start, HoistStart::AfterS(s) if t >= s) {
                let _ = plant.hoist_to(h.to_m, h.speed_mps);
                hoist = None;
            }
        }
        let request = script.request_at(t);
        let out = joystick.step(
            now,
            request,
            plant.laser_position_m(),
            plant.rope_length_m(),
        );
        if let Some(rows) = trace.as_mut() {
            rows.push(ManualTraceRow {
                t_s: t,
                request_mps: request,
                speed_ref_mps: out.speed_ref_mps,
                speed_mps: plant.trolley_speed_mps(),
                position_m: plant.true_position_m(),
                rope_length_m: plant.rope_length_m(),
                sway_deg: plant.sway_rad().to_degrees(),
                limited: out.limited,
            });
        }
        let dt = if opts.cycle_jitter_s > 0.0 {
            opts.cycle_s + rng.random_range(-opts.cycle_jitter_s..=opts.cycle_jitter_s)
        } else {
            opts.cycle_s
        };
        plant.step(dt, out.speed_ref_mps);
        max_pos = max_pos.max(plant.true_position_m());
        if out.moving || !plant.at_standstill() {
            max_moving = max_moving.max(plant.sway_rad().abs().to_degrees());
        }
        let t = plant.time_s() - t_start;
        if settle_from.is_none() && t >= script.end_s && !out.moving && plant.at_standstill() {
            stopped_at = Some(t - script.end_s);
            settle_from = Some(t);
        }
        match settle_from {
            Some(s) if t - s >= opts.settle_s => break,
            None if t >= script.end_s + opts.timeout_s => break,
            _ => {}
        }
    }
    Ok(ManualRunResult {
        final_position_m: plant.true_position_m(),
        max_position_m: max_pos,
        residual_sway_deg: plant.residual_sway_rad().to_degrees(),
        max_sway_moving_deg: max_moving,
        stop_time_s: stopped_at,
        trace,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_holds_each_request_until_the_next_and_ends_at_zero() {
        let s = JoystickScript {
            steps: vec![(0.0, 0.5), (3.0, 1.0), (6.0, -0.3)],
            end_s: 9.0,
        };
        assert_eq!(s.request_at(-1.0), 0.0);
        assert_eq!(s.request_at(0.0), 0.5);
        assert_eq!(s.request_at(2.99), 0.5);
        assert_eq!(s.request_at(3.0), 1.0);
        assert_eq!(s.request_at(8.0), -0.3);
        assert_eq!(s.request_at(9.0), 0.0);
    }
}
