//! The control loop thread: the thin shell around [`ControlCycle`].
//!
//! It runs on its own OS thread, not on the tokio workers, so that a flood of
//! Modbus requests cannot delay a cycle. Each cycle: one snapshot of the
//! PLC-written registers (one short lock), the pure cycle, one publish of all
//! outputs (one short lock).
//!
//! Missed-tick policy: cycles are scheduled on a fixed grid `start + k·period`.
//! A cycle that wakes more than half a period late counts one overrun; if whole
//! periods were missed they are skipped (never run back to back to catch up)
//! and each counts as an overrun. `controller.overruns` shows the total; the
//! log says so at most once every 10 s.
//!
//! Laser stamps: the snapshot hands out when each `<axis>.position` value
//! arrived at the server (the Modbus write's instant, recorded by the image);
//! the loop puts it on the cycle's clock (`now_s`, seconds since the same
//! `start`), and the cycle falls back to its own time for a value never
//! stamped, stamped after `now_s` or older than
//! [`crane_core::control::cycle::POSITION_STAMP_MAX_AGE_S`].
//!
//! Per cycle nothing allocates (every buffer lives in [`ControlLoop`] and is
//! reused; tests/control_alloc.rs counts with a counting allocator) and
//! nothing blocks but the two short register-image locks; logging happens
//! only on events (a command, a fault, an arrival), never every cycle. The one
//! periodic exception is the systemd watchdog ping under systemd (a datagram
//! to systemd every `WatchdogSec`/2 = 1 s, not every cycle).
//! `control.realtime_priority` / `control.cpu` ([`realtime`]) are applied to
//! the thread before the first cycle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::jitter::JitterHistogram;
use super::realtime::{self, Granted};
use crate::learning::{PersistRequest, StateWriter};
use crate::systemd::Notifier;
use crane_core::config::Config;
use crane_core::control::axis::Event;
use crane_core::control::cycle::{ControlCycle, Diagnostics};
use crane_core::planner::learn::{LearnedState, Lesson};
use crane_core::registers::{ControllerOutputs, PlcInputs, SharedImage};

/// What the loop reports when it ends.
#[derive(Debug, Clone, Copy)]
pub struct LoopSummary {
    pub cycles: u64,
    pub overruns: u32,
    pub cycle_max_us: u32,
    /// Wake-up lateness quantiles over the whole run, µs.
    pub late_p50_us: u64,
    pub late_p99_us: u64,
    pub late_max_us: u64,
    /// All axes were at standstill when the loop ended.
    pub standstill: bool,
    /// The real-time scheduling the control thread got.
    pub granted: Granted,
}

/// Inputs of the loop that come from the rest of the daemon.
pub struct LoopContext {
    pub image: Arc<SharedImage>,
    /// Current number of Modbus connections (for `controller.connections`).
    pub connections: Box<dyn Fn() -> u16 + Send>,
    /// Set by the signal handler: ramp down, then end.
    pub shutdown: Arc<AtomicBool>,
    /// Called once after the first cycle has published.
    pub on_first_cycle: Box<dyn FnOnce() + Send>,
    pub notifier: Notifier,
    /// The commissioning console's feed (`None` when it is disabled). It never
    /// blocks and never allocates per cycle (see `http::publish`).
    pub console: Option<crate::http::publish::Publisher>,
    /// Per axis (config order): a persisted state to restore before the first cycle.
    pub restore: Vec<Option<LearnedState>>,
    /// Where new learned states go (`None`: in memory only). Never blocks.
    pub state_writer: Option<StateWriter>,
}

/// Run the control loop until shutdown and standstill (or the shutdown timeout).
/// Applies `control.cpu` / `control.realtime_priority` to this thread first.
pub fn run(cfg: &Config, ctx: LoopContext) -> LoopSummary {
    let granted = realtime::apply(&cfg.control);
    let mut l = ControlLoop::new(cfg, ctx);
    l.granted = granted;
    loop {
        l.sleep_until_due();
        if let Some(summary) = l.cycle(Instant::now()) {
            return summary;
        }
    }
}

/// The loop's state between cycles. Every buffer a cycle needs is here and
/// reused, so a cycle allocates nothing once they have grown
/// (tests/control_alloc.rs counts).
pub struct ControlLoop {
    ctx: LoopContext,
    period: Duration,
    shutdown_timeout: Duration,
    cycle: ControlCycle,
    names: Vec<String>,
    start: Instant,
    next: Instant,
    diag: Diagnostics,
    events: Vec<(usize, Event)>,
    inputs: PlcInputs,
    outputs: ControllerOutputs,
    packed_in: Vec<u16>,
    /// Per axis: when the image's `<axis>.position` value arrived.
    arrived: Vec<Option<Instant>>,
    packed_out: Vec<u16>,
    cycles: u64,
    first: Option<Box<dyn FnOnce() + Send>>,
    shutdown_deadline: Option<Instant>,
    last_overrun_log: Option<Instant>,
    logged_overruns: u32,
    jitter: JitterHistogram,
    /// The learned-state writer thread's handle (`None`: in memory only).
    writer: Option<StateWriter>,
    /// What [`realtime::apply`] granted (reported in the summary).
    pub granted: Granted,
    /// Where guided commissioning writes its snippet (`learning.state_dir`).
    snippet_dir: Option<std::path::PathBuf>,
}

impl ControlLoop {
    pub fn new(cfg: &Config, mut ctx: LoopContext) -> Self {
        let start = Instant::now();
        let axes = cfg.axes.len();
        let first = Some(std::mem::replace(&mut ctx.on_first_cycle, Box::new(|| {})));
        let names: Vec<String> = cfg.axes.iter().map(|a| a.name.clone()).collect();
        let mut cycle = ControlCycle::new(cfg);
        let writer = ctx.state_writer.take();
        for (i, s) in std::mem::take(&mut ctx.restore).into_iter().enumerate() {
            let Some(s) = s else { continue };
            let name = names.get(i).map_or("?", String::as_str);
            if let Err(e) = cycle.restore_learned(i, s) {
                tracing::warn!(axis = name, error = %e, "learned state refused: starting from the config");
                // The file must not keep offering the refused state.
                if let Some(a) = cycle.axes().get(i) {
                    persist(writer.as_ref(), name, i, a.learned_state());
                }
            }
        }
        Self {
            period: cfg.control.cycle,
            shutdown_timeout: cfg.control.shutdown_timeout,
            cycle,
            names,
            start,
            next: start,
            diag: Diagnostics::default(),
            // Room for a few events per axis per cycle: no growth in steady state.
            events: Vec::with_capacity(8 * axes.max(1)),
            inputs: PlcInputs {
                axes: Vec::with_capacity(axes),
                ..PlcInputs::default()
            },
            outputs: ControllerOutputs::zeroed(axes),
            packed_in: Vec::with_capacity(PlcInputs::packed_len(axes)),
            arrived: Vec::with_capacity(axes),
            packed_out: Vec::with_capacity(ControllerOutputs::packed_len(axes)),
            cycles: 0,
            first,
            shutdown_deadline: None,
            last_overrun_log: None,
            logged_overruns: 0,
            jitter: JitterHistogram::default(),
            writer,
            granted: Granted::default(),
            snippet_dir: cfg
                .learning
                .state_dir
                .clone()
                .filter(|_| cfg.learning.enabled),
            ctx,
        }
    }

    /// Sleep until the next instant of the grid (at once if it has passed).
    pub fn sleep_until_due(&self) {
        let now = Instant::now();
        if now < self.next {
            std::thread::sleep(self.next - now);
        }
    }

    /// One cycle, woken at `woke`: snapshot, the pure cycle, publish, logs
    /// of events, watchdog ping, shutdown handling. `Some` when the loop ends.
    pub fn cycle(&mut self, woke: Instant) -> Option<LoopSummary> {
        let period = self.period;
        let late = woke.saturating_duration_since(self.next);
        self.jitter.record(late.as_micros() as u64);
        let mut on_time = true;
        if late > period / 2 {
            on_time = false;
            let missed = (late.as_nanos() / period.as_nanos().max(1)) as u32;
            self.diag.overruns = self.diag.overruns.saturating_add(missed.max(1));
            self.next += period * missed;
        }
        self.next += period;

        let now_s = woke.duration_since(self.start).as_secs_f64();
        self.diag.connections = (self.ctx.connections)();
        self.diag.uptime_s = woke.duration_since(self.start).as_secs() as u32;
        self.ctx.image.snapshot_inputs_stamped_into(
            &mut self.packed_in,
            &mut self.inputs,
            &mut self.arrived,
        );
        // On the cycle's clock; the cycle checks it (not after `now_s`, not too old).
        for (a, at) in self.inputs.axes.iter_mut().zip(&self.arrived) {
            a.position_stamp_s = at
                .and_then(|t| t.checked_duration_since(self.start))
                .map(|d| d.as_secs_f64());
        }
        self.cycle.run_into(
            now_s,
            &self.inputs,
            self.diag,
            &mut self.events,
            &mut self.outputs,
        );
        self.ctx
            .image
            .publish_with(&self.outputs, &mut self.packed_out);
        self.cycles += 1;
        if let Some(console) = self.ctx.console.as_mut() {
            console.after_cycle(
                now_s,
                late.as_secs_f64(),
                &self.inputs,
                &self.outputs,
                &self.cycle,
                &self.events,
                self.cycles,
            );
        }

        let exec = woke.elapsed();
        self.diag.cycle_max_us = self.diag.cycle_max_us.max(exec.as_micros() as u32);
        if exec > period {
            on_time = false;
            self.diag.overruns = self.diag.overruns.saturating_add(1);
        }
        for (i, e) in self.events.drain(..) {
            let name = self.names.get(i).map_or("?", String::as_str);
            log_event(name, &e);
            // Once per taught move or command 4, never per cycle.
            if let Event::Learned { state, .. } | Event::Forgotten { state } = e {
                persist(self.writer.as_ref(), name, i, state);
            } else if let Event::Commissioned(report) = &e {
                crate::http::commission::write_snippet(self.snippet_dir.clone(), name, report);
            }
        }
        if self.diag.overruns > self.logged_overruns
            && self
                .last_overrun_log
                .is_none_or(|t| woke.duration_since(t) >= Duration::from_secs(10))
        {
            tracing::warn!(
                overruns = self.diag.overruns,
                cycle_max_us = self.diag.cycle_max_us,
                "control cycle overruns"
            );
            self.logged_overruns = self.diag.overruns;
            self.last_overrun_log = Some(woke);
        }
        if let Some(f) = self.first.take() {
            f();
        }
        if on_time {
            self.ctx.notifier.cycle_on_time(woke);
        }

        if !self.ctx.shutdown.load(Ordering::Acquire) {
            return None;
        }
        let deadline = match self.shutdown_deadline {
            Some(d) => d,
            None => {
                self.cycle.begin_shutdown(now_s);
                tracing::info!(
                    moving = !self.cycle.at_standstill(),
                    "shutdown: ramping axes to standstill"
                );
                let d = woke + self.shutdown_timeout;
                self.shutdown_deadline = Some(d);
                d
            }
        };
        if !(self.cycle.at_standstill() || woke >= deadline) {
            return None;
        }
        let standstill = self.cycle.at_standstill();
        if !standstill {
            tracing::error!("shutdown timeout: axes still moving");
        }
        Some(self.summary(standstill))
    }

    /// The figures so far.
    pub fn summary(&self, standstill: bool) -> LoopSummary {
        LoopSummary {
            cycles: self.cycles,
            overruns: self.diag.overruns,
            cycle_max_us: self.diag.cycle_max_us,
            late_p50_us: self.jitter.quantile_us(0.5),
            late_p99_us: self.jitter.quantile_us(0.99),
            late_max_us: self.jitter.max_us(),
            standstill,
            granted: self.granted,
        }
    }

    /// The outputs published by the last cycle.
    pub fn outputs(&self) -> &ControllerOutputs {
        &self.outputs
    }
}

/// Hand a state to the writer thread without blocking.
fn persist(writer: Option<&StateWriter>, axis: &str, i: usize, state: LearnedState) {
    if let Some(w) = writer {
        if let Err(e) = w.request(PersistRequest { axis: i, state }) {
            tracing::warn!(axis, error = %e, "learned state not persisted");
        }
    }
}

/// `delay 0.150 → 0.198 s, speed ratio 1.0000 → 0.9850, braking distance 0.020 → 0.041 m (measured 0.043 m); delay fits stage 1 0.214 s, stage 3 0.198 s`
/// (`none` for a fit the move did not have)
/// (formatted only when the log line is written; no allocation of its own).
struct LessonLine<'a>(&'a Lesson);

impl std::fmt::Display for LessonLine<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let l = self.0;
        write!(
            f,
            "delay {:.3} → {:.3} s, speed ratio {:.4} → {:.4}, braking distance {:.3} → {:.3} m",
            l.delay_s.0,
            l.delay_s.1,
            l.speed_ratio.0,
            l.speed_ratio.1,
            l.braking_distance_m.0,
            l.braking_distance_m.1,
        )?;
        if let Some(m) = l.measured_braking_m {
            write!(f, " (measured {m:.3} m)")?;
        }
        let (d1, d3) = l.measured_delay_s;
        write!(
            f,
            "; delay fits stage 1 {}, stage 3 {}",
            DelayFit(d1),
            DelayFit(d3)
        )
    }
}

/// One delay fit of a [`LessonLine`]: `0.214 s`, or `none` (the move had no
/// trustworthy fit) rather than a `NaN` the commissioning engineer must decode.
struct DelayFit(Option<f64>);

impl std::fmt::Display for DelayFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(d) => write!(f, "{d:.3} s"),
            None => f.write_str("none"),
        }
    }
}

fn log_event(axis: &str, e: &Event) {
    match e {
        Event::Accepted {
            seq,
            command,
            target_m,
        } => tracing::info!(axis, seq, command, target_m, "command accepted"),
        Event::Rejected { seq, command, code } => {
            tracing::warn!(
                axis,
                seq,
                command,
                code = code.code(),
                ?code,
                "command rejected"
            )
        }
        Event::Refused {
            seq,
            command,
            result,
        } => tracing::warn!(
            axis,
            seq,
            command,
            result = result.code(),
            ?result,
            "command refused"
        ),
        Event::Faulted(f) => tracing::error!(
            axis,
            code = f.code.code(),
            fault = ?f.code,
            value = f.value,
            "fault latched: controlled stop"
        ),
        Event::Arrived { error_m } => tracing::info!(axis, remaining_m = error_m, "arrived"),
        Event::Learned { lesson, .. } => tracing::info!(
            axis,
            moves = lesson.moves,
            "learned from the move: {}",
            LessonLine(lesson)
        ),
        Event::Forgotten { .. } => {
            tracing::info!(
                axis,
                "command 4: learned state forgotten, back to the config"
            )
        }
        // The snippet itself is logged by `write_snippet`.
        Event::Commissioned(_) => {}
        Event::CommissionFailed(why) => tracing::warn!(
            axis,
            reason_code = why.code(),
            "commissioning ended without a snippet: {}",
            why.message()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lesson_line_names_a_missing_delay_fit_none() {
        let lesson = Lesson {
            delay_s: (0.15, 0.213),
            speed_ratio: (1.0, 0.9851),
            braking_distance_m: (0.020, 0.039),
            measured_braking_m: Some(0.041),
            measured_delay_s: (None, Some(0.2134)),
            delay_fits: (None, None),
            moves: 1,
        };
        assert_eq!(
            LessonLine(&lesson).to_string(),
            "delay 0.150 → 0.213 s, speed ratio 1.0000 → 0.9851, braking distance 0.020 → 0.039 m \
             (measured 0.041 m); delay fits stage 1 none, stage 3 0.213 s"
        );
    }
}
