//! The reference the fits are read against: the planner's speed profile is a chain
//! of constant-acceleration pieces, and every ramp fit needs the piece's start,
//! rate and end (a plain value type; the profile arithmetic lives in
//! `planner::profile`).

/// A constant-acceleration piece of the speed magnitude: `v0 + accel·(t − t0)` for
/// `t ∈ [t0, t_end]`, held at the end value afterwards (and at `v0` before `t0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub t0_s: f64,
    pub v0_mps: f64,
    pub accel_mps2: f64,
    /// `f64::INFINITY` for a constant-speed stage.
    pub t_end_s: f64,
}

impl Segment {
    pub fn constant(t0_s: f64, v_mps: f64) -> Self {
        Self {
            t0_s,
            v0_mps: v_mps,
            accel_mps2: 0.0,
            t_end_s: f64::INFINITY,
        }
    }
    /// A ramp from `v0` at `t0` lasting `duration_s`.
    pub fn ramp(t0_s: f64, v0_mps: f64, accel_mps2: f64, duration_s: f64) -> Self {
        Self {
            t0_s,
            v0_mps,
            accel_mps2,
            t_end_s: t0_s + duration_s.max(0.0),
        }
    }
    pub fn speed_at(&self, t_s: f64) -> f64 {
        if self.accel_mps2 == 0.0 {
            return self.v0_mps;
        }
        let dt = (t_s.min(self.t_end_s) - self.t0_s).max(0.0);
        (self.v0_mps + self.accel_mps2 * dt).max(0.0)
    }
    pub fn end_speed(&self) -> f64 {
        self.speed_at(self.t_end_s)
    }
    pub fn is_done(&self, t_s: f64) -> bool {
        t_s >= self.t_end_s
    }
}
