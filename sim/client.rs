//! The simulated Siemens PLC: a Modbus/TCP client (unit id 255, like an S7
//! MB_CLIENT) that runs one [`Plant`] per axis in real time.
//!
//! The pieces: [`link`] (the Modbus connection and the cycle's exchange),
//! [`executor`] (the scenario's steps and faults), [`axis`] (one simulated
//! axis: plant, command words, what the daemon answered), [`watchdog`] (the
//! daemon's heartbeat), [`sway`] (the sway measures), [`summary`] (the
//! report); this module runs the cycle.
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

use crane_sim::plant::Plant;
use tokio::time::{Interval, MissedTickBehavior};

use crate::layout::{Image, Layout, Slot};
use crate::progress::{AxisLine, Progress};
use crate::report::{Event, Report};
use crate::scenario::Scenario;
use crate::spawn::DaemonProcess;
use crate::trace::Trace;

mod axis;
mod executor;
mod link;
mod summary;
mod sway;
mod tls;
mod watchdog;
mod zones;

use axis::AxisSim;
use executor::Script;
use link::Link;
pub use tls::TlsClient;
use watchdog::DaemonWatch;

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
    /// Modbus/TCP Security: connect with TLS and this client certificate.
    pub tls: Option<TlsClient>,
    /// The daemon's protected zones: the load is checked against them every cycle.
    pub zones: Vec<crane_core::zones::Zone>,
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

/// One complete scenario run.
pub struct Sim<'a> {
    opts: RunOptions,
    scenario: &'a Scenario,
    layout: Layout,
    axes: Vec<AxisSim>,
    /// `plc.heartbeat`, `hoist.rope_length`, `controller.heartbeat`.
    heartbeat: Slot,
    rope: Slot,
    ctl_heartbeat: Slot,
    /// The PLC block as written, the controller block as read.
    write: Image,
    read: Image,
    link: Link,
    watch: DaemonWatch,
    script: Script,
    daemon: Option<DaemonProcess>,
    restart: Option<tokio::task::JoinHandle<(DaemonProcess, Result<(), String>)>>,
    plc_heartbeat: u16,
    heartbeat_stopped: bool,
    events: Vec<Event>,
    failures: Vec<String>,
    trace: Trace,
    cycles: u64,
    late_cycles: u64,
    longest_cycle: Duration,
    /// The command words were initialised from the daemon's acks.
    synced: bool,
    /// The scenario started (the daemon answered and took the baseline).
    started: bool,
    last_exception: Option<String>,
    /// The load against the protected zones.
    zone_watch: zones::ZoneWatch,
}

/// Where the run is after a cycle.
enum Phase {
    /// Waiting for the daemon before the scenario starts.
    Starting,
    /// The scenario runs (since then).
    Running(Instant),
    /// The run is over.
    Over,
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
            axes.push(AxisSim::new(&layout, name, plant, initial)?);
        }
        let now = Instant::now();
        let opts_zones = opts.zones.clone();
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
            link: Link::new(opts.connect, opts.unit_id, opts.tls.clone(), now),
            watch: DaemonWatch::new(opts.daemon_timeout, now),
            script: Script::new(scenario.steps.len()),
            opts,
            scenario,
            axes,
            daemon,
            restart: None,
            plc_heartbeat: 0,
            heartbeat_stopped: false,
            events: Vec::new(),
            failures: Vec::new(),
            cycles: 0,
            late_cycles: 0,
            longest_cycle: Duration::ZERO,
            synced: false,
            started: false,
            last_exception: None,
            zone_watch: zones::ZoneWatch::new(opts_zones),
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
        let mut tick = tokio::time::interval(self.opts.cycle);
        tick.set_missed_tick_behavior(MissedTickBehavior::Delay);
        let t_boot = Instant::now();
        let mut last = Instant::now();
        let mut phase = Phase::Starting;
        let mut settle_from: Option<Instant> = None;
        let mut end_t_s = 0.0;
        loop {
            let (now, dt) = self.next_cycle(&mut tick, &mut last).await;
            let t_s = match phase {
                Phase::Running(start) => Some(now.duration_since(start).as_secs_f64()),
                _ => None,
            };
            let alive = self.cycle(now, dt, t_s).await;
            phase = match (phase, t_s) {
                (Phase::Running(start), Some(t)) => {
                    end_t_s = t;
                    self.record(t, progress);
                    if self.over(now, t, &mut settle_from) {
                        Phase::Over
                    } else {
                        Phase::Running(start)
                    }
                }
                _ => self.start(now, t_boot, alive),
            };
            if matches!(phase, Phase::Over) {
                break;
            }
        }
        progress.finish();
        self.link.shutdown().await;
        if let Some(h) = self.restart.take() {
            if let Ok((d, _)) = h.await {
                self.daemon = Some(d);
            }
        }
        let report = self.report(end_t_s);
        (report, self.trace, self.daemon)
    }

    /// Wait for the next PLC cycle: its time and how long the last one lasted.
    async fn next_cycle(&mut self, tick: &mut Interval, last: &mut Instant) -> (Instant, Duration) {
        tick.tick().await;
        let now = Instant::now();
        let dt = now.duration_since(*last);
        *last = now;
        self.cycles += 1;
        if self.cycles > 1 && dt > self.opts.cycle * 2 {
            self.late_cycles += 1;
        }
        if self.started {
            self.longest_cycle = self.longest_cycle.max(dt);
        }
        (now, dt)
    }

    /// One PLC cycle (`t_s`: scenario time, `None` before it starts);
    /// whether the daemon is alive.
    async fn cycle(&mut self, now: Instant, dt: Duration, t_s: Option<f64>) -> bool {
        // 1. The crane moves with what the drives held since the last cycle.
        for a in &mut self.axes {
            a.step(dt.as_secs_f64());
        }
        if let Some(t) = t_s {
            let loads: Vec<f64> = self.axes.iter().map(|a| a.load_position_m()).collect();
            self.zone_watch.observe(t, &loads);
        }
        // 2. Scenario.
        if let Some(t) = t_s {
            self.run_script(t, now).await;
        }
        self.poll_restart(t_s.unwrap_or(0.0)).await;
        // 3 + 4. Exchange with the daemon.
        self.exchange(now, t_s.unwrap_or(0.0)).await;
        // 5. Watchdog, then what each drive gets.
        self.supervise(now, t_s)
    }

    /// The watchdog on the daemon's heartbeat and the link decide whether
    /// the drives follow the daemon; records the moves that came to rest.
    /// Whether the daemon is alive.
    fn supervise(&mut self, now: Instant, t_s: Option<f64>) -> bool {
        let (alive, change) = self.watch.check(now, self.synced);
        if let Some(e) = change {
            self.event(t_s.unwrap_or(0.0), e);
        }
        let followable = alive && self.link.is_up();
        let mut rest_events = Vec::new();
        for a in &mut self.axes {
            a.drive(followable);
            rest_events.extend(a.note_rest(t_s));
        }
        for e in rest_events {
            self.event(t_s.unwrap_or(0.0), e);
        }
        alive
    }

    /// Before the scenario: it starts once the daemon answered and took our
    /// command words as its baseline; the run ends if it never does.
    fn start(&mut self, now: Instant, t_boot: Instant, alive: bool) -> Phase {
        let ready = self.synced
            && alive
            && self.watch.changes() >= 3
            && self.axes.iter().all(|a| a.in_step());
        if ready {
            self.started = true;
            self.event(
                0.0,
                format!("connected to {}; scenario starts", self.opts.connect),
            );
            return Phase::Running(now);
        }
        if now.duration_since(t_boot) <= START_TIMEOUT {
            return Phase::Starting;
        }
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
        Phase::Over
    }

    /// Trace, statistics, progress for this cycle.
    fn record(&mut self, t_s: f64, progress: &mut Progress) {
        for (i, a) in self.axes.iter_mut().enumerate() {
            self.trace.rows.push(a.trace_row(i, t_s));
        }
        let lines: Vec<AxisLine> = self.axes.iter().map(|a| a.progress_line()).collect();
        progress.update(t_s, &lines, self.link.is_up(), self.watch.lost());
    }

    /// The end: steps done, events fired, every axis at rest, then settle
    /// (or the scenario's timeout).
    fn over(&mut self, now: Instant, t_s: f64, settle_from: &mut Option<Instant>) -> bool {
        if t_s > self.scenario.timeout_s {
            self.failures.push(format!(
                "timeout: the scenario did not finish within {} s",
                self.scenario.timeout_s
            ));
            return true;
        }
        let linked = self.link.is_up();
        let lost = self.watch.lost();
        let at_rest = self
            .axes
            .iter()
            .all(|a| a.stopped() && (a.at_rest() || !linked || lost));
        if self.script.finished() && self.restart.is_none() && at_rest {
            let since = *settle_from.get_or_insert(now);
            now.duration_since(since).as_secs_f64() >= self.scenario.settle_s
        } else {
            *settle_from = None;
            false
        }
    }
}
