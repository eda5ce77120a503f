//! The commissioning state machine: one run after another, each a short reference
//! program (ramps at most a0, sway-free over one sway period where the run allows),
//! with the laser samples it measures.

use super::report::{BrakeRow, Report};
use super::{
    CommissionParams, Failure, Progress, RunKind, CRUISE_FIT_S, DIRECTION_FAIL_M, DIRECTION_PASS_M,
    NO_MOTION_S, ROPE_TOLERANCE, STANDSTILL_MEAN_S,
};
use crate::planner::estimate::vertex::ramp_delay_s;
use crate::planner::stopping_distance_m;

/// One cycle's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub now_s: f64,
    /// The last good laser value and its arrival stamp (on `now_s`'s clock).
    pub position_m: f64,
    pub stamp_s: f64,
    pub rope_length_m: f64,
    /// The rope length is inside the configured range.
    pub rope_ok: bool,
}

/// What happened this cycle besides the reference.
#[derive(Debug, Clone, PartialEq)]
pub enum StepEvent {
    /// The sequence failed: the axis latches fault 12 with this value; the
    /// commissioner ramps down.
    Failed(Failure),
    /// Every run measured: the snippet's content.
    Finished(Box<Report>),
}

/// One cycle's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub speed_ref_mps: f64,
    pub event: Option<StepEvent>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Ramp to `dir·v` at `rate` (m/s²).
    Accel { v: f64, rate: f64 },
    /// Direction check: hold `v_min` until the laser shows which way it goes.
    Check { since_s: f64 },
    /// Delay run: cruise at v1 until `until_s`.
    Cruise { until_s: f64 },
    /// Delay run: the reference ramps from `v1` since `t0_s` for `len_s`.
    Ramp { t0_s: f64, len_s: f64 },
    /// Brake run: hold `v_b` until `until_s`.
    Hold { until_s: f64 },
    /// Brake run: `v_b − a0 (t − t_b)` from the laser value `start_m`.
    Brake { t_b_s: f64, start_m: f64 },
    /// Ramp to 0 at `rate` (m/s²).
    Decel { rate: f64 },
    /// Reference 0 until `until_s`, then the standstill mean.
    Settle { until_s: f64 },
}

#[derive(Debug, Clone)]
struct Run {
    kind: RunKind,
    dir: f64,
    start_m: f64,
    phase: Phase,
    /// Delay run: cruise samples (t, x·dir) relative to the ramp start, then the ramp's.
    cruise: Vec<(f64, f64)>,
    ramp: Vec<(f64, f64)>,
    ramp_t0_s: f64,
    ramp_len_s: f64,
    /// Brake run: the brake-start laser value.
    brake_start_m: f64,
    /// Settle: laser samples of the standstill window.
    rest: Vec<f64>,
    /// When the run's first ramp began, s.
    start_s: f64,
}

/// A run's sample buffers, reserved once when the sequence starts (command 7)
/// and reused by every run, so that the control cycle does not allocate as the
/// runs collect samples.
#[derive(Debug, Clone, Default)]
struct RunBuffers {
    cruise: Vec<(f64, f64)>,
    ramp: Vec<(f64, f64)>,
    rest: Vec<f64>,
}

/// Samples reserved per buffer: 40 s of laser values at a 10 ms exchange,
/// longer than any phase of a run.
const SAMPLES_RESERVED: usize = 4096;

impl RunBuffers {
    fn reserved() -> Self {
        Self {
            cruise: Vec::with_capacity(SAMPLES_RESERVED),
            ramp: Vec::with_capacity(SAMPLES_RESERVED),
            rest: Vec::with_capacity(SAMPLES_RESERVED),
        }
    }
}

/// A running commissioning sequence on one axis.
#[derive(Debug, Clone)]
pub struct Commissioner {
    params: CommissionParams,
    axis: String,
    rope_m: f64,
    a0_mps2: f64,
    plan: Vec<RunKind>,
    next: usize,
    run: Option<Run>,
    /// The buffers of the run to come (the last one's, emptied).
    spare: RunBuffers,
    ref_mps: f64,
    last_now_s: f64,
    last_stamp_s: f64,
    /// Set once aborting or failed: ramp to 0, then done.
    ending: Option<Failure>,
    finished: bool,
    started_s: f64,
    delays_s: Vec<f64>,
    /// Per speed: (v_b, distances measured).
    brakes: Vec<(f64, Vec<f64>)>,
    last_dir: f64,
}

impl Commissioner {
    /// Plan the sequence at standstill; refused with [`Failure::NoRoom`] when the
    /// largest run fits on neither side of `position_m`.
    pub fn start(
        axis: &str,
        params: CommissionParams,
        now_s: f64,
        position_m: f64,
        rope_m: f64,
    ) -> Result<Self, Failure> {
        let a0_mps2 = params.a0_mps2(rope_m);
        if !(a0_mps2.is_finite() && a0_mps2 > 0.0 && position_m.is_finite()) {
            return Err(Failure::RopeChanged);
        }
        let mut plan = vec![RunKind::Direction];
        plan.extend(std::iter::repeat_n(
            RunKind::Delay,
            params.delay_runs.max(2),
        ));
        for &v in &params.brake_speeds_mps {
            plan.extend([RunKind::Brake(v), RunKind::Brake(v)]);
        }
        let c = Self {
            axis: axis.to_owned(),
            rope_m,
            a0_mps2,
            next: 0,
            run: None,
            spare: RunBuffers::reserved(),
            ref_mps: 0.0,
            last_now_s: now_s,
            last_stamp_s: f64::NEG_INFINITY,
            ending: None,
            finished: false,
            started_s: now_s,
            delays_s: Vec::with_capacity(plan.len()),
            brakes: params
                .brake_speeds_mps
                .iter()
                .map(|&v| (v, Vec::with_capacity(plan.len())))
                .collect(),
            last_dir: -1.0,
            plan,
            params,
        };
        let biggest = c
            .plan
            .iter()
            .map(|&k| c.params.run_room_m(k, a0_mps2, rope_m))
            .fold(0.0, f64::max);
        if c.room_m(position_m, 1.0) < biggest && c.room_m(position_m, -1.0) < biggest {
            return Err(Failure::NoRoom);
        }
        Ok(c)
    }

    /// Free travel from `x` towards `dir` inside the limits, m.
    fn room_m(&self, x: f64, dir: f64) -> f64 {
        let (lo, hi) = self.params.limits_m;
        if dir > 0.0 {
            hi - x
        } else {
            x - lo
        }
    }

    /// The reference is or may become non-zero.
    pub fn is_moving(&self) -> bool {
        !self.finished
    }

    /// Ending after [`Self::abort`] or a failure (the reference ramps to 0).
    pub fn ending(&self) -> Option<Failure> {
        self.ending
    }

    /// Where the sequence is.
    pub fn progress(&self) -> Progress {
        let k = self.next.saturating_sub(1);
        Progress {
            step: u16::try_from(self.next.max(1)).unwrap_or(u16::MAX),
            of: u16::try_from(self.plan.len()).unwrap_or(u16::MAX),
            kind: self.plan.get(k).copied().unwrap_or(RunKind::Direction),
            direction: self.run.as_ref().map_or(self.last_dir, |r| r.dir),
        }
    }

    /// Rope length the braking table is measured at, m.
    pub fn rope_length_m(&self) -> f64 {
        self.rope_m
    }

    /// Stop: ramp the reference to 0 at a0 and end without a snippet.
    pub fn abort(&mut self, why: Failure) {
        if self.ending.is_none() && !self.finished {
            self.ending = Some(why);
        }
    }

    /// One control cycle.
    pub fn step(&mut self, s: &Sample) -> Step {
        let dt = (s.now_s - self.last_now_s).max(0.0);
        self.last_now_s = s.now_s;
        let dv = self.a0_mps2 * dt;
        let fresh = s.stamp_s > self.last_stamp_s && s.position_m.is_finite();
        if fresh {
            self.last_stamp_s = s.stamp_s;
        }
        if self.finished {
            return Step {
                speed_ref_mps: 0.0,
                event: None,
            };
        }
        if self.ending.is_some() {
            self.ref_mps = toward(self.ref_mps, 0.0, dv);
            self.finished = self.ref_mps == 0.0;
            return Step {
                speed_ref_mps: self.ref_mps,
                event: None,
            };
        }
        let rope_off = (s.rope_length_m - self.rope_m).abs() > ROPE_TOLERANCE * self.rope_m;
        let mut failure = (!s.rope_ok || rope_off).then_some(Failure::RopeChanged);
        if failure.is_none() && self.run.is_none() {
            failure = self.begin_run(s.now_s, s.position_m).err();
        }
        let mut event = None;
        if failure.is_none() {
            match self.advance(s, fresh, dv) {
                Ok(Some(report)) => event = Some(StepEvent::Finished(report)),
                Ok(None) => {}
                Err(f) => failure = Some(f),
            }
        }
        // Never let the predicted stopping point leave the limits.
        if failure.is_none() && !self.stop_inside(s.position_m) {
            failure = Some(Failure::NoRoom);
        }
        if let Some(f) = failure {
            self.ending = Some(f);
            self.ref_mps = toward(self.ref_mps, 0.0, dv);
            self.finished = self.ref_mps == 0.0;
            event = Some(StepEvent::Failed(f));
        }
        Step {
            speed_ref_mps: self.ref_mps,
            event,
        }
    }

    /// The stopping point of the reference now, with a margin delay, is inside the limits.
    fn stop_inside(&self, x: f64) -> bool {
        let r = self.ref_mps;
        let run_on = stopping_distance_m(r, 2.0 * self.params.margin_delay_s(), self.a0_mps2);
        let stop = x + run_on.copysign(r);
        let (lo, hi) = self.params.limits_m;
        stop >= lo && stop <= hi
    }

    /// Start the next run towards the side with room (alternating when both have it).
    fn begin_run(&mut self, now_s: f64, x: f64) -> Result<(), Failure> {
        let Some(&kind) = self.plan.get(self.next) else {
            return Err(Failure::FitFailed);
        };
        let need = self.params.run_room_m(kind, self.a0_mps2, self.rope_m);
        let preferred = -self.last_dir;
        let dir = [preferred, -preferred]
            .into_iter()
            .find(|&d| self.room_m(x, d) >= need)
            .ok_or(Failure::NoRoom)?;
        let top = match kind {
            RunKind::Direction | RunKind::Delay => self.params.v_min_mps,
            RunKind::Brake(v) => v,
        };
        self.next += 1;
        self.last_dir = dir;
        self.run = Some(Run {
            kind,
            dir,
            start_m: x,
            phase: Phase::Accel {
                v: top,
                rate: self
                    .params
                    .ramp_rate_mps2(kind, top, self.a0_mps2, self.rope_m),
            },
            cruise: std::mem::take(&mut self.spare.cruise),
            ramp: std::mem::take(&mut self.spare.ramp),
            ramp_t0_s: 0.0,
            ramp_len_s: 0.0,
            brake_start_m: x,
            rest: std::mem::take(&mut self.spare.rest),
            start_s: now_s,
        });
        Ok(())
    }

    /// Advance the current run one cycle; `Ok(Some)` when the last run completed.
    fn advance(
        &mut self,
        s: &Sample,
        fresh: bool,
        dv: f64,
    ) -> Result<Option<Box<Report>>, Failure> {
        let p = &self.params;
        let a0 = self.a0_mps2;
        let (cruise_s, hold_s, settle_s) = (p.cruise_s(), p.hold_s(self.rope_m), p.settle_s());
        let (ramp_len_s, ramp_rate) = p.delay_ramp(a0, self.rope_m);
        let sway_free = |v: f64| p.ramp_rate_mps2(RunKind::Delay, v, a0, self.rope_m);
        let dt = dv / a0;
        let period_s = crate::planner::sway_period_s(self.rope_m);
        let no_motion_s = p.config_dead_time_s + NO_MOTION_S;
        let v1 = p.v_min_mps;
        let Some(run) = self.run.as_mut() else {
            return Ok(None);
        };
        let dir = run.dir;
        let x = s.position_m;
        let along = (x - run.start_m) * dir;
        let now = s.now_s;
        match run.phase {
            Phase::Accel { v, rate } => {
                self.ref_mps = toward(self.ref_mps, dir * v, rate * dt);
                if self.ref_mps == dir * v {
                    run.phase = match run.kind {
                        RunKind::Direction => Phase::Check { since_s: now },
                        RunKind::Delay => Phase::Cruise {
                            until_s: now + cruise_s,
                        },
                        // The brake (a0) starts a whole number of sway periods
                        // after the ramp up (a0) began: the two opposite ramps'
                        // sway cancels.
                        RunKind::Brake(_) => Phase::Hold {
                            until_s: run.start_s
                                + ((now - run.start_s + hold_s) / period_s).ceil().max(1.0)
                                    * period_s,
                        },
                    };
                }
                if run.kind == RunKind::Direction {
                    check_direction(along)?;
                }
            }
            Phase::Check { since_s } => {
                check_direction(along)?;
                if along >= DIRECTION_PASS_M {
                    run.phase = Phase::Decel { rate: a0 };
                } else if now - since_s > no_motion_s {
                    return Err(Failure::NoMotion);
                }
            }
            Phase::Cruise { until_s } => {
                if fresh && s.stamp_s >= until_s - CRUISE_FIT_S {
                    run.cruise.push((s.stamp_s - until_s, x * dir));
                }
                if now >= until_s {
                    run.phase = Phase::Ramp {
                        t0_s: now,
                        len_s: ramp_len_s,
                    };
                    // The cruise samples' time becomes relative to this cycle.
                    let shift = now - until_s;
                    for c in &mut run.cruise {
                        c.0 -= shift;
                    }
                    run.ramp_t0_s = now;
                    run.ramp_len_s = ramp_len_s;
                }
            }
            Phase::Ramp { t0_s, len_s } => {
                if fresh && s.stamp_s >= t0_s {
                    run.ramp.push((s.stamp_s - t0_s, x * dir));
                }
                let t = (now - t0_s).min(len_s);
                self.ref_mps = dir * (v1 + ramp_rate * t);
                // The ramp's last laser values, or at most 0.5 s more at the top speed
                // (laser values that stopped arriving are fault 3's business).
                if now - t0_s >= len_s && (s.stamp_s >= t0_s + len_s || now - t0_s >= len_s + 0.5) {
                    run.phase = Phase::Decel {
                        rate: sway_free(self.ref_mps.abs()),
                    };
                }
            }
            Phase::Hold { until_s } => {
                if now >= until_s {
                    run.brake_start_m = x;
                    run.phase = Phase::Brake {
                        t_b_s: now,
                        start_m: x,
                    };
                }
            }
            Phase::Brake { t_b_s, start_m } => {
                let v_b = match run.kind {
                    RunKind::Brake(v) => v,
                    _ => 0.0,
                };
                let r = (v_b - a0 * (now - t_b_s)).max(0.0);
                self.ref_mps = dir * r;
                run.brake_start_m = start_m;
                if r == 0.0 {
                    run.phase = Phase::Settle {
                        until_s: now + settle_s,
                    };
                }
            }
            Phase::Decel { rate } => {
                self.ref_mps = toward(self.ref_mps, 0.0, rate * dt);
                if self.ref_mps == 0.0 {
                    run.phase = Phase::Settle {
                        until_s: now + settle_s,
                    };
                }
            }
            Phase::Settle { until_s } => {
                if fresh && s.stamp_s >= until_s - STANDSTILL_MEAN_S {
                    run.rest.push(x);
                }
                if now >= until_s && !run.rest.is_empty() {
                    let run = self.run.take().ok_or(Failure::FitFailed)?;
                    let result = self.finish_run(&run);
                    self.recycle(run);
                    return result;
                }
            }
        }
        Ok(None)
    }

    /// Keep a finished run's buffers, emptied, for the next run.
    fn recycle(&mut self, run: Run) {
        let Run {
            mut cruise,
            mut ramp,
            mut rest,
            ..
        } = run;
        cruise.clear();
        ramp.clear();
        rest.clear();
        self.spare = RunBuffers { cruise, ramp, rest };
    }

    /// Take a completed run's measurement; `Ok(Some)` after the last run.
    fn finish_run(&mut self, run: &Run) -> Result<Option<Box<Report>>, Failure> {
        let rest_m = run.rest.iter().sum::<f64>() / run.rest.len() as f64;
        match run.kind {
            RunKind::Direction => {}
            RunKind::Delay => {
                let d = ramp_delay_s(&run.cruise, &run.ramp, run.ramp_len_s)
                    .filter(|d| *d > 0.0 && *d < 2.0)
                    .ok_or(Failure::FitFailed)?;
                let _ = run.ramp_t0_s;
                self.delays_s.push(d);
            }
            RunKind::Brake(v) => {
                let d = (rest_m - run.brake_start_m) * run.dir;
                if !(d.is_finite() && d > 0.0) {
                    return Err(Failure::FitFailed);
                }
                if let Some(row) = self.brakes.iter_mut().find(|r| r.0 == v) {
                    row.1.push(d);
                }
            }
        }
        if self.next < self.plan.len() {
            return Ok(None);
        }
        self.finished = true;
        let rows = self
            .brakes
            .iter()
            .map(|(v, runs)| BrakeRow::of(*v, runs))
            .collect::<Option<Vec<_>>>()
            .ok_or(Failure::FitFailed)?;
        Ok(Some(Box::new(Report::new(
            &self.axis,
            &self.delays_s,
            rows,
            self.rope_m,
            self.a0_mps2,
            self.params.config_dead_time_s,
            self.last_now_s - self.started_s,
        )?)))
    }
}

/// Fail when the laser has gone [`DIRECTION_FAIL_M`] against the reference.
fn check_direction(along_m: f64) -> Result<(), Failure> {
    if along_m <= -DIRECTION_FAIL_M {
        Err(Failure::SignWrong)
    } else {
        Ok(())
    }
}

/// `from` moved towards `to` by at most `step`.
fn toward(from: f64, to: f64, step: f64) -> f64 {
    if (to - from).abs() <= step {
        to
    } else {
        from + step.copysign(to - from)
    }
}
