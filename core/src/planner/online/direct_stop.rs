//! Controlled stop of a direct move (command 2, every fault, shutdown), see
//! docs/PLC.md "Motion profiles": just after the start (below
//! [`STOP_RAMP_BELOW_MPS`]) a straight ramp to 0; stage 1 holds and mirrors the
//! acceleration one whole period after it began when that stays short of the target,
//! else (and in stage 2) the shaped deceleration from here; stages 3 and 5 run the
//! planned deceleration on without laser corrections. Every stop ends in `Idle`.

use super::{Planner, Run, Stage, StopKind, STOP_RAMP_BELOW_MPS};

impl Planner {
    /// Controlled stop of a direct move at `now_s` (see `online::stop`).
    pub(in crate::planner::online) fn direct_begin_stop(&mut self, now_s: f64) {
        self.direct_advance(now_s, None);
        let Run::Direct(mut d) = self.motion.run else {
            return;
        };
        if !self.motion.stage.is_moving() || d.stopping {
            return;
        }
        if d.brake.is_none() {
            let v = d.mv.speed(d.s);
            let period = d.period_s();
            let shift_s = (d.s / period).ceil().max(1.0) * period;
            // Travel of hold + mirror, against what is left to the target.
            let drive = self.direct_drive();
            let (k, tau) = (drive.ratio, drive.delay_s);
            let inflight = d.mv.area(d.s) - d.mv.area(d.s - tau);
            let hold_mirror = k * (v * (shift_s - d.s) + v * d.s - d.mv.area(d.s) + inflight);
            let left = self
                .motion
                .plan
                .map_or(0.0, |p| p.direction * self.laser.last_remaining_m);
            let accelerating = self.motion.stage == Stage::Accelerate;
            if accelerating && v < STOP_RAMP_BELOW_MPS {
                d.stop = StopKind::Ramp {
                    from_s: d.s,
                    v_mps: v,
                    decel_mps2: d.accel_mps2(),
                };
            } else if accelerating && v >= self.params.v_min_mps() && hold_mirror <= left {
                d.stop = StopKind::Mirror {
                    from_s: d.s,
                    v_mps: v,
                    shift_s,
                };
            } else {
                // The shaped deceleration from here: sway-free, short of the target.
                d.mv = d.mv.with_decel_at(d.s);
                d.brake = Some(d.mv.brake(self.params.v_min_mps()));
            }
        }
        d.stopping = true;
        self.motion.run = Run::Direct(d);
        self.motion.stage = Stage::Stopping;
    }
}
