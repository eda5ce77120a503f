//! Baselines the paper compares against, behind the same [`super::SpeedController`]
//! trait so the runner and the benches can drive them like the online planner.

pub mod offline;
pub mod pid;

pub use offline::OfflinePlanner;
pub use pid::{PidController, PidGains};

use super::sway::SwayModel;
use super::{Stage, StepOutput};

/// What a baseline keeps of its last cycle to publish the next: the time, the
/// reference, and the sway model that reference excites.
#[derive(Debug, Clone, Default)]
struct LastCycle {
    now_s: Option<f64>,
    speed_mps: f64,
    sway: SwayModel,
}

impl LastCycle {
    /// End the cycle at `now_s` with reference `speed_mps`: the sway model follows
    /// the reference's change since the last cycle (nothing on the first or when
    /// no time passed), then what the cycle publishes.
    fn publish(
        &mut self,
        now_s: f64,
        speed_mps: f64,
        rope_m: f64,
        stage: Stage,
        remaining_m: f64,
    ) -> StepOutput {
        if let Some(dt) = self.now_s.map(|l| now_s - l).filter(|dt| *dt > 0.0) {
            self.sway
                .step((speed_mps - self.speed_mps) / dt, dt, rope_m);
        }
        self.now_s = Some(now_s);
        self.speed_mps = speed_mps;
        StepOutput {
            speed_ref_mps: speed_mps,
            stage,
            remaining_m,
            sway_rad: self.sway.theta_rad(),
        }
    }
}
