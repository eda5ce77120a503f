//! The scenario executor: timed events (faults, stops) fire at their time,
//! sequential steps (moves, resets, waits) run one after the other, each
//! waiting for its `command_ack` (and, with `wait`, for the axis at rest).

use std::time::{Duration, Instant};

use crane_core::contract::command;

use super::Sim;
use crate::scenario::Step;

/// Where the sequential part of the scenario is.
enum Exec {
    Next(usize),
    AwaitAck {
        step: usize,
        axis: usize,
        wait: bool,
    },
    AwaitDone {
        step: usize,
        axis: usize,
    },
    /// A manual step: until the release, then until the axis is at rest.
    AwaitManual {
        step: usize,
        axis: usize,
        release_at_s: f64,
    },
    Sleep {
        step: usize,
        until_s: f64,
    },
    /// A destination step: `<axis>.destination` written at `written_s`; the
    /// commands follow once it has surely arrived.
    ArmDestination {
        step: usize,
        axes: Vec<usize>,
        written_s: f64,
        wait: bool,
        expect_result: Option<u16>,
    },
    /// Commands on several axes at once: until every ack (and, with `wait`
    /// and one accepted, until all are at rest).
    AwaitAll {
        step: usize,
        axes: Vec<usize>,
        wait: bool,
    },
    Done,
}

/// Wait this long between writing `<axis>.destination` and the command: the
/// destination registers are a later FC16 than the command words, and the
/// daemon must not take the command with the old id.
const DESTINATION_LEAD_S: f64 = 0.05;

/// The scenario's progress: the sequential position and which steps fired.
pub(super) struct Script {
    at: Exec,
    fired: Vec<bool>,
}

impl Script {
    pub(super) fn new(steps: usize) -> Self {
        Self {
            at: Exec::Next(0),
            fired: vec![false; steps],
        }
    }

    /// Every sequential step ran and every timed step fired.
    pub(super) fn finished(&self) -> bool {
        matches!(self.at, Exec::Done) && self.fired.iter().all(|f| *f)
    }
}

impl Sim<'_> {
    fn axis_index(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }

    /// Change an axis's command words (see [`super::axis::AxisSim::issue`]).
    fn issue(
        &mut self,
        axis: usize,
        command: u16,
        target_m: Option<f64>,
        expect_result: Option<u16>,
        t_s: f64,
    ) {
        let Some(a) = self.axes.get_mut(axis) else {
            return;
        };
        let what = a.issue(command, target_m, expect_result, t_s);
        self.event(t_s, what);
    }

    /// Run the scenario for this cycle: fire the timed steps that are due,
    /// then advance the sequential steps as far as they go.
    pub(super) async fn run_script(&mut self, t_s: f64, now: Instant) {
        self.fire_timed(t_s, now).await;
        let at = std::mem::replace(&mut self.script.at, Exec::Done);
        self.script.at = self.advance(at, t_s);
    }

    /// Fire the timed steps (`at_s`) that are due.
    pub(super) async fn fire_timed(&mut self, t_s: f64, now: Instant) {
        for i in 0..self.scenario.steps.len() {
            if self.script.fired.get(i).copied().unwrap_or(true) {
                continue;
            }
            let Some(step) = self.scenario.steps.get(i) else {
                continue;
            };
            let Some(at) = step.at_s() else {
                // Sequential steps are "fired" by the executor.
                continue;
            };
            if t_s < at {
                continue;
            }
            if let Some(f) = self.script.fired.get_mut(i) {
                *f = true;
            }
            match step.clone() {
                Step::Stop {
                    axis,
                    expect_result,
                    ..
                } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        self.issue(ai, command::STOP, None, expect_result, t_s);
                    }
                }
                Step::HeartbeatStop { .. } => {
                    self.heartbeat_stopped = true;
                    self.event(t_s, "fault: plc.heartbeat stops changing");
                }
                Step::LaserJump { axis, jump_m, .. } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_jump(jump_m);
                        }
                        self.event(t_s, format!("fault: {axis} laser jumps by {jump_m} m"));
                    }
                }
                Step::LaserStuck { axis, .. } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_stick();
                        }
                        self.event(t_s, format!("fault: {axis} laser stuck"));
                    }
                }
                Step::LaserNan {
                    axis, duration_s, ..
                } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_nan_until(t_s + duration_s.unwrap_or(f64::INFINITY));
                        }
                        self.event(t_s, format!("fault: {axis} laser sends NaN"));
                    }
                }
                Step::Hoist {
                    to_m, speed_mps, ..
                } => {
                    for a in &mut self.axes {
                        a.hoist(to_m, speed_mps);
                    }
                    self.event(t_s, format!("hoist to {to_m} m at {speed_mps} m/s"));
                }
                Step::DropConnection { down_s, .. } => {
                    self.disconnect(now, t_s, "fault: connection dropped by the PLC")
                        .await;
                    let down_s = down_s.filter(|d| d.is_finite()).unwrap_or(0.0);
                    let down = Duration::try_from_secs_f64(down_s.clamp(0.0, 3600.0))
                        .unwrap_or(Duration::ZERO);
                    self.link.hold_down(now + down);
                }
                Step::RestartDaemon { .. } => {
                    if let Some(mut d) = self.daemon.take() {
                        self.event(
                            t_s,
                            "fault: daemon killed (SIGKILL), restarting on the same port",
                        );
                        self.restart = Some(tokio::task::spawn_blocking(move || {
                            let r = d.restart().map_err(|e| e.to_string());
                            (d, r)
                        }));
                    }
                }
                Step::SwaySensorFreeze {
                    axis, duration_s, ..
                } => {
                    let d = duration_s.unwrap_or(f64::INFINITY);
                    if let Some(a) = self.axis_index(&axis).and_then(|i| self.axes.get_mut(i)) {
                        a.freeze_sway_sensor(d);
                    }
                    self.event(t_s, format!("fault: {axis} sway sensor stops (seq frozen)"));
                }
                Step::SwaySensorNan {
                    axis, duration_s, ..
                } => {
                    let d = duration_s.unwrap_or(f64::INFINITY);
                    if let Some(a) = self.axis_index(&axis).and_then(|i| self.axes.get_mut(i)) {
                        a.sway_sensor_nan(d);
                    }
                    self.event(t_s, format!("fault: {axis} sway sensor reads NaN"));
                }
                Step::Gust {
                    axis,
                    duration_s,
                    accel_mps2,
                    ..
                } => {
                    if let Some(a) = self.axis_index(&axis).and_then(|i| self.axes.get_mut(i)) {
                        a.gust(accel_mps2, duration_s);
                    }
                    self.event(
                        t_s,
                        format!("gust on the {axis} load: {accel_mps2} m/s² for {duration_s} s"),
                    );
                }
                Step::Move { .. }
                | Step::Reset { .. }
                | Step::Forget { .. }
                | Step::Wait { .. }
                | Step::Manual { .. }
                | Step::Commission { .. }
                | Step::Damp { .. }
                | Step::Destination { .. } => {}
            }
        }
    }

    /// Take the daemon back once its restart (`restart_daemon`) finished.
    pub(super) async fn poll_restart(&mut self, t_s: f64) {
        if self.restart.as_ref().is_some_and(|h| h.is_finished()) {
            if let Some(h) = self.restart.take() {
                match h.await {
                    Ok((d, Ok(()))) => {
                        self.event(t_s, format!("daemon restarted on {}", d.addr()));
                        self.daemon = Some(d);
                    }
                    Ok((d, Err(e))) => {
                        self.failures.push(format!("daemon restart failed: {e}"));
                        self.daemon = Some(d);
                    }
                    Err(e) => self.failures.push(format!("daemon restart task: {e}")),
                }
            }
        }
    }

    /// Advance the sequential steps as far as they can go this cycle.
    fn advance(&mut self, mut exec: Exec, t_s: f64) -> Exec {
        loop {
            exec = match exec {
                Exec::Done => return Exec::Done,
                Exec::Next(i) => {
                    let Some(step) = self.scenario.steps.get(i).cloned() else {
                        return Exec::Done;
                    };
                    if step.at_s().is_some() {
                        Exec::Next(i + 1)
                    } else {
                        if let Some(f) = self.script.fired.get_mut(i) {
                            *f = true;
                        }
                        self.begin(i, step, t_s)
                    }
                }
                Exec::AwaitAck { step, axis, wait } => {
                    let Some(a) = self.axes.get(axis) else {
                        return Exec::Next(step + 1);
                    };
                    if a.awaiting_ack() {
                        return Exec::AwaitAck { step, axis, wait };
                    }
                    if wait && a.last_accepted() {
                        Exec::AwaitDone { step, axis }
                    } else {
                        Exec::Next(step + 1)
                    }
                }
                Exec::AwaitDone { step, axis } => {
                    let Some(a) = self.axes.get(axis) else {
                        return Exec::Next(step + 1);
                    };
                    if !a.at_rest() {
                        return Exec::AwaitDone { step, axis };
                    }
                    Exec::Next(step + 1)
                }
                Exec::AwaitManual {
                    step,
                    axis,
                    release_at_s,
                } => {
                    let rest = self.axes.get(axis).is_none_or(|a| a.at_rest());
                    if t_s < release_at_s || !rest {
                        return Exec::AwaitManual {
                            step,
                            axis,
                            release_at_s,
                        };
                    }
                    self.event(t_s, "manual: at rest after the release".to_string());
                    Exec::Next(step + 1)
                }
                Exec::Sleep { step, until_s } => {
                    if t_s < until_s {
                        return Exec::Sleep { step, until_s };
                    }
                    Exec::Next(step + 1)
                }
                Exec::ArmDestination {
                    step,
                    axes,
                    written_s,
                    wait,
                    expect_result,
                } => {
                    if t_s < written_s + DESTINATION_LEAD_S {
                        return Exec::ArmDestination {
                            step,
                            axes,
                            written_s,
                            wait,
                            expect_result,
                        };
                    }
                    for &ai in &axes {
                        self.issue(ai, command::DESTINATION, None, expect_result, t_s);
                    }
                    Exec::AwaitAll { step, axes, wait }
                }
                Exec::AwaitAll { step, axes, wait } => {
                    let all = |f: &dyn Fn(&super::axis::AxisSim) -> bool| {
                        axes.iter().all(|&i| self.axes.get(i).is_none_or(f))
                    };
                    if !all(&|a| !a.awaiting_ack()) {
                        return Exec::AwaitAll { step, axes, wait };
                    }
                    let accepted = axes
                        .iter()
                        .any(|&i| self.axes.get(i).is_some_and(|a| a.last_accepted()));
                    if wait && accepted && !all(&|a| a.at_rest()) {
                        return Exec::AwaitAll { step, axes, wait };
                    }
                    Exec::Next(step + 1)
                }
            }
        }
    }

    /// Start sequential step `i`: issue its command (then await the ack) or sleep.
    fn begin(&mut self, i: usize, step: Step, t_s: f64) -> Exec {
        let (axis, command, target_m, expect_result, wait) = match step {
            Step::Move {
                axis,
                target_m,
                wait,
                expect_result,
            } => (axis, command::MOVE, Some(target_m), expect_result, wait),
            Step::Forget {
                axis,
                expect_result,
            } => (axis, command::FORGET, None, expect_result, false),
            Step::Reset {
                axis,
                expect_result,
            } => (axis, command::RESET, None, expect_result, false),
            Step::Commission {
                axis,
                expect_result,
            } => (axis, command::COMMISSION, None, expect_result, true),
            Step::Damp {
                axis,
                expect_result,
            } => (axis, command::DAMP_SWAY, None, expect_result, true),
            Step::Wait { wait_s } => {
                return Exec::Sleep {
                    step: i,
                    until_s: t_s + wait_s,
                }
            }
            Step::Destination {
                axes,
                id,
                wait,
                expect_result,
            } => {
                let mut found = Vec::new();
                for name in &axes {
                    let ok = self
                        .axis_index(name)
                        .filter(|&ai| self.axes.get_mut(ai).is_some_and(|a| a.set_destination(id)));
                    match ok {
                        Some(ai) => found.push(ai),
                        None => self.failures.push(format!(
                            "{name}: no such axis, or the daemon's map has no {name}.destination"
                        )),
                    }
                }
                self.event(t_s, format!("{}: destination {id}", axes.join(", ")));
                return Exec::ArmDestination {
                    step: i,
                    axes: found,
                    written_s: t_s,
                    wait,
                    expect_result,
                };
            }
            Step::Manual {
                axis,
                speeds,
                release_s,
            } => {
                let Some(ai) = self.axis_index(&axis) else {
                    return Exec::Next(i + 1);
                };
                let ok = self
                    .axes
                    .get_mut(ai)
                    .is_some_and(|a| a.start_manual(t_s, speeds, release_s));
                if !ok {
                    self.failures.push(format!(
                        "{axis}: the daemon's map has no manual-mode registers"
                    ));
                }
                self.event(
                    t_s,
                    format!("{axis}: manual mode, joystick script for {release_s} s"),
                );
                return Exec::AwaitManual {
                    step: i,
                    axis: ai,
                    release_at_s: t_s + super::axis::ARM_S + release_s,
                };
            }
            _ => return Exec::Next(i + 1),
        };
        match self.axis_index(&axis) {
            Some(ai) => {
                self.issue(ai, command, target_m, expect_result, t_s);
                Exec::AwaitAck {
                    step: i,
                    axis: ai,
                    wait,
                }
            }
            None => Exec::Next(i + 1),
        }
    }
}
