//! The sequence against a small plant: a drive with dead time and a first-order lag
//! (optionally with its sign inverted), a laser read once per 10 ms cycle.

use super::*;
use crate::planner::sway_period_s;

const CYCLE_S: f64 = 0.01;
const SUB: usize = 10;

struct Drive {
    dead_s: f64,
    lag_s: f64,
    sign: f64,
    x_m: f64,
    v_mps: f64,
    /// References waiting out the dead time: (applies at, value).
    queue: std::collections::VecDeque<(f64, f64)>,
    r_now: f64,
    t_s: f64,
}

impl Drive {
    fn new(dead_s: f64, lag_s: f64, sign: f64, x_m: f64) -> Self {
        Self {
            dead_s,
            lag_s,
            sign,
            x_m,
            v_mps: 0.0,
            queue: Default::default(),
            r_now: 0.0,
            t_s: 0.0,
        }
    }
    /// One cycle with reference `r` (applied after the dead time).
    fn cycle(&mut self, r: f64) {
        self.queue.push_back((self.t_s + self.dead_s, r));
        let h = CYCLE_S / SUB as f64;
        for _ in 0..SUB {
            while self.queue.front().is_some_and(|q| q.0 <= self.t_s + 1e-12) {
                self.r_now = self.queue.pop_front().map_or(0.0, |q| q.1);
            }
            let target = self.sign * self.r_now;
            if self.lag_s > 0.0 {
                self.v_mps += (target - self.v_mps) * (h / self.lag_s).min(1.0);
            } else {
                self.v_mps = target;
            }
            self.x_m += self.v_mps * h;
            self.t_s += h;
        }
    }
}

struct Outcome {
    event: Option<StepEvent>,
    max_step_mps: f64,
    min_x: f64,
    max_x: f64,
    cycles: usize,
}

fn params(limits: (f64, f64)) -> CommissionParams {
    CommissionParams {
        v_min_mps: 0.1,
        v_max_mps: 1.0,
        config_dead_time_s: 0.15,
        limits_m: limits,
        delay_runs: 4,
        brake_speeds_mps: vec![0.08, 0.1, 0.12, 0.15],
    }
}

/// Run a sequence to its end (or `abort_at_s`) against `drive`.
fn run(p: CommissionParams, drive: &mut Drive, abort_at_s: Option<f64>) -> Outcome {
    let rope = 4.0;
    let mut c = Commissioner::start("trolley", p, 0.0, drive.x_m, rope).expect("room");
    let mut out = Outcome {
        event: None,
        max_step_mps: 0.0,
        min_x: drive.x_m,
        max_x: drive.x_m,
        cycles: 0,
    };
    let mut last_ref = 0.0;
    let mut k = 0usize;
    while c.is_moving() && k < 60_000 {
        let now_s = k as f64 * CYCLE_S;
        if abort_at_s.is_some_and(|t| now_s >= t) {
            c.abort(Failure::Stopped);
        }
        // The laser value of half a cycle ago, stamped when it arrived.
        let s = Sample {
            now_s,
            position_m: drive.x_m,
            stamp_s: now_s - 0.5 * CYCLE_S,
            rope_length_m: rope,
            rope_ok: true,
        };
        let step = c.step(&s);
        if step.event.is_some() && out.event.is_none() {
            out.event = step.event;
        }
        out.max_step_mps = out.max_step_mps.max((step.speed_ref_mps - last_ref).abs());
        last_ref = step.speed_ref_mps;
        drive.cycle(step.speed_ref_mps);
        out.min_x = out.min_x.min(drive.x_m);
        out.max_x = out.max_x.max(drive.x_m);
        k += 1;
    }
    assert!(!c.is_moving(), "the sequence ended");
    assert_eq!(last_ref, 0.0, "ends at rest");
    out.cycles = k;
    out
}

fn a0() -> f64 {
    1.0 / sway_period_s(4.0)
}

#[test]
fn a_healthy_drive_is_measured_within_its_delay_and_braking() {
    let mut d = Drive::new(0.15, 0.05, 1.0, 10.0);
    let o = run(params((0.0, 30.0)), &mut d, None);
    let Some(StepEvent::Finished(r)) = o.event else {
        panic!("finished: {:?}", o.event);
    };
    // Dead time + lag + the 10 ms reference hold's half, less the half cycle the
    // laser's stamp is early in this plant.
    let want = 0.15 + 0.05 + 0.005 - 0.005;
    assert!(
        (r.dead_time_s - want).abs() < 0.01,
        "{} vs {want}",
        r.dead_time_s
    );
    assert_eq!(r.delay_runs_s.len(), 4);
    assert_eq!(r.braking_table.len(), 4);
    for row in &r.braking_table {
        let v = row.v_b_mps;
        // Ramp distance + the delay's travel (the brake-start laser value is half a
        // cycle old) at v.
        let ideal = v * v / (2.0 * a0()) + v * want;
        assert!(
            (row.d_b_m - ideal).abs() < 0.1 * ideal,
            "{v}: {} vs {ideal}",
            row.d_b_m
        );
        assert_eq!(row.runs_m.len(), 2);
    }
    assert!(
        o.max_step_mps <= a0() * CYCLE_S + 1e-9,
        "ramped: {}",
        o.max_step_mps
    );
    let snippet = r.to_toml();
    let parsed: toml::Table = snippet.parse().expect("valid TOML");
    let axis = &parsed["axes"]["trolley"];
    assert!(axis["dead_time_s"].as_float().is_some());
    assert_eq!(axis["braking_table"].as_array().map(Vec::len), Some(4));
    assert_eq!(axis["braking_table_rope_length"].as_float(), Some(4.0));
}

#[test]
fn a_wrong_sign_fails_within_centimetres_and_ramps_down() {
    let mut d = Drive::new(0.15, 0.05, -1.0, 10.0);
    let o = run(params((0.0, 30.0)), &mut d, None);
    assert_eq!(o.event, Some(StepEvent::Failed(Failure::SignWrong)));
    let travel = (o.max_x - 10.0).max(10.0 - o.min_x);
    assert!(travel < 0.1, "travelled {travel} m");
    assert!(o.max_step_mps <= a0() * CYCLE_S + 1e-9);
}

#[test]
fn an_axis_that_does_not_move_fails_no_motion() {
    let mut d = Drive::new(0.15, 0.05, 0.0, 10.0);
    let o = run(params((0.0, 30.0)), &mut d, None);
    assert_eq!(o.event, Some(StepEvent::Failed(Failure::NoMotion)));
}

#[test]
fn no_room_is_refused_before_moving_and_runs_go_where_the_room_is() {
    assert_eq!(
        Commissioner::start("t", params((0.0, 1.0)), 0.0, 0.5, 4.0).err(),
        Some(Failure::NoRoom)
    );
    // Near the upper limit: every run goes down first and the axis stays inside.
    let limits = (0.0, 5.0);
    let mut d = Drive::new(0.15, 0.05, 1.0, 4.9);
    let o = run(params(limits), &mut d, None);
    assert!(
        matches!(o.event, Some(StepEvent::Finished(_))),
        "{:?}",
        o.event
    );
    assert!(
        o.min_x >= limits.0 && o.max_x <= limits.1,
        "{} .. {}",
        o.min_x,
        o.max_x
    );
}

#[test]
fn an_abort_ramps_to_zero_and_reports_nothing() {
    let mut d = Drive::new(0.15, 0.05, 1.0, 10.0);
    let o = run(params((0.0, 30.0)), &mut d, Some(12.0));
    assert_eq!(o.event, None);
    assert!(o.max_step_mps <= a0() * CYCLE_S + 1e-9);
    // 12 s, then at most 0.4 m/s ramped down at a0 (1.6 s).
    assert!(o.cycles < 1370, "{}", o.cycles);
}

#[test]
fn a_rope_change_fails_the_sequence() {
    let mut c = Commissioner::start("t", params((0.0, 30.0)), 0.0, 10.0, 4.0).expect("room");
    let s = Sample {
        now_s: 0.01,
        position_m: 10.0,
        stamp_s: 0.005,
        rope_length_m: 5.0,
        rope_ok: true,
    };
    assert_eq!(
        c.step(&s).event,
        Some(StepEvent::Failed(Failure::RopeChanged))
    );
}

#[test]
fn the_steps_count_every_run() {
    let p = params((0.0, 30.0));
    assert_eq!(p.steps(), 13);
    let c = Commissioner::start("t", p, 0.0, 10.0, 4.0).expect("room");
    assert_eq!(c.progress().of, 13);
}
