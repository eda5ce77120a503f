//! Hoisting while travelling, `direct` profile: the shaped move follows the live rope.
//!
//! - **Cruise**: the shaped speed is `v_cap` whatever the shaper's delay, so the ZV
//!   shaper is swapped for the live rope's as soon as the swap cannot reach back into
//!   the base ramp (`s − T_new/2 ≥ t_up`); the deceleration is then shaped for the
//!   rope it runs on.
//! - **Acceleration and cruise**: the profile clock advances in the pendulum's phase,
//!   at `T_shaper / T_live` profile seconds per second (at most 1: never faster than
//!   planned, so the accelerations stay within `a_max`), so impulses `T/2` apart in
//!   profile time stay half a live period apart in real time while the rope pays out
//!   (`online::rope` explains why a phase-linear reference keeps the pendulum at rest).
//! - **Deceleration**: the clock is the laser warp alone (no phase clock): the target
//!   comes first. A rope that changes during the deceleration therefore leaves some
//!   sway (measured: 4 → 5.5 m at 0.3 m/s from the deceleration start, 0.6°, 3 mm);
//!   following it in phase would stretch the stop beyond what the warp can take back
//!   (the same hoist overshot by 9 cm). docs/PLC.md: hoist before the deceleration,
//!   or use `paper`.

use super::{DirectMove, StopKind};
use crate::planner::shaper::{Shaper, ShaperKind};

impl DirectMove {
    /// Follow the live rope length `rope_m` (finite, > 0); `cruising` in stage 2.
    pub(in crate::planner::online) fn follow_rope(&mut self, rope_m: f64, cruising: bool) {
        let Some(live) = Shaper::for_rope(ShaperKind::Zv, rope_m) else {
            return;
        };
        let swap_ok = cruising
            && self.brake.is_none()
            && self.stop == StopKind::Planned
            && self.s - live.duration_s() >= self.mv.base.t_up_s();
        if swap_ok && (live.duration_s() - self.mv.shaper.duration_s()).abs() > 1e-6 {
            self.mv.shaper = live;
        }
        // Never faster than the plan (the accelerations stay within `a_max`): a rope
        // hauled in during the acceleration is followed by the cruise swap only.
        let rate = self.mv.shaper.duration_s() / live.duration_s();
        self.phase_rate = if self.brake.is_some() || !(rate.is_finite() && rate > 0.0) {
            1.0
        } else {
            rate.min(1.0)
        };
    }
}
