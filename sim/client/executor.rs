//! The scenario executor: timed events, sequential steps, commands issued.

use std::time::{Duration, Instant};

use super::axis::Pending;
use super::Sim;
use crate::report::CommandRecord;
use crate::scenario::Step;

/// What the sequential part of the scenario is doing.
pub(super) enum Exec {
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
    Sleep {
        step: usize,
        until_s: f64,
    },
    Done,
}

impl Sim<'_> {
    pub(super) fn axis_index(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }

    /// Change the command words: target (for a move), command, then a new seq.
    pub(super) fn issue(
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
        if let Some(tg) = target_m {
            a.target_m = tg;
        }
        a.command = command;
        a.seq = a.seq.wrapping_add(1);
        a.commands.push(CommandRecord {
            t_s,
            command,
            seq: a.seq,
            target_m: a.target_m,
            result: None,
        });
        a.pending = Some(Pending {
            seq: a.seq,
            issued_t_s: t_s,
            record: a.commands.len() - 1,
            expect_result,
        });
        let what = match command {
            1 => format!("{}: move to {:.3} m (seq {})", a.name, a.target_m, a.seq),
            2 => format!("{}: controlled stop (seq {})", a.name, a.seq),
            3 => format!("{}: reset fault (seq {})", a.name, a.seq),
            4 => format!("{}: forget what was learned (seq {})", a.name, a.seq),
            c => format!("{}: command {c} (seq {})", a.name, a.seq),
        };
        self.event(t_s, what);
    }

    pub(super) async fn fire_timed(&mut self, t_s: f64, now: Instant) {
        for i in 0..self.scenario.steps.len() {
            if self.fired.get(i).copied().unwrap_or(true) {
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
            if let Some(f) = self.fired.get_mut(i) {
                *f = true;
            }
            match step.clone() {
                Step::Stop {
                    axis,
                    expect_result,
                    ..
                } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        self.issue(ai, 2, None, expect_result, t_s);
                    }
                }
                Step::HeartbeatStop { .. } => {
                    self.heartbeat_stopped = true;
                    self.event(t_s, "fault: plc.heartbeat stops changing");
                }
                Step::LaserJump { axis, jump_m, .. } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_offset_m += jump_m;
                        }
                        self.event(t_s, format!("fault: {axis} laser jumps by {jump_m} m"));
                    }
                }
                Step::LaserStuck { axis, .. } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_stuck_m = Some(a.plant.laser_position_m() + a.laser_offset_m);
                        }
                        self.event(t_s, format!("fault: {axis} laser stuck"));
                    }
                }
                Step::LaserNan {
                    axis, duration_s, ..
                } => {
                    if let Some(ai) = self.axis_index(&axis) {
                        if let Some(a) = self.axes.get_mut(ai) {
                            a.laser_nan_until_s = Some(t_s + duration_s.unwrap_or(f64::INFINITY));
                        }
                        self.event(t_s, format!("fault: {axis} laser sends NaN"));
                    }
                }
                Step::DropConnection { down_s, .. } => {
                    self.disconnect(now, t_s, "fault: connection dropped by the PLC")
                        .await;
                    let down_s = down_s.filter(|d| d.is_finite()).unwrap_or(0.0);
                    let down = Duration::try_from_secs_f64(down_s.clamp(0.0, 3600.0))
                        .unwrap_or(Duration::ZERO);
                    self.link.down_until = Some(now + down);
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
                Step::Move { .. }
                | Step::Reset { .. }
                | Step::Forget { .. }
                | Step::Wait { .. } => {}
            }
        }
    }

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
    pub(super) fn advance(&mut self, mut exec: Exec, t_s: f64) -> Exec {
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
                        if let Some(f) = self.fired.get_mut(i) {
                            *f = true;
                        }
                        match step {
                            Step::Move {
                                axis,
                                target_m,
                                wait,
                                expect_result,
                            } => match self.axis_index(&axis) {
                                Some(ai) => {
                                    self.issue(ai, 1, Some(target_m), expect_result, t_s);
                                    Exec::AwaitAck {
                                        step: i,
                                        axis: ai,
                                        wait,
                                    }
                                }
                                None => Exec::Next(i + 1),
                            },
                            Step::Forget {
                                axis,
                                expect_result,
                            } => match self.axis_index(&axis) {
                                Some(ai) => {
                                    self.issue(ai, 4, None, expect_result, t_s);
                                    Exec::AwaitAck {
                                        step: i,
                                        axis: ai,
                                        wait: false,
                                    }
                                }
                                None => Exec::Next(i + 1),
                            },
                            Step::Reset {
                                axis,
                                expect_result,
                            } => match self.axis_index(&axis) {
                                Some(ai) => {
                                    self.issue(ai, 3, None, expect_result, t_s);
                                    Exec::AwaitAck {
                                        step: i,
                                        axis: ai,
                                        wait: false,
                                    }
                                }
                                None => Exec::Next(i + 1),
                            },
                            Step::Wait { wait_s } => Exec::Sleep {
                                step: i,
                                until_s: t_s + wait_s,
                            },
                            _ => Exec::Next(i + 1),
                        }
                    }
                }
                Exec::AwaitAck { step, axis, wait } => {
                    let Some(a) = self.axes.get(axis) else {
                        return Exec::Next(step + 1);
                    };
                    if a.pending.is_some() {
                        return Exec::AwaitAck { step, axis, wait };
                    }
                    let accepted = a.commands.last().and_then(|c| c.result) == Some(0);
                    if wait && accepted {
                        Exec::AwaitDone { step, axis }
                    } else {
                        Exec::Next(step + 1)
                    }
                }
                Exec::AwaitDone { step, axis } => {
                    let Some(a) = self.axes.get(axis) else {
                        return Exec::Next(step + 1);
                    };
                    if !a.at_rest {
                        return Exec::AwaitDone { step, axis };
                    }
                    Exec::Next(step + 1)
                }
                Exec::Sleep { step, until_s } => {
                    if t_s < until_s {
                        return Exec::Sleep { step, until_s };
                    }
                    Exec::Next(step + 1)
                }
            }
        }
    }
}
