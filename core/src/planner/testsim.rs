//! Test-only ideal plant: the drive applies the reference after a pure delay and a
//! slip factor; the trolley integrates exactly; the linearised pendulum is advanced
//! in closed form, with the speed steps as velocity impulses. Measures what the
//! planner alone contributes, without the full plant.

use super::{BrakingTable, MoveRequest, PlannerParams, SpeedController, Stage, G_MPS2};

#[derive(Debug, Clone, Copy)]
pub struct IdealPlant {
    pub rope_m: f64,
    pub dead_time_s: f64,
    /// Measured / commanded speed.
    pub speed_ratio: f64,
    pub x_m: f64,
    pub v_mps: f64,
    pub theta_rad: f64,
    pub rate_radps: f64,
}

pub struct RunStats {
    pub error_m: f64,
    pub residual_deg: f64,
    pub max_deg: f64,
    pub move_time_s: f64,
    pub arrived: bool,
    pub max_dv_over_dt: f64,
}

impl IdealPlant {
    pub fn new(rope_m: f64, dead_time_s: f64, speed_ratio: f64, x_m: f64) -> Self {
        Self {
            rope_m,
            dead_time_s,
            speed_ratio,
            x_m,
            v_mps: 0.0,
            theta_rad: 0.0,
            rate_radps: 0.0,
        }
    }
    fn free(&mut self, dt: f64) {
        let w = (G_MPS2 / self.rope_m).sqrt();
        let (s, c) = (w * dt).sin_cos();
        let th = self.theta_rad * c + self.rate_radps / w * s;
        self.rate_radps = -self.theta_rad * w * s + self.rate_radps * c;
        self.theta_rad = th;
        self.x_m += self.v_mps * dt;
    }
    fn set_speed(&mut self, v: f64) {
        self.rate_radps -= (v - self.v_mps) / self.rope_m;
        self.v_mps = v;
    }
    pub fn amplitude_deg(&self) -> f64 {
        let w = (G_MPS2 / self.rope_m).sqrt();
        self.theta_rad.hypot(self.rate_radps / w).to_degrees()
    }
}

/// Drive `c` from `plant.x_m` to `target` with cycle times from `dt_of(k)`; after
/// arrival coast 2·dead time and report. `stop_at_s` requests a stop then.
pub fn run(
    c: &mut dyn SpeedController,
    plant: &mut IdealPlant,
    target: f64,
    dt_of: &dyn Fn(usize) -> f64,
    stop_at_s: Option<f64>,
) -> RunStats {
    let mut t = 0.0;
    c.start_move(MoveRequest {
        now_s: t,
        position_m: plant.x_m,
        target_m: target,
        rope_length_m: plant.rope_m,
    })
    .unwrap();
    // Pending (apply time, speed) reference changes.
    let mut pending: std::collections::VecDeque<(f64, f64)> = Default::default();
    let (mut last_u, mut max_dv, mut max_deg) = (0.0f64, 0.0f64, 0.0f64);
    let mut done_at = None;
    let mut k = 0;
    while t < 300.0 {
        if stop_at_s.is_some_and(|s| t >= s)
            && c.stage().is_moving()
            && c.stage() != Stage::Stopping
        {
            c.stop(t);
        }
        let out = c.step(t, plant.x_m, plant.rope_m);
        assert!(out.speed_ref_mps.is_finite() && out.sway_rad.is_finite());
        if k > 0 {
            max_dv = max_dv.max((out.speed_ref_mps - last_u).abs() / dt_of(k - 1));
        }
        last_u = out.speed_ref_mps;
        pending.push_back((t + plant.dead_time_s, plant.speed_ratio * out.speed_ref_mps));
        if done_at.is_none() && !out.stage.is_moving() {
            done_at = Some(t);
        }
        if done_at.is_some_and(|d| t > d + 2.0 * plant.dead_time_s + 0.05) {
            break;
        }
        let dt = dt_of(k);
        let t_next = t + dt;
        let mut now = t;
        while let Some(&(ta, v)) = pending.front() {
            if ta > t_next {
                break;
            }
            plant.free(ta - now);
            now = ta;
            plant.set_speed(v);
            pending.pop_front();
        }
        plant.free(t_next - now);
        max_deg = max_deg.max(plant.theta_rad.abs().to_degrees());
        t = t_next;
        k += 1;
    }
    RunStats {
        error_m: plant.x_m - target,
        residual_deg: plant.amplitude_deg(),
        max_deg,
        move_time_s: done_at.unwrap_or(f64::INFINITY),
        arrived: c.stage() == Stage::Arrived,
        max_dv_over_dt: max_dv,
    }
}

/// Planner parameters with a table "commissioned" on the ideal plant: d_b(v) is the
/// distance a brake ramp at a_table from v covers with the plant's delay and ratio.
pub fn commissioned_params(v_max: f64, v_min: f64, dead_time_s: f64, ratio: f64) -> PlannerParams {
    let l_table = 4.0;
    let a_t = v_max / super::sway_period_s(l_table);
    // The 10 ms reference hold delays the ramp by half a cycle.
    let d = |v: f64| ratio * (v * (dead_time_s + 0.005) + v * v / (2.0 * a_t));
    let pts = [0.8, 1.0, 1.2, 1.5]
        .map(|f| (f * v_min, d(f * v_min)))
        .to_vec();
    let settings = super::PlannerSettings::paper_defaults()
        .with_v_max_mps(v_max)
        .with_v_min_mps(v_min)
        .with_dead_time_s(dead_time_s)
        .with_braking_table_rope_length_m(l_table);
    PlannerParams::new(settings, BrakingTable::new(pts).unwrap()).unwrap()
}
