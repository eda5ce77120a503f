//! The end-of-run report: per axis what the plant really did (true position,
//! sway) and what the daemon said (stage, fault), the events seen, and the
//! scenario's expectations checked against them.

use std::fmt;

use serde::Serialize;

use crate::scenario::{Expect, Scenario};
use crate::trace::Trace;

/// One command issued through the handshake.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandRecord {
    pub t_s: f64,
    pub command: u16,
    pub seq: u16,
    pub target_m: f64,
    /// `command_result` once acknowledged; `None` when no ack came.
    pub result: Option<u16>,
}

/// The daemon's learning registers (`<axis>.learned_*`) as read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Learned {
    pub delay_s: f64,
    pub speed_ratio: f64,
    pub moves: u16,
}

/// One accepted move, measured on the plant when the axis came to rest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveRecord {
    /// 1-based, in the order the moves ended.
    pub n: usize,
    pub target_m: f64,
    /// |true position − target| at rest, mm.
    pub error_mm: f64,
    /// Residual sway amplitude at rest, deg (includes sway the move started with).
    pub residual_sway_deg: f64,
    /// The sway this move added: the state at rest minus the free swing of the
    /// sway it started with, deg (= residual when it started at rest).
    pub added_sway_deg: f64,
    pub time_s: f64,
    pub final_stage: u16,
    /// The learned registers when the move was accepted (what it started with).
    pub learned_before: Learned,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisReport {
    pub axis: String,
    /// Target of the last accepted move, m.
    pub target_m: Option<f64>,
    pub initial_position_m: f64,
    /// The plant's true position after settling, m.
    pub final_position_m: f64,
    /// |final_position_m − target_m|, mm.
    pub final_error_mm: Option<f64>,
    /// The laser's last reading, m.
    pub final_laser_m: f64,
    /// Residual sway amplitude at the end, deg.
    pub residual_sway_deg: f64,
    /// Largest |sway| during the run, deg.
    pub max_sway_deg: f64,
    /// From the last accepted move until the daemon reported the axis at
    /// rest (arrived, idle or faulted), s.
    pub move_time_s: Option<f64>,
    /// Every non-zero `<axis>.fault` value seen, in order of appearance.
    pub faults_seen: Vec<u16>,
    /// The plant's true position and speed when the first fault was read (the
    /// run-on after it is `final_position_m` − this), m and m/s.
    pub position_at_first_fault_m: Option<f64>,
    pub speed_at_first_fault_mps: Option<f64>,
    /// The plant's true position's extremes over the run, m.
    pub min_position_m: f64,
    pub max_position_m: f64,
    pub final_fault: u16,
    pub final_stage: u16,
    /// Largest change of the speed reference between two reads, per 10 ms control
    /// cycle (a read spanning n ≤ 10 cycles on a loaded machine counts Δ/n), m/s.
    pub max_ref_step_mps: f64,
    /// Largest |speed reference| read, m/s.
    pub max_speed_ref_mps: f64,
    /// The drive stands still at the end.
    pub stopped: bool,
    pub commands: Vec<CommandRecord>,
    /// The learning registers at the end.
    pub learned: Learned,
    /// Every move that came to rest, in order.
    pub moves: Vec<MoveRecord>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    pub t_s: f64,
    pub what: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub scenario: String,
    pub duration_s: f64,
    pub cycles: u64,
    /// PLC cycles that started more than one cycle late.
    pub late_cycles: u64,
    /// The longest PLC cycle once the scenario started, s: far above the configured cycle, crane-sim
    /// itself was starved of CPU (its crane ran on with the reference held and the
    /// laser unread, which no real PLC does).
    pub longest_cycle_s: f64,
    pub connects: u32,
    pub modbus_exceptions: u32,
    /// The PLC-side watchdog saw `controller.heartbeat` stop for 500 ms.
    pub daemon_lost: bool,
    pub axes: Vec<AxisReport>,
    pub events: Vec<Event>,
    /// Unmet expectations (and run-level failures such as a timeout).
    pub failures: Vec<String>,
    pub passed: bool,
    /// The daemon answered and the scenario ran (false: nothing was tested).
    pub started: bool,
    /// The file with the whole log of the daemon crane-sim started, if any.
    pub daemon_log: Option<String>,
    /// The load against the daemon's protected zones (`None`: it has none).
    pub zones: Option<ZoneReport>,
}

/// How close the simulated load (trolley + l·sin θ per axis) came to the
/// protected zones grown by their clearance, over every PLC cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneReport {
    /// Smallest distance from the load to any grown zone, m (0 when inside).
    pub closest_m: f64,
    /// Which zone and when, at the load's closest approach.
    pub closest_zone: String,
    pub closest_t_s: f64,
    /// The first cycle the load was inside one, as a failure line.
    pub entered: Option<String>,
}

impl Report {
    pub fn axis(&self, name: &str) -> Option<&AxisReport> {
        self.axes.iter().find(|a| a.axis == name)
    }

    /// Check the scenario's `expect` entries; sets `failures` and `passed`.
    pub fn check(&mut self, scenario: &Scenario, trace: &Trace) {
        for e in &scenario.expect {
            let mut fails = check_one(self, e, trace);
            self.failures.append(&mut fails);
        }
        self.passed = self.failures.is_empty();
    }
}

fn check_one(report: &Report, e: &Expect, trace: &Trace) -> Vec<String> {
    let mut f = Vec::new();
    let Some(a) = report.axis(&e.axis) else {
        return vec![format!("{}: no such axis in the report", e.axis)];
    };
    if let Some(max) = e.final_error_max_mm {
        match a.final_error_mm {
            Some(err) if err <= max => {}
            Some(err) => f.push(format!("{}: final error {err:.1} mm > {max} mm", a.axis)),
            None => f.push(format!("{}: no accepted move, so no final error", a.axis)),
        }
    }
    let (axis, sway, max_sway) = (&a.axis, a.residual_sway_deg, a.max_sway_deg);
    at_most(&mut f, sway, e.residual_sway_max_deg, |max| {
        format!("{axis}: residual sway {sway:.2}° > {max}°")
    });
    at_most(&mut f, max_sway, e.max_sway_max_deg, |max| {
        format!("{axis}: max sway {max_sway:.2}° > {max}°")
    });
    let (fault, stage) = (a.final_fault, a.final_stage);
    equal(&mut f, fault, e.fault, |code| {
        format!("{axis}: fault {fault} at the end, expected {code}")
    });
    equal(&mut f, stage, e.stage, |want| {
        format!("{axis}: stage {stage} at the end, expected {want}")
    });
    let step = a.max_ref_step_mps;
    at_most(&mut f, step, e.max_ref_step_mps, |max| {
        format!("{axis}: speed reference jumped by {step:.3} m/s between reads (> {max})")
    });
    let lost = report.daemon_lost;
    equal(&mut f, lost, e.daemon_lost, |expected| {
        format!("daemon lost = {lost}, expected {expected}")
    });
    match (e.after_s, e.max_travel_m) {
        (Some(after), Some(max)) => {
            let idx = trace.axes.iter().position(|x| *x == a.axis);
            let rows: Vec<f64> = idx
                .map(|i| {
                    trace
                        .axis_rows(i)
                        .filter(|r| r.t_s >= after)
                        .map(|r| r.position_m)
                        .collect()
                })
                .unwrap_or_default();
            match rows.first() {
                Some(&p0) => {
                    let travel = rows.iter().map(|p| (p - p0).abs()).fold(0.0, f64::max);
                    if travel > max {
                        f.push(format!(
                            "{}: moved {travel:.3} m after t = {after} s (> {max} m)",
                            a.axis
                        ));
                    }
                }
                None => f.push(format!("{}: the run ended before t = {after} s", a.axis)),
            }
        }
        (None, None) => {}
        _ => f.push(format!("{}: after_s and max_travel_m go together", a.axis)),
    }
    if let Some(max) = e.position_max_m {
        let idx = trace.axes.iter().position(|x| *x == a.axis);
        let top = idx
            .map(|i| {
                trace
                    .axis_rows(i)
                    .map(|r| r.position_m)
                    .fold(f64::MIN, f64::max)
            })
            .unwrap_or(f64::MIN);
        if top > max {
            f.push(format!("{}: reached {top:.3} m (> {max} m)", a.axis));
        }
    }
    let end = a.final_position_m;
    at_most(&mut f, -end, e.final_position_min_m.map(|m| -m), |_| {
        format!(
            "{}: ended at {end:.3} m, below {:?} m",
            a.axis, e.final_position_min_m
        )
    });
    at_most(&mut f, end, e.final_position_max_m, |max| {
        format!("{}: ended at {end:.3} m, above {max} m", a.axis)
    });
    check_learning(a, e, &mut f);
    if !a.stopped {
        f.push(format!("{}: still moving at the end", a.axis));
    }
    f
}

/// The learning registers and the per-move figures (`from_move` on).
fn check_learning(a: &AxisReport, e: &Expect, f: &mut Vec<String>) {
    let (axis, d, moves) = (&a.axis, a.learned.delay_s, a.learned.moves);
    if let Some(min) = e.learned_delay_min_s {
        if !within(min, d) {
            f.push(format!("{axis}: learned_delay_s {d:.3} s < {min} s"));
        }
    }
    at_most(f, d, e.learned_delay_max_s, |max| {
        format!("{axis}: learned_delay_s {d:.3} s > {max} s")
    });
    if let Some(min) = e.learned_moves_min {
        if a.learned.moves < min {
            f.push(format!(
                "{}: learned_moves {} < {min}",
                a.axis, a.learned.moves
            ));
        }
    }
    equal(f, moves, e.learned_moves, |n| {
        format!("{axis}: learned_moves {moves}, expected {n}")
    });
    if e.move_error_max_mm.is_none()
        && e.move_residual_sway_max_deg.is_none()
        && e.move_added_sway_max_deg.is_none()
    {
        return;
    }
    let from = e.from_move.unwrap_or(1);
    let checked: Vec<&MoveRecord> = a.moves.iter().filter(|m| m.n >= from).collect();
    if checked.is_empty() {
        f.push(format!("{}: no move {from} or later to check", a.axis));
    }
    for m in checked {
        let which = format!("{axis}: move {} (to {:.2} m)", m.n, m.target_m);
        let (err, added, residual) = (m.error_mm, m.added_sway_deg, m.residual_sway_deg);
        at_most(f, err, e.move_error_max_mm, |max| {
            format!("{which}: error {err:.1} mm > {max} mm")
        });
        at_most(f, added, e.move_added_sway_max_deg, |max| {
            format!("{which}: added sway {added:.2}° > {max}°")
        });
        at_most(f, residual, e.move_residual_sway_max_deg, |max| {
            format!("{which}: residual sway {residual:.2}° > {max}°")
        });
    }
}

/// `value <= max`, false for NaN (a NaN measurement never passes).
fn within(value: f64, max: f64) -> bool {
    value.partial_cmp(&max).is_some_and(|o| o.is_le())
}

/// A failure `why(max)` when the expectation sets a `max` that `value` is not within.
fn at_most(f: &mut Vec<String>, value: f64, max: Option<f64>, why: impl FnOnce(f64) -> String) {
    if let Some(max) = max.filter(|&m| !within(value, m)) {
        f.push(why(max));
    }
}

/// A failure `why(want)` when the expectation sets a value `got` is not.
fn equal<T: PartialEq + Copy>(
    f: &mut Vec<String>,
    got: T,
    want: Option<T>,
    why: impl FnOnce(T) -> String,
) {
    if let Some(want) = want.filter(|w| *w != got) {
        f.push(why(want));
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "—".into())
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "scenario {}: {:.1} s, {} PLC cycles ({} late, longest {:.0} ms), {} connect(s), {} Modbus exception(s){}",
            self.scenario,
            self.duration_s,
            self.cycles,
            self.late_cycles,
            1e3 * self.longest_cycle_s,
            self.connects,
            self.modbus_exceptions,
            if self.daemon_lost { ", daemon lost at least once" } else { "" }
        )?;
        if let Some(log) = &self.daemon_log {
            writeln!(f, "daemon log: {log}")?;
        }
        if let Some(z) = &self.zones {
            writeln!(
                f,
                "zones: the load came within {:.3} m of {} (grown by its clearance) at {:.2} s{}",
                z.closest_m,
                z.closest_zone,
                z.closest_t_s,
                z.entered
                    .as_deref()
                    .map_or(String::new(), |e| format!("; {e}"))
            )?;
        }
        writeln!(
            f,
            "{:<9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>7} {:>6} {:>6} {:>8}",
            "axis",
            "target m",
            "final m",
            "error mm",
            "resid °",
            "max °",
            "time s",
            "stage",
            "fault",
            "faults"
        )?;
        for a in &self.axes {
            let faults: Vec<String> = a.faults_seen.iter().map(u16::to_string).collect();
            writeln!(
                f,
                "{:<9} {:>9} {:>10.4} {:>10} {:>9.3} {:>9.3} {:>7} {:>6} {:>6} {:>8}",
                a.axis,
                opt(a.target_m, 3),
                a.final_position_m,
                opt(a.final_error_mm, 1),
                a.residual_sway_deg,
                a.max_sway_deg,
                opt(a.move_time_s, 2),
                a.final_stage,
                a.final_fault,
                if faults.is_empty() {
                    "-".into()
                } else {
                    faults.join(",")
                }
            )?;
        }
        for a in &self.axes {
            writeln!(
                f,
                "{}: learned delay {:.3} s, speed ratio {:.4}, {} move(s) learned from",
                a.axis, a.learned.delay_s, a.learned.speed_ratio, a.learned.moves
            )?;
            if a.moves.len() > 1 || a.learned.moves > 0 {
                for m in &a.moves {
                    writeln!(
                        f,
                        "  move {:>2} → {:>7.3} m: error {:>6.1} mm, residual {:>5.2}° (added {:>5.2}°), {:>5.1} s (started with delay {:.3} s, ratio {:.4}, {} learned)",
                        m.n,
                        m.target_m,
                        m.error_mm,
                        m.residual_sway_deg,
                        m.added_sway_deg,
                        m.time_s,
                        m.learned_before.delay_s,
                        m.learned_before.speed_ratio,
                        m.learned_before.moves
                    )?;
                }
            }
        }
        if !self.events.is_empty() {
            writeln!(f, "events:")?;
            for e in &self.events {
                writeln!(f, "  {:>7.2} s  {}", e.t_s, e.what)?;
            }
        }
        if self.passed {
            write!(f, "PASS: every expectation met")
        } else {
            writeln!(f, "FAIL:")?;
            for (i, m) in self.failures.iter().enumerate() {
                if i > 0 {
                    writeln!(f)?;
                }
                write!(f, "  {m}")?;
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceRow;

    fn axis(name: &str) -> AxisReport {
        AxisReport {
            axis: name.into(),
            target_m: Some(8.0),
            initial_position_m: 0.0,
            final_position_m: 8.003,
            final_error_mm: Some(3.0),
            final_laser_m: 8.003,
            residual_sway_deg: 0.2,
            max_sway_deg: 2.9,
            move_time_s: Some(20.0),
            faults_seen: vec![],
            position_at_first_fault_m: None,
            speed_at_first_fault_mps: None,
            min_position_m: 0.0,
            max_position_m: 0.0,
            final_fault: 0,
            final_stage: 6,
            max_ref_step_mps: 0.005,
            max_speed_ref_mps: 1.0,
            stopped: true,
            commands: vec![],
            learned: Learned {
                delay_s: 0.2,
                speed_ratio: 0.985,
                moves: 2,
            },
            moves: vec![],
        }
    }

    fn report() -> Report {
        Report {
            scenario: "t".into(),
            duration_s: 1.0,
            cycles: 100,
            late_cycles: 0,
            longest_cycle_s: 0.01,
            connects: 1,
            modbus_exceptions: 0,
            daemon_lost: false,
            axes: vec![axis("trolley")],
            events: vec![],
            failures: vec![],
            passed: false,
            started: true,
            daemon_log: None,
            zones: None,
        }
    }

    #[test]
    fn expectations_pass_and_fail_on_the_measured_values() {
        let trace = Trace {
            axes: vec!["trolley".into()],
            rows: [1.0, 1.0, 1.2]
                .iter()
                .enumerate()
                .map(|(i, &p)| TraceRow {
                    t_s: i as f64,
                    axis: 0,
                    speed_ref_mps: 0.0,
                    drive_ref_mps: 0.0,
                    speed_mps: 0.0,
                    position_m: p,
                    laser_m: p,
                    sway_rad: 0.0,
                    stage: 0,
                    request_mps: 0.0,
                    rope_length_m: 4.0,
                    fault: 0,
                    target_m: 8.0,
                    sway_estimate_deg: 0.0,
                    sway_sensor_deg: f64::NAN,
                })
                .collect(),
        };
        let mut s = crate::scenario::Scenario::from_toml(
            "name = \"t\"\nrope_length_m = 4.0\n[[expect]]\naxis = \"trolley\"\nfinal_error_max_mm = 5.0\nresidual_sway_max_deg = 0.5\nstage = 6\nfault = 0\n",
        )
        .expect("scenario");
        let mut r = report();
        r.check(&s, &trace);
        assert!(r.passed, "{:?}", r.failures);
        assert!(r.to_string().contains("PASS"));

        s.expect[0].final_error_max_mm = Some(2.0);
        s.expect[0].after_s = Some(0.5);
        s.expect[0].max_travel_m = Some(0.1);
        let mut r = report();
        r.check(&s, &trace);
        assert!(!r.passed);
        assert_eq!(r.failures.len(), 2, "{:?}", r.failures);
        assert!(r.to_string().contains("FAIL"));
    }
}
