//! Controlled stop (`stop()`, used for command 2, every fault and shutdown): a
//! ramp to zero that leaves the model at rest where possible and never raises
//! the speed, and never travels beyond the planned target.
//!
//! Per stage: 1 below `v_min` reverses at once (the residual sway of that
//! triangle is 4·(a/g)·sin²(ωτ/2) ≤ 0.6° at l = 4 m, tiny for an early stop, and
//! it never creeps below `v_min`); 1 at or above `v_min` holds its speed until
//! one period after its start, then ramps down at the same rate for as long as it
//! accelerated (the deceleration is the acceleration shifted by one period, so
//! the two cancel in the pendulum); either way the speed never rises after a stop;
//! 2 and the creep-only 4 are at rest, so one period down from the current speed;
//! 3 keeps decelerating at `a` to zero (stage 3 plus the rest is `v_c/a = t1`, one
//! circle); the paper's 4 finishes its period, then the stage-5 ramp; 5 runs on.
//! Every ramp is at most `a0`, and the stop ends in `Idle`.

use super::{Planner, ProfileKind, Run, Segment, Stage};

impl Planner {
    /// Abort the move at once (a latched fault): the reference the axis gets from
    /// now on is the control cycle's fault ramp, not this planner's. The move
    /// teaches nothing; the planner is at rest (`Idle`) and takes the next move
    /// as from standstill. The sway model goes on freely from its state.
    pub fn halt(&mut self, now_s: f64) {
        if !self.motion.stage.is_moving() {
            return;
        }
        self.learn.disturbed();
        let t = self.clock.read(now_s);
        self.motion.stage = Stage::Idle;
        self.motion.seg = Segment::constant(t, 0.0);
        if let Run::Paper { queued } = &mut self.motion.run {
            *queued = None;
        }
        self.clock.last_speed_mps = 0.0;
    }

    pub(super) fn begin_stop(&mut self, now_s: f64) {
        self.learn.disturbed();
        let Run::Paper { .. } = self.motion.run else {
            return self.direct_begin_stop(now_s);
        };
        let Some(plan) = self.motion.plan else { return };
        let t1 = plan.t1_s;
        match self.motion.stage {
            // Early in the ramp: straight back down.
            Stage::Accelerate if self.motion.seg.speed_at(now_s) < plan.v_min_mps => {
                let s = self.motion.seg;
                let v = s.speed_at(now_s);
                self.motion.seg = Segment::ramp(now_s, v, -s.accel_mps2, v / s.accel_mps2);
                self.set_queued(None);
            }
            // Hold, then mirror the acceleration one period later.
            Stage::Accelerate => {
                let s = self.motion.seg;
                let v = s.speed_at(now_s);
                let accel_s = (now_s - s.t0_s).max(0.0);
                let t_down = s.t0_s + t1;
                self.motion.seg = Segment::ramp(now_s, v, 0.0, (t_down - now_s).max(0.0));
                self.set_queued(Some(Segment::ramp(t_down, v, -s.accel_mps2, accel_s)));
            }
            // The creep after stage 3 is a circle about the origin that stage 5 needs
            // to find complete: finish the period, then the stage 5 ramp.
            Stage::Creep if plan.kind == ProfileKind::Full && now_s < self.motion.seg.t0_s + t1 => {
                let (t, v, a) = (self.motion.seg.t0_s + t1, plan.v_min_mps, plan.accel_mps2);
                self.set_queued(Some(Segment::ramp(t, v, -a, v / a)));
                self.motion.seg = Segment::ramp(now_s, v, 0.0, t - now_s);
            }
            // At rest in the phase plane: one period from the current speed.
            Stage::Cruise | Stage::Creep => {
                let v = self.motion.seg.speed_at(now_s);
                self.motion.seg = Segment::ramp(now_s, v, -v / t1, t1);
            }
            // Keep decelerating at the same rate to 0: stage 3 + the rest is one
            // full circle (v_c/a = t1) about the same centre.
            Stage::Decelerate => {
                let s = self.motion.seg;
                self.motion.seg =
                    Segment::ramp(s.t0_s, s.v0_mps, s.accel_mps2, -s.v0_mps / s.accel_mps2);
            }
            // The brake ramp already ends sway-free.
            Stage::Brake => {}
            _ => return,
        }
        self.motion.stage = Stage::Stopping;
    }

    /// Queue `next` behind the running piece of a paper stop.
    fn set_queued(&mut self, next: Option<Segment>) {
        self.motion.run = Run::Paper { queued: next };
    }
}
