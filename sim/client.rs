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

use crane_planner::plant::Plant;
use tokio::time::{timeout, MissedTickBehavior};
use tokio_modbus::client::Client;

use crate::layout::{Image, Layout, Slot};
use crate::progress::{AxisLine, Progress};
use crate::report::{Event, Learned, MoveRecord, Report};
use crate::scenario::Scenario;
use crate::spawn::DaemonProcess;
use crate::trace::{Trace, TraceRow};

/// `<axis>.stage` values that mean the reference is (or may be) non-zero.
fn stage_moving(stage: u16) -> bool {
    matches!(stage, 1..=5 | 7)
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

mod axis;
mod executor;
mod link;
mod summary;

use axis::{added_sway_rad, AxisSim, AxisSlots};
use executor::Exec;
use link::Link;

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
                    && (a.speed_ref_mps == 0.0 || (a.fault == 0 && matches!(a.stage, 1..=5)))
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
}
