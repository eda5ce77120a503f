//! Baselines the paper compares against, behind the same [`super::SpeedController`]
//! trait so the runner and the benches can drive them like the online planner.

pub mod offline;
pub mod pid;

pub use offline::OfflinePlanner;
pub use pid::{PidController, PidGains};

use super::sway::SwayModel;
use super::{check_baseline_start, monotonic_now, MoveRequest, PlanError, Stage, StepOutput};

/// What a baseline keeps of its last cycle to publish the next: the time, the
/// reference, the rope length in use, and the sway model that reference excites.
#[derive(Debug, Clone)]
struct LastCycle {
    now_s: Option<f64>,
    speed_mps: f64,
    rope_m: f64,
    sway: SwayModel,
}

impl LastCycle {
    /// Nothing published yet; `rope_m` until a move or a cycle brings one.
    fn new(rope_m: f64) -> Self {
        Self {
            now_s: None,
            speed_mps: 0.0,
            rope_m,
            sway: SwayModel::default(),
        }
    }

    /// A move starts (after [`check_baseline_start`]): the cycles count from its
    /// time, at its rope length.
    fn start_move(
        &mut self,
        stage: Stage,
        v_max_mps: f64,
        request: &MoveRequest,
    ) -> Result<(), PlanError> {
        check_baseline_start(stage, v_max_mps, request)?;
        self.now_s = Some(request.now_s);
        self.rope_m = request.rope_length_m;
        Ok(())
    }

    /// A cycle begins at `now_s` with `rope_length_m` read: the rope length if it
    /// is usable, and the cycle's time, never before the last ([`monotonic_now`]).
    fn begin(&mut self, now_s: f64, rope_length_m: f64) -> f64 {
        if rope_length_m.is_finite() && rope_length_m > 0.0 {
            self.rope_m = rope_length_m;
        }
        monotonic_now(self.now_s, now_s)
    }

    /// End the cycle at `now_s` with reference `speed_mps`: the sway model follows
    /// the reference's change since the last cycle (nothing on the first or when
    /// no time passed), then what the cycle publishes (`remaining_m` 0 when idle).
    fn publish(
        &mut self,
        now_s: f64,
        speed_mps: f64,
        stage: Stage,
        remaining_m: f64,
    ) -> StepOutput {
        if let Some(dt) = self.now_s.map(|l| now_s - l).filter(|dt| *dt > 0.0) {
            self.sway
                .step((speed_mps - self.speed_mps) / dt, dt, self.rope_m);
        }
        self.now_s = Some(now_s);
        self.speed_mps = speed_mps;
        StepOutput {
            speed_ref_mps: speed_mps,
            stage,
            remaining_m: if stage == Stage::Idle {
                0.0
            } else {
                remaining_m
            },
            sway_rad: self.sway.theta_rad(),
        }
    }
}
