//! What the planner keeps of its inputs from one cycle to the next: the clock and
//! the laser.

use crate::planner::estimate::LaserAge;

/// The controller's clock as the planner saw it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Clock {
    /// The last cycle's (monotonic) time, s; `None` before the first.
    pub last_now_s: Option<f64>,
    /// Smoothed control cycle, s (0 until measured).
    pub cycle_s: f64,
    /// The last cycle's speed reference, m/s (the sway model's acceleration input).
    pub last_speed_mps: f64,
}

/// The laser as the planner saw it.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LaserInput {
    /// target − position at the last finite laser value, m.
    pub last_remaining_m: f64,
    /// Since when the laser has been missing during a move, s.
    pub position_lost_since_s: Option<f64>,
    pub laser_age: LaserAge,
    /// This cycle's laser value as a time sample: (its stamp, travelled along the
    /// move), s and m; `None` without a finite value or a plan.
    pub laser_sample: Option<(f64, f64)>,
}
