//! The paper's offline three-stage planner: accelerate at a0 for t1, cruise for the
//! time an ideal drive would need, decelerate at a0 for t1. Time-based only: it
//! never reads the laser after the start, which is why a real VFD drive misses
//! the target by centimetres (paper Table 2).

use super::LastCycle;
use crate::planner::profile::{sway_period_s, Segment};
use crate::planner::{MoveRequest, PlanError, SpeedController, Stage, StepOutput};

#[derive(Debug, Clone)]
pub struct OfflinePlanner {
    v_max_mps: f64,
    stage: Stage,
    direction: f64,
    target_m: f64,
    t1_s: f64,
    seg: Segment,
    /// End of the cruise (start of the deceleration), s.
    cruise_end_s: f64,
    queued: Option<Segment>,
    last: LastCycle,
    last_remaining_m: f64,
}

impl OfflinePlanner {
    pub fn new(v_max_mps: f64) -> Self {
        Self {
            v_max_mps,
            stage: Stage::Idle,
            direction: 1.0,
            target_m: 0.0,
            t1_s: 1.0,
            seg: Segment::constant(0.0, 0.0),
            cruise_end_s: 0.0,
            queued: None,
            last: LastCycle::new(1.0),
            last_remaining_m: 0.0,
        }
    }

    fn advance(&mut self, now_s: f64) {
        for _ in 0..4 {
            let seg = self.seg;
            match self.stage {
                Stage::Accelerate if seg.is_done(now_s) => {
                    self.stage = Stage::Cruise;
                    self.seg = Segment::constant(seg.t_end_s, seg.end_speed());
                }
                Stage::Cruise if now_s >= self.cruise_end_s => {
                    let v = seg.v0_mps;
                    self.stage = Stage::Decelerate;
                    self.seg = Segment::ramp(self.cruise_end_s, v, -v / self.t1_s, self.t1_s);
                }
                Stage::Decelerate if seg.is_done(now_s) => {
                    self.stage = Stage::Arrived;
                    return;
                }
                Stage::Stopping if seg.is_done(now_s) => match self.queued.take() {
                    Some(next) => self.seg = next,
                    None => {
                        self.stage = Stage::Idle;
                        return;
                    }
                },
                _ => return,
            }
        }
    }
}

impl SpeedController for OfflinePlanner {
    fn start_move(&mut self, request: MoveRequest) -> Result<(), PlanError> {
        self.last.start_move(self.stage, self.v_max_mps, &request)?;
        let (now_s, target_m) = (request.now_s, request.target_m);
        let remaining_m = target_m - request.position_m;
        let d = remaining_m.abs();
        let t1 = sway_period_s(request.rope_length_m);
        let v = self.v_max_mps.min(d / t1);
        self.direction = if remaining_m < 0.0 { -1.0 } else { 1.0 };
        self.target_m = target_m;
        self.t1_s = t1;
        self.last_remaining_m = remaining_m;
        self.queued = None;
        if v <= 0.0 {
            self.stage = Stage::Arrived;
            return Ok(());
        }
        // Ideal distance: v·t1 (both ramps) + v·t_cruise.
        self.cruise_end_s = now_s + t1 + (d / v - t1).max(0.0);
        self.seg = Segment::ramp(now_s, 0.0, v / t1, t1);
        self.stage = Stage::Accelerate;
        Ok(())
    }

    fn stop(&mut self, now_s: f64) {
        let now_s = self
            .last
            .now_s
            .map_or(now_s, |l| if now_s >= l { now_s } else { l });
        if !now_s.is_finite() {
            return;
        }
        self.advance(now_s);
        let t1 = self.t1_s;
        match self.stage {
            Stage::Accelerate => {
                let v = self.seg.end_speed();
                self.queued = Some(Segment::ramp(self.seg.t_end_s, v, -v / t1, t1));
            }
            Stage::Cruise => {
                let v = self.seg.v0_mps;
                self.seg = Segment::ramp(now_s, v, -v / t1, t1);
            }
            Stage::Decelerate => {}
            _ => return,
        }
        self.stage = Stage::Stopping;
    }

    fn step(&mut self, now_s: f64, position_m: f64, rope_length_m: f64) -> StepOutput {
        let now_s = self.last.begin(now_s, rope_length_m);
        if position_m.is_finite() {
            self.last_remaining_m = self.target_m - position_m;
        }
        self.advance(now_s);
        let speed = if self.stage.is_moving() {
            (self.direction * self.seg.speed_at(now_s)).clamp(-self.v_max_mps, self.v_max_mps)
        } else {
            0.0
        };
        self.last
            .publish(now_s, speed, self.stage, self.last_remaining_m)
    }

    fn stage(&self) -> Stage {
        self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::move_to;

    #[test]
    fn ideal_drive_lands_on_target_without_reading_the_laser() {
        let mut p = OfflinePlanner::new(1.0);
        p.start_move(move_to(8.0, 4.0)).unwrap();
        let (mut x, mut t) = (0.0, 0.0);
        let mut last = 0.0;
        while t < 30.0 && p.stage() != Stage::Arrived {
            t += 0.01;
            // The laser reading is ignored: pass garbage.
            let out = p.step(t, f64::NAN, 4.0);
            x += 0.5 * (last + out.speed_ref_mps) * 0.01;
            last = out.speed_ref_mps;
        }
        assert_eq!(p.stage(), Stage::Arrived);
        assert!((x - 8.0).abs() < 2e-3, "x = {x}");
        assert!(p.last.sway.amplitude_rad(4.0) < 1e-3);
    }
}
