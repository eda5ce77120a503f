//! The simulated Siemens PLC: a Modbus/TCP client (unit id 255, like an S7
//! MB_CLIENT) that runs one [`Plant`] per axis in real time.
//!
//! Every PLC cycle (default 10 ms, a tokio interval):
//! 1. step each plant by the real elapsed time with the reference the drive
//!    held since the last cycle;
//! 2. fire the scenario's timed events and advance its sequential steps
//!    (a command changes the local `<axis>.target/command/command_seq` image);
//! 3. write the whole PLC block — `plc.heartbeat` + 1, `hoist.rope_length`,
//!    every `<axis>.position` (the laser, with injected faults) and the command
//!    words — with one FC16 per contiguous run of PLC registers (one in the
//!    default layout, so target, command and the new seq arrive together);
//! 4. read the controller block with FC3 and take each axis's `speed_ref`.
//!
//! Link supervision, as a real PLC would do it:
//! - `controller.heartbeat` unchanged for 500 ms → "daemon lost": the drives
//!   get reference 0 until it changes again;
//! - connection lost (error, timeout, `drop_connection`) → the drives get
//!   reference 0 — the plant's drive ramps it down at its own ramp limit, the
//!   way a VFD stops on a lost reference — and the PLC reconnects with
//!   exponential backoff (20 ms doubling up to 1 s);
//! - after either, a drive follows the daemon again only once the daemon's
//!   `speed_ref` has read 0, or at once when the daemon is still running the
//!   move without a fault (stage 1–5): a reference still ramping down from a
//!   fault (or a stale one) never restarts a crane the PLC has stopped.
//!
//! The command words are kept across reconnects: a restarted daemon takes the
//! current `command_seq` only as its baseline, so it never re-runs a stale
//! command, and this client never re-sends one (it changes the seq only to
//! issue a new command).

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crane_planner::contract::{command, CommandResult, Stage};
use crane_planner::plant::Plant;
use tokio::time::{timeout, MissedTickBehavior};
use tokio_modbus::client::{Client, Context, Reader, Writer};
use tokio_modbus::Slave;

use crate::layout::{Image, Layout, Slot};
use crate::progress::{AxisLine, Progress};
use crate::report::{AxisReport, CommandRecord, Event, Learned, MoveRecord, Report};
use crate::scenario::{Scenario, Step};
use crate::spawn::DaemonProcess;
use crate::trace::{Trace, TraceRow};

/// `<axis>.stage` values that mean the reference is (or may be) non-zero.
fn stage_moving(stage: u16) -> bool {
    Stage::from_code(stage).is_some_and(Stage::is_moving)
}

const REQUEST_TIMEOUT: Duration = Duration::from_millis(300);
const CONNECT_TIMEOUT: Duration = Duration::from_millis(300);
const BACKOFF_MIN: Duration = Duration::from_millis(20);
const BACKOFF_MAX: Duration = Duration::from_secs(1);
/// How long the PLC waits for `command_ack` before giving up on a command.
const ACK_TIMEOUT_S: f64 = 2.0;
/// How long the PLC waits for a first answer before the scenario starts.
const START_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub connect: SocketAddr,
    pub cycle: Duration,
    /// PLC-side watchdog on `controller.heartbeat`.
    pub daemon_timeout: Duration,
    pub unit_id: u8,
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Layout(#[from] crate::layout::LayoutError),
    #[error("{0}")]
    Plant(String),
    #[error("no answer from the daemon at {addr} within {secs} s{detail}")]
    NoDaemon {
        addr: SocketAddr,
        secs: u64,
        detail: String,
    },
    #[error("scenario {0:?} restarts the daemon: run it with --spawn-daemon PATH (or use `crane-sim demo`)")]
    NeedsSpawn(String),
}

struct AxisSlots {
    position: Slot,
    target: Slot,
    command: Slot,
    command_seq: Slot,
    command_ack: Slot,
    command_result: Slot,
    speed_ref: Slot,
    stage: Slot,
    fault: Slot,
    remaining: Slot,
    sway: Slot,
    learned_delay: Slot,
    learned_speed_ratio: Slot,
    learned_moves: Slot,
}

impl AxisSlots {
    fn new(layout: &Layout, axis: &str) -> Result<Self, SimError> {
        let s = |f: &str| layout.slot(&format!("{axis}.{f}"));
        Ok(Self {
            position: s("position")?,
            target: s("target")?,
            command: s("command")?,
            command_seq: s("command_seq")?,
            command_ack: s("command_ack")?,
            command_result: s("command_result")?,
            speed_ref: s("speed_ref")?,
            stage: s("stage")?,
            fault: s("fault")?,
            remaining: s("remaining")?,
            sway: s("sway")?,
            learned_delay: s("learned_delay_s")?,
            learned_speed_ratio: s("learned_speed_ratio")?,
            learned_moves: s("learned_moves")?,
        })
    }
}

struct Pending {
    seq: u16,
    issued_t_s: f64,
    record: usize,
    expect_result: Option<u16>,
}

struct AxisSim {
    name: String,
    slots: AxisSlots,
    plant: Plant,
    initial_position_m: f64,
    // Read from the daemon.
    speed_ref_mps: f64,
    stage: u16,
    fault: u16,
    remaining_m: f64,
    sway_deg: f64,
    ack: u16,
    result: u16,
    learned: Learned,
    // The PLC's command words.
    target_m: f64,
    command: u16,
    seq: u16,
    pending: Option<Pending>,
    // Injected laser faults.
    laser_offset_m: f64,
    laser_stuck_m: Option<f64>,
    laser_nan_until_s: Option<f64>,
    last_laser_m: f64,
    // What the drive gets this cycle.
    drive_ref_mps: f64,
    /// The PLC holds this drive at 0 after a link or daemon loss (see `run`).
    inhibit: bool,
    /// The daemon says not moving, the drive has reference 0 and stands still.
    at_rest: bool,
    // Statistics.
    prev_ref_mps: Option<f64>,
    max_ref_step_mps: f64,
    max_speed_ref_mps: f64,
    max_sway_rad: f64,
    faults_seen: Vec<u16>,
    move_target_m: Option<f64>,
    move_started_s: Option<f64>,
    move_time_s: Option<f64>,
    commands: Vec<CommandRecord>,
    moves: Vec<MoveRecord>,
    /// The learned registers when the current move was accepted.
    learned_at_start: Learned,
    /// The load's sway state (θ, θ'/ω) and plant time when it was accepted.
    sway_at_start: (f64, f64, f64),
}

/// (θ, θ'/ω) of the plant's pendulum, rad: its amplitude is the residual sway.
fn sway_state(p: &Plant) -> (f64, f64) {
    let omega = (crane_planner::planner::G_MPS2 / p.rope_length_m()).sqrt();
    (p.sway_rad(), p.sway_rate_radps() / omega)
}

/// The sway this move added: the state at rest minus where the sway it
/// started with would be by now on its own (linear pendulum, constant rope:
/// z = θ + iθ'/ω turns by −ωΔt), rad.
fn added_sway_rad(p: &Plant, start: (f64, f64, f64)) -> f64 {
    let omega = (crane_planner::planner::G_MPS2 / p.rope_length_m()).sqrt();
    let (th, w) = sway_state(p);
    let phi = -omega * (p.time_s() - start.2);
    let (c, s) = (phi.cos(), phi.sin());
    let free = (start.0 * c - start.1 * s, start.0 * s + start.1 * c);
    (th - free.0).hypot(w - free.1)
}

impl AxisSim {
    fn laser_m(&mut self, t_s: Option<f64>) -> f64 {
        let v = if let Some(s) = self.laser_stuck_m {
            s
        } else {
            self.plant.laser_position_m() + self.laser_offset_m
        };
        let nan = matches!((self.laser_nan_until_s, t_s), (Some(until), Some(t)) if t < until);
        self.last_laser_m = if nan { f64::NAN } else { v };
        self.last_laser_m
    }
}

/// What the sequential part of the scenario is doing.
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
    Sleep {
        step: usize,
        until_s: f64,
    },
    Done,
}

/// Why an exchange failed.
enum ExchangeError {
    /// Transport error or timeout: the connection is dropped and re-made.
    Broken(String),
    /// The daemon answered with a Modbus exception: the link is fine, the
    /// request was refused (e.g. a layout that is not the daemon's).
    Exception(String),
}

struct Link {
    ctx: Option<Context>,
    next_attempt: Instant,
    backoff: Duration,
    /// `drop_connection` keeps the link down until then.
    down_until: Option<Instant>,
    connects: u32,
    exceptions: u32,
}

/// One complete scenario run.
pub struct Sim<'a> {
    opts: RunOptions,
    scenario: &'a Scenario,
    layout: Layout,
    axes: Vec<AxisSim>,
    heartbeat: Slot,
    rope: Slot,
    ctl_heartbeat: Slot,
    write: Image,
    read: Image,
    link: Link,
    daemon: Option<DaemonProcess>,
    restart: Option<tokio::task::JoinHandle<(DaemonProcess, Result<(), String>)>>,
    plc_heartbeat: u16,
    heartbeat_stopped: bool,
    ctl_hb: Option<u16>,
    ctl_hb_changed: Instant,
    daemon_lost: bool,
    ever_lost: bool,
    events: Vec<Event>,
    failures: Vec<String>,
    fired: Vec<bool>,
    trace: Trace,
    cycles: u64,
    late_cycles: u64,
    /// The command words were initialised from the daemon's acks.
    synced: bool,
    /// `controller.heartbeat` changes seen since then: the daemon ran
    /// control cycles on our baseline command words.
    hb_changes: u32,
    /// The scenario started (the daemon answered and took the baseline).
    started: bool,
    last_exception: Option<String>,
}

impl<'a> Sim<'a> {
    pub fn new(
        layout: Layout,
        scenario: &'a Scenario,
        opts: RunOptions,
        daemon: Option<DaemonProcess>,
    ) -> Result<Self, SimError> {
        if scenario.needs_spawned_daemon() && daemon.is_none() {
            return Err(SimError::NeedsSpawn(scenario.name.clone()));
        }
        let mut axes = Vec::new();
        for (i, name) in layout.axes().iter().enumerate() {
            let params = scenario.plant_params(i, name);
            let initial = params.initial_position_m;
            let plant = Plant::new(params).map_err(|e| SimError::Plant(format!("{name}: {e}")))?;
            axes.push(AxisSim {
                name: name.clone(),
                slots: AxisSlots::new(&layout, name)?,
                plant,
                initial_position_m: initial,
                speed_ref_mps: 0.0,
                stage: 0,
                fault: 0,
                remaining_m: 0.0,
                sway_deg: 0.0,
                ack: 0,
                result: 0,
                learned: Learned::default(),
                target_m: initial,
                command: 0,
                seq: 0,
                pending: None,
                laser_offset_m: 0.0,
                laser_stuck_m: None,
                laser_nan_until_s: None,
                last_laser_m: initial,
                drive_ref_mps: 0.0,
                inhibit: false,
                at_rest: true,
                prev_ref_mps: None,
                max_ref_step_mps: 0.0,
                max_speed_ref_mps: 0.0,
                max_sway_rad: 0.0,
                faults_seen: Vec::new(),
                move_target_m: None,
                move_started_s: None,
                move_time_s: None,
                commands: Vec::new(),
                moves: Vec::new(),
                learned_at_start: Learned::default(),
                sway_at_start: (0.0, 0.0, 0.0),
            });
        }
        let now = Instant::now();
        Ok(Self {
            heartbeat: layout.slot("plc.heartbeat")?,
            rope: layout.slot("hoist.rope_length")?,
            ctl_heartbeat: layout.slot("controller.heartbeat")?,
            write: Image::new(&layout.write_blocks, layout.word_order()),
            read: Image::new(&layout.read_blocks, layout.word_order()),
            trace: Trace {
                axes: layout.axes().to_vec(),
                rows: Vec::new(),
            },
            layout,
            opts,
            scenario,
            axes,
            link: Link {
                ctx: None,
                next_attempt: now,
                backoff: BACKOFF_MIN,
                down_until: None,
                connects: 0,
                exceptions: 0,
            },
            daemon,
            restart: None,
            plc_heartbeat: 0,
            heartbeat_stopped: false,
            ctl_hb: None,
            ctl_hb_changed: now,
            daemon_lost: false,
            ever_lost: false,
            events: Vec::new(),
            failures: Vec::new(),
            fired: vec![false; scenario.steps.len()],
            cycles: 0,
            late_cycles: 0,
            synced: false,
            hb_changes: 0,
            started: false,
            last_exception: None,
        })
    }

    fn event(&mut self, t_s: f64, what: impl Into<String>) {
        self.events.push(Event {
            t_s,
            what: what.into(),
        });
    }

    /// Run the scenario to its end; returns the report (expectations checked),
    /// the trace and the daemon process back.
    pub async fn run(mut self, progress: &mut Progress) -> (Report, Trace, Option<DaemonProcess>) {
        let cycle = self.opts.cycle;
        let mut tick = tokio::time::interval(cycle);
        tick.set_missed_tick_behavior(MissedTickBehavior::Delay);
        let t_boot = Instant::now();
        let mut last = Instant::now();
        let mut start: Option<Instant> = None;
        let mut exec = Exec::Next(0);
        let mut settle_from: Option<Instant> = None;
        let mut end_t_s = 0.0;
        let mut rest_events: Vec<String> = Vec::new();
        loop {
            tick.tick().await;
            let now = Instant::now();
            let dt = now.duration_since(last);
            last = now;
            self.cycles += 1;
            if self.cycles > 1 && dt > cycle * 2 {
                self.late_cycles += 1;
            }
            let t_s = start.map(|s| now.duration_since(s).as_secs_f64());

            // 1. The crane moves with what the drives held since the last cycle.
            for a in &mut self.axes {
                a.plant.step(dt.as_secs_f64(), a.drive_ref_mps);
            }

            // 2. Scenario.
            if let Some(t) = t_s {
                self.fire_timed(t, now).await;
                exec = self.advance(exec, t);
            }
            self.poll_restart(t_s.unwrap_or(0.0)).await;

            // 3 + 4. Exchange with the daemon.
            self.exchange(now, t_s.unwrap_or(0.0)).await;

            // Watchdog on the daemon's heartbeat.
            let alive = self.ctl_hb.is_some()
                && now.duration_since(self.ctl_hb_changed) < self.opts.daemon_timeout;
            let linked = self.link.ctx.is_some();
            if !alive && !self.daemon_lost && (self.ctl_hb.is_some() || self.synced) {
                self.daemon_lost = true;
                self.ever_lost = true;
                self.event(
                    t_s.unwrap_or(0.0),
                    format!(
                        "daemon lost: controller.heartbeat unchanged for {} ms, drives stopped",
                        self.opts.daemon_timeout.as_millis()
                    ),
                );
            } else if alive && self.daemon_lost {
                self.daemon_lost = false;
                self.event(
                    t_s.unwrap_or(0.0),
                    "daemon back: controller.heartbeat changing again",
                );
            }
            for a in &mut self.axes {
                if !(alive && linked) {
                    // The PLC stopped this drive itself; it follows the daemon
                    // again only once the daemon's reference is back at 0, so a
                    // reference still ramping down (or a stale one) never
                    // restarts a crane that has already stopped.
                    a.inhibit = true;
                } else if a.inhibit
                    && (a.speed_ref_mps == 0.0
                        || (a.fault == 0
                            && stage_moving(a.stage)
                            && a.stage != Stage::Stopping.code()))
                {
                    // Back: follow again once the reference is 0, or at once
                    // when the daemon is still running the move normally (a
                    // short blip the online planner absorbs).
                    a.inhibit = false;
                }
                a.drive_ref_mps = if a.inhibit { 0.0 } else { a.speed_ref_mps };
                let at_rest =
                    !stage_moving(a.stage) && a.drive_ref_mps == 0.0 && a.plant.at_standstill();
                if let (Some(start), None, true, Some(t)) =
                    (a.move_started_s, a.move_time_s, at_rest, t_s)
                {
                    a.move_time_s = Some(t - start);
                    let pos = a.plant.true_position_m();
                    a.moves.push(MoveRecord {
                        n: a.moves.len() + 1,
                        target_m: a.move_target_m.unwrap_or(f64::NAN),
                        error_mm: a
                            .move_target_m
                            .map_or(f64::NAN, |tg| (pos - tg).abs() * 1000.0),
                        residual_sway_deg: a.plant.residual_sway_rad().to_degrees(),
                        added_sway_deg: added_sway_rad(&a.plant, a.sway_at_start).to_degrees(),
                        time_s: t - start,
                        final_stage: a.stage,
                        learned_before: a.learned_at_start,
                    });
                    rest_events.push(format!(
                        "{}: at rest, stage {} after {:.2} s",
                        a.name,
                        a.stage,
                        t - start
                    ));
                }
                a.at_rest = at_rest;
            }
            for e in rest_events.drain(..) {
                self.event(t_s.unwrap_or(0.0), e);
            }

            // The scenario starts once the daemon answered and took our
            // command words as its baseline.
            if start.is_none() {
                let ready = self.synced
                    && alive
                    && self.hb_changes >= 3
                    && self
                        .axes
                        .iter()
                        .all(|a| a.ack == a.seq && a.pending.is_none());
                if ready {
                    start = Some(now);
                    self.started = true;
                    self.event(
                        0.0,
                        format!("connected to {}; scenario starts", self.opts.connect),
                    );
                } else if now.duration_since(t_boot) > START_TIMEOUT {
                    let mut detail = self
                        .last_exception
                        .as_ref()
                        .map(|m| format!(" (it refused {m}: is --config the daemon's own config?)"))
                        .unwrap_or_default();
                    if let Some(d) = &self.daemon {
                        detail.push_str(&format!("; daemon output:\n{}", d.log_tail()));
                    }
                    self.failures.push(
                        SimError::NoDaemon {
                            addr: self.opts.connect,
                            secs: START_TIMEOUT.as_secs(),
                            detail,
                        }
                        .to_string(),
                    );
                    break;
                }
                continue;
            }
            let t = t_s.unwrap_or(0.0);
            end_t_s = t;

            // Trace, statistics, progress.
            for (i, a) in self.axes.iter_mut().enumerate() {
                a.max_sway_rad = a.max_sway_rad.max(a.plant.sway_rad().abs());
                self.trace.rows.push(TraceRow {
                    t_s: t,
                    axis: i,
                    speed_ref_mps: a.speed_ref_mps,
                    drive_ref_mps: a.drive_ref_mps,
                    speed_mps: a.plant.trolley_speed_mps(),
                    position_m: a.plant.true_position_m(),
                    laser_m: a.last_laser_m,
                    sway_rad: a.plant.sway_rad(),
                    stage: a.stage,
                });
            }
            let lines: Vec<AxisLine> = self
                .axes
                .iter()
                .map(|a| AxisLine {
                    axis: a.name.clone(),
                    stage: a.stage,
                    fault: a.fault,
                    position_m: a.plant.true_position_m(),
                    speed_mps: a.plant.trolley_speed_mps(),
                    sway_deg: a.plant.sway_rad().to_degrees(),
                    remaining_m: a.remaining_m,
                })
                .collect();
            progress.update(t, &lines, self.link.ctx.is_some(), self.daemon_lost);

            // End: steps done, events fired, every axis at rest, then settle.
            if t > self.scenario.timeout_s {
                self.failures.push(format!(
                    "timeout: the scenario did not finish within {} s",
                    self.scenario.timeout_s
                ));
                break;
            }
            let all_fired = self.fired.iter().all(|f| *f) && self.restart.is_none();
            let at_rest = self.axes.iter().all(|a| {
                a.drive_ref_mps == 0.0
                    && a.plant.at_standstill()
                    && (a.at_rest || !linked || self.daemon_lost)
            });
            if matches!(exec, Exec::Done) && all_fired && at_rest {
                let since = *settle_from.get_or_insert(now);
                if now.duration_since(since).as_secs_f64() >= self.scenario.settle_s {
                    break;
                }
            } else {
                settle_from = None;
            }
        }
        progress.finish();
        if let Some(ctx) = self.link.ctx.as_mut() {
            let _ = timeout(REQUEST_TIMEOUT, ctx.disconnect()).await;
        }
        if let Some(h) = self.restart.take() {
            if let Ok((d, _)) = h.await {
                self.daemon = Some(d);
            }
        }
        let report = self.report(end_t_s);
        (report, self.trace, self.daemon)
    }

    fn report(&mut self, duration_s: f64) -> Report {
        let axes = self
            .axes
            .iter()
            .map(|a| {
                let pos = a.plant.true_position_m();
                AxisReport {
                    axis: a.name.clone(),
                    target_m: a.move_target_m,
                    initial_position_m: a.initial_position_m,
                    final_position_m: pos,
                    final_error_mm: a.move_target_m.map(|t| (pos - t).abs() * 1000.0),
                    final_laser_m: a.last_laser_m,
                    residual_sway_deg: a.plant.residual_sway_rad().to_degrees(),
                    max_sway_deg: a.max_sway_rad.to_degrees(),
                    move_time_s: a.move_time_s,
                    faults_seen: a.faults_seen.clone(),
                    final_fault: a.fault,
                    final_stage: a.stage,
                    max_ref_step_mps: a.max_ref_step_mps,
                    max_speed_ref_mps: a.max_speed_ref_mps,
                    stopped: a.plant.at_standstill() && a.drive_ref_mps == 0.0,
                    commands: a.commands.clone(),
                    learned: a.learned,
                    moves: a.moves.clone(),
                }
            })
            .collect();
        let mut r = Report {
            scenario: self.scenario.name.clone(),
            duration_s,
            cycles: self.cycles,
            late_cycles: self.late_cycles,
            connects: self.link.connects,
            modbus_exceptions: self.link.exceptions,
            daemon_lost: self.ever_lost,
            axes,
            events: std::mem::take(&mut self.events),
            failures: std::mem::take(&mut self.failures),
            passed: false,
            started: self.started,
        };
        if self.started {
            r.check(self.scenario, &self.trace);
        }
        r
    }

    fn axis_index(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }

    /// Change the command words: target (for a move), command, then a new seq.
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
            command::MOVE => format!("{}: move to {:.3} m (seq {})", a.name, a.target_m, a.seq),
            command::STOP => format!("{}: controlled stop (seq {})", a.name, a.seq),
            command::RESET => format!("{}: reset fault (seq {})", a.name, a.seq),
            command::FORGET => format!("{}: forget what was learned (seq {})", a.name, a.seq),
            c => format!("{}: command {c} (seq {})", a.name, a.seq),
        };
        self.event(t_s, what);
    }

    async fn fire_timed(&mut self, t_s: f64, now: Instant) {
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

    async fn poll_restart(&mut self, t_s: f64) {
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
                                    self.issue(
                                        ai,
                                        command::MOVE,
                                        Some(target_m),
                                        expect_result,
                                        t_s,
                                    );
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
                                    self.issue(ai, command::FORGET, None, expect_result, t_s);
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
                                    self.issue(ai, command::RESET, None, expect_result, t_s);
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
                    let accepted =
                        a.commands.last().and_then(|c| c.result) == Some(CommandResult::ACCEPTED);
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

    async fn disconnect(&mut self, now: Instant, t_s: f64, why: &str) {
        if let Some(mut ctx) = self.link.ctx.take() {
            let _ = timeout(REQUEST_TIMEOUT, ctx.disconnect()).await;
            self.event(t_s, why.to_string());
        }
        for a in &mut self.axes {
            a.prev_ref_mps = None;
            a.speed_ref_mps = 0.0;
        }
        self.link.next_attempt = now + self.link.backoff;
        self.link.backoff = (self.link.backoff * 2).min(BACKOFF_MAX);
    }

    async fn connect(&mut self, now: Instant, t_s: f64) {
        if self.link.down_until.is_some_and(|u| now < u) || now < self.link.next_attempt {
            return;
        }
        self.link.down_until = None;
        let attempt = timeout(
            CONNECT_TIMEOUT,
            tokio_modbus::client::tcp::connect_slave(self.opts.connect, Slave(self.opts.unit_id)),
        )
        .await;
        match attempt {
            Ok(Ok(ctx)) => {
                self.link.ctx = Some(ctx);
                self.link.connects += 1;
                self.link.backoff = BACKOFF_MIN;
                if self.link.connects > 1 {
                    self.event(t_s, format!("reconnected to {}", self.opts.connect));
                }
            }
            _ => {
                self.link.next_attempt = now + self.link.backoff;
                self.link.backoff = (self.link.backoff * 2).min(BACKOFF_MAX);
            }
        }
    }

    /// Read every controller block into the read image. `Err` = link broken.
    async fn read_all(&mut self) -> Result<(), ExchangeError> {
        let blocks: Vec<_> = self.layout.read_blocks.clone();
        for (i, b) in blocks.iter().enumerate() {
            let Some(ctx) = self.link.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(REQUEST_TIMEOUT, ctx.read_holding_registers(b.start, b.len)).await {
                Ok(Ok(Ok(words))) => self.read.set_block(i, &words),
                Ok(Ok(Err(exc))) => {
                    self.link.exceptions += 1;
                    return Err(ExchangeError::Exception(format!(
                        "FC3 {}+{}: exception {exc:?}",
                        b.start, b.len
                    )));
                }
                Ok(Err(e)) => return Err(ExchangeError::Broken(format!("FC3: {e}"))),
                Err(_) => return Err(ExchangeError::Broken("FC3: timeout".into())),
            }
        }
        Ok(())
    }

    async fn write_all(&mut self) -> Result<(), ExchangeError> {
        let blocks: Vec<(u16, Vec<u16>)> = self
            .write
            .blocks()
            .map(|(b, w)| (b.start, w.to_vec()))
            .collect();
        for (start, words) in blocks {
            let Some(ctx) = self.link.ctx.as_mut() else {
                return Err(ExchangeError::Broken("not connected".into()));
            };
            match timeout(REQUEST_TIMEOUT, ctx.write_multiple_registers(start, &words)).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(exc))) => {
                    self.link.exceptions += 1;
                    return Err(ExchangeError::Exception(format!(
                        "FC16 {start}+{}: exception {exc:?}",
                        words.len()
                    )));
                }
                Ok(Err(e)) => return Err(ExchangeError::Broken(format!("FC16: {e}"))),
                Err(_) => return Err(ExchangeError::Broken("FC16: timeout".into())),
            }
        }
        Ok(())
    }

    async fn exchange_failed(&mut self, e: ExchangeError, now: Instant, t_s: f64) {
        match e {
            ExchangeError::Broken(m) => self.disconnect(now, t_s, &format!("link lost: {m}")).await,
            ExchangeError::Exception(m) => {
                // Report each distinct refusal once; the cycle goes on.
                if self.last_exception.as_deref() != Some(m.as_str()) {
                    self.event(t_s, format!("daemon refused a request: {m}"));
                    self.last_exception = Some(m);
                }
            }
        }
    }

    /// One Modbus exchange: (re)connect, write the PLC block, read the
    /// controller block, decode it.
    async fn exchange(&mut self, now: Instant, t_s: f64) {
        if self.link.ctx.is_none() {
            self.connect(now, t_s).await;
            if self.link.ctx.is_none() {
                return;
            }
        }
        if !self.synced {
            // A PLC coming up reads back the acks so that its first write
            // does not look like a new command.
            if let Err(e) = self.read_all().await {
                self.exchange_failed(e, now, t_s).await;
                return;
            }
            for a in &mut self.axes {
                a.seq = self.read.u16(a.slots.command_ack);
                a.ack = a.seq;
            }
            self.synced = true;
        }

        // Compose the PLC block.
        if !self.heartbeat_stopped {
            self.plc_heartbeat = self.plc_heartbeat.wrapping_add(1);
        }
        self.write.set_u16(self.heartbeat, self.plc_heartbeat);
        self.write
            .set_f32(self.rope, self.scenario.rope_length_m as f32);
        let t_opt = Some(t_s);
        for i in 0..self.axes.len() {
            if let Some(a) = self.axes.get_mut(i) {
                let laser = a.laser_m(t_opt) as f32;
                let (p, tg, c, s) = (
                    a.slots.position,
                    a.slots.target,
                    a.slots.command,
                    a.slots.command_seq,
                );
                let (target, command, seq) = (a.target_m as f32, a.command, a.seq);
                self.write.set_f32(p, laser);
                self.write.set_f32(tg, target);
                self.write.set_u16(c, command);
                self.write.set_u16(s, seq);
            }
        }
        let r = match self.write_all().await {
            Ok(()) => self.read_all().await,
            Err(e) => Err(e),
        };
        if let Err(e) = r {
            self.exchange_failed(e, now, t_s).await;
            return;
        }

        // Decode.
        let hb = self.read.u16(self.ctl_heartbeat);
        if self.ctl_hb != Some(hb) {
            self.ctl_hb = Some(hb);
            self.ctl_hb_changed = now;
            self.hb_changes = self.hb_changes.saturating_add(1);
        }
        let mut events = Vec::new();
        for a in &mut self.axes {
            let r = &self.read;
            let speed_ref = f64::from(r.f32(a.slots.speed_ref));
            // A non-finite reference would be a daemon bug; a PLC takes it as 0.
            let speed_ref = if speed_ref.is_finite() {
                speed_ref
            } else {
                0.0
            };
            if let Some(prev) = a.prev_ref_mps {
                a.max_ref_step_mps = a.max_ref_step_mps.max((speed_ref - prev).abs());
            }
            a.prev_ref_mps = Some(speed_ref);
            a.speed_ref_mps = speed_ref;
            a.max_speed_ref_mps = a.max_speed_ref_mps.max(speed_ref.abs());
            let stage = r.u16(a.slots.stage);
            let fault = r.u16(a.slots.fault);
            if fault != 0 && fault != a.fault {
                events.push(format!("{}: fault {fault} latched (stage {stage})", a.name));
                if !a.faults_seen.contains(&fault) {
                    a.faults_seen.push(fault);
                }
            }
            a.stage = stage;
            a.fault = fault;
            a.remaining_m = f64::from(r.f32(a.slots.remaining));
            a.sway_deg = f64::from(r.f32(a.slots.sway));
            a.ack = r.u16(a.slots.command_ack);
            a.result = r.u16(a.slots.command_result);
            a.learned = Learned {
                delay_s: f64::from(r.f32(a.slots.learned_delay)),
                speed_ratio: f64::from(r.f32(a.slots.learned_speed_ratio)),
                moves: r.u16(a.slots.learned_moves),
            };
            if let Some(p) = &a.pending {
                if a.ack == p.seq {
                    let result = a.result;
                    if let Some(rec) = a.commands.get_mut(p.record) {
                        rec.result = Some(result);
                        if result == CommandResult::ACCEPTED && rec.command == command::MOVE {
                            a.move_target_m = Some(rec.target_m);
                            a.move_started_s = Some(p.issued_t_s);
                            a.move_time_s = None;
                            a.learned_at_start = a.learned;
                            let (th, w) = sway_state(&a.plant);
                            a.sway_at_start = (th, w, a.plant.time_s());
                        }
                    }
                    events.push(format!(
                        "{}: seq {} acknowledged, result {result}{}",
                        a.name,
                        p.seq,
                        if result == CommandResult::ACCEPTED {
                            " (accepted)"
                        } else {
                            " (rejected)"
                        }
                    ));
                    if let Some(want) = p.expect_result {
                        if want != result {
                            self.failures.push(format!(
                                "{}: command seq {} answered {result}, expected {want}",
                                a.name, p.seq
                            ));
                        }
                    }
                    a.pending = None;
                } else if t_s - p.issued_t_s > ACK_TIMEOUT_S && self.synced {
                    self.failures.push(format!(
                        "{}: no command_ack for seq {} within {ACK_TIMEOUT_S} s",
                        a.name, p.seq
                    ));
                    events.push(format!("{}: seq {} never acknowledged", a.name, p.seq));
                    a.pending = None;
                }
            }
        }
        for e in events {
            self.event(t_s, e);
        }
    }
}

#[cfg(test)]
mod sway_tests {
    use super::*;
    use crane_planner::plant::PlantParams;

    #[test]
    fn a_free_swing_adds_nothing_and_a_push_adds_its_own_sway() {
        let mut p = Plant::new(PlantParams {
            initial_sway_rad: 0.01,
            ..PlantParams::ideal(4.0)
        })
        .unwrap();
        let (th, w) = sway_state(&p);
        let start = (th, w, p.time_s());
        for _ in 0..300 {
            p.step(0.01, 0.0);
        }
        let free = added_sway_rad(&p, start);
        assert!(free < 2e-4, "free swing counted as added: {free}");
        assert!((p.residual_sway_rad() - 0.01).abs() < 2e-4);
        // A short push at standstill adds sway of its own.
        let (th, w) = sway_state(&p);
        let start = (th, w, p.time_s());
        for i in 0..200 {
            p.step(0.01, if i < 50 { 0.5 } else { 0.0 });
        }
        assert!(added_sway_rad(&p, start) > 0.01);
    }
}
