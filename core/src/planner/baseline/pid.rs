//! A tuned position PID (the paper's other baseline): speed-reference output,
//! saturated at v_max, rate-limited at a0 = v_max/t1, with conditional-integration
//! anti-windup. It positions well but excites sway, having no notion of the pendulum.
//!
//! Stages it reports: `Cruise` while regulating, `Arrived` once within
//! [`PidGains::arrive_tolerance_m`] for [`PidGains::arrive_hold_s`] (output then 0),
//! `Stopping` → `Idle` for a stop (ramp to 0 at a0).

use super::LastCycle;
use crate::planner::profile::sway_period_s;
use crate::planner::{MoveRequest, PlanError, SpeedController, Stage, StepOutput};

/// Gains, tuned so a 4 m move at l = 4 m takes about as long as the online planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// m/s per m.
    pub kp: f64,
    /// m/s per m·s.
    pub ki: f64,
    /// m/s per m/s.
    pub kd: f64,
    pub arrive_tolerance_m: f64,
    pub arrive_hold_s: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        // From a scan on the ideal plant (kp 0.3–1.2, ki 0–0.1, kd 0–0.4): the least
        // residual sway among gains finishing 4 m at l = 4 m in 12–14 s.
        Self {
            kp: 0.6,
            ki: 0.05,
            kd: 0.1,
            arrive_tolerance_m: 0.005,
            arrive_hold_s: 0.5,
        }
    }
}

#[derive(Debug, Clone)]
pub struct PidController {
    v_max_mps: f64,
    gains: PidGains,
    stage: Stage,
    target_m: f64,
    a_limit_mps2: f64,
    integral_ms: f64,
    last_error_m: Option<f64>,
    last: LastCycle,
    within_since_s: Option<f64>,
}

impl PidController {
    pub fn new(v_max_mps: f64, gains: PidGains) -> Self {
        Self {
            v_max_mps,
            gains,
            stage: Stage::Idle,
            target_m: 0.0,
            a_limit_mps2: v_max_mps / sway_period_s(4.0),
            integral_ms: 0.0,
            last_error_m: None,
            last: LastCycle::new(4.0),
            within_since_s: None,
        }
    }
    pub fn gains(&self) -> PidGains {
        self.gains
    }
}

impl SpeedController for PidController {
    fn start_move(&mut self, request: MoveRequest) -> Result<(), PlanError> {
        self.last.start_move(self.stage, self.v_max_mps, &request)?;
        self.target_m = request.target_m;
        self.a_limit_mps2 = self.v_max_mps / sway_period_s(request.rope_length_m);
        self.integral_ms = 0.0;
        self.last_error_m = None;
        self.within_since_s = None;
        self.stage = Stage::Cruise;
        Ok(())
    }

    fn stop(&mut self, _now_s: f64) {
        if self.stage == Stage::Cruise {
            self.stage = Stage::Stopping;
        }
    }

    fn step(&mut self, now_s: f64, position_m: f64, rope_length_m: f64) -> StepOutput {
        let last = self.last.now_s;
        let now_s = self.last.begin(now_s, rope_length_m);
        let dt = last.map_or(0.0, |l| now_s - l);
        let error = position_m.is_finite().then_some(self.target_m - position_m);
        let mut pending_integral = 0.0;
        let g = self.gains;
        // Unconstrained demand; without a reading, ramp down (like a stop).
        let demand = match (self.stage, error) {
            (Stage::Cruise, Some(e)) if dt > 0.0 => {
                let d = self.last_error_m.map_or(0.0, |l| (e - l) / dt);
                let u = g.kp * e + g.ki * (self.integral_ms + e * dt) + g.kd * d;
                self.last_error_m = Some(e);
                pending_integral = e * dt;
                if e.abs() <= g.arrive_tolerance_m {
                    let since = *self.within_since_s.get_or_insert(now_s);
                    if now_s - since >= g.arrive_hold_s {
                        self.stage = Stage::Arrived;
                    }
                } else {
                    self.within_since_s = None;
                }
                u
            }
            (Stage::Cruise, _) => self.last.speed_mps,
            _ => 0.0,
        };
        let step_max = self.a_limit_mps2 * dt.max(0.0);
        let mut speed = demand.clamp(-self.v_max_mps, self.v_max_mps).clamp(
            self.last.speed_mps - step_max,
            self.last.speed_mps + step_max,
        );
        if !speed.is_finite() {
            speed = 0.0;
        }
        // Anti-windup: integrate only while neither the speed nor the rate limit binds.
        if (speed - demand).abs() < 1e-12 {
            self.integral_ms += pending_integral;
        }
        if self.stage == Stage::Arrived {
            speed = 0.0;
        }
        if self.stage == Stage::Stopping && speed == 0.0 {
            self.stage = Stage::Idle;
        }
        self.last
            .publish(now_s, speed, self.stage, error.unwrap_or(0.0))
    }

    fn stage(&self) -> Stage {
        self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::testsim::{commissioned_params, run, IdealPlant};
    use crate::planner::Planner;
    use crate::test_support::move_to;

    #[test]
    fn four_metre_move_takes_about_as_long_as_the_online_planner() {
        let four_metres = |c: &mut dyn SpeedController| {
            run(
                c,
                &mut IdealPlant::new(4.0, 0.0, 1.0, 0.0),
                4.0,
                &|_| 0.01,
                None,
            )
        };
        let on = four_metres(&mut Planner::new(commissioned_params(1.0, 0.1, 0.0, 1.0)));
        let p = four_metres(&mut PidController::new(1.0, PidGains::default()));
        eprintln!(
            "4 m: online {:.2} s err {:.4} residual {:.3}° | PID {:.2} s err {:.4} residual {:.3}° max {:.2}°",
            on.move_time_s, on.error_m, on.residual_deg, p.move_time_s, p.error_m, p.residual_deg, p.max_deg
        );
        assert!(p.arrived && on.arrived);
        assert!((p.move_time_s - on.move_time_s).abs() < 2.0);
        assert!(p.error_m.abs() <= 0.005);
        assert!(p.residual_deg > 5.0 * on.residual_deg.max(0.01));
    }

    #[test]
    fn stop_ramps_to_idle_and_garbage_is_safe() {
        let mut pid = PidController::new(1.0, PidGains::default());
        pid.start_move(move_to(10.0, 4.0)).unwrap();
        let mut last = 0.0;
        for k in 1..2000 {
            let t = k as f64 * 0.01;
            if k == 300 {
                pid.stop(t);
            }
            let pos = if k % 3 == 0 { f64::NAN } else { 0.0 };
            let out = pid.step(t, pos, 4.0);
            assert!(out.speed_ref_mps.is_finite());
            assert!((out.speed_ref_mps - last).abs() <= 0.25 * 0.01 + 1e-9);
            last = out.speed_ref_mps;
        }
        assert_eq!(pid.stage(), Stage::Idle);
    }
}
