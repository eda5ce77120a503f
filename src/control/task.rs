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

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::axis::Event;
use super::cycle::{ControlCycle, Diagnostics};
use super::jitter::JitterHistogram;
use crate::config::Config;
use crate::registers::SharedImage;
use crate::systemd::Notifier;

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
}

/// Run the control loop until shutdown and standstill (or the shutdown timeout).
pub fn run(cfg: &Config, mut ctx: LoopContext) -> LoopSummary {
    let period = cfg.control.cycle;
    let mut cycle = ControlCycle::new(cfg);
    let names: Vec<String> = cfg.axes.iter().map(|a| a.name.clone()).collect();
    let start = Instant::now();
    let mut next = start;
    let mut diag = Diagnostics::default();
    let mut events = Vec::new();
    let mut cycles: u64 = 0;
    let mut first = Some(ctx.on_first_cycle);
    let mut shutdown_deadline: Option<Instant> = None;
    let mut last_overrun_log: Option<Instant> = None;
    let mut logged_overruns = 0u32;
    let mut jitter = JitterHistogram::default();

    loop {
        let now = Instant::now();
        if now < next {
            std::thread::sleep(next - now);
        }
        let woke = Instant::now();
        let late = woke.saturating_duration_since(next);
        jitter.record(late.as_micros() as u64);
        let mut on_time = true;
        if late > period / 2 {
            on_time = false;
            let missed = (late.as_nanos() / period.as_nanos().max(1)) as u32;
            diag.overruns = diag.overruns.saturating_add(missed.max(1));
            next += period * missed;
        }
        next += period;

        let now_s = woke.duration_since(start).as_secs_f64();
        diag.connections = (ctx.connections)();
        diag.uptime_s = woke.duration_since(start).as_secs() as u32;
        let inputs = ctx.image.snapshot_inputs();
        let outputs = cycle.run(now_s, &inputs, diag, &mut events);
        ctx.image.publish(&outputs);
        cycles += 1;
        if let Some(console) = ctx.console.as_mut() {
            console.after_cycle(
                now_s,
                late.as_secs_f64(),
                &inputs,
                &outputs,
                &cycle,
                &events,
                cycles,
            );
        }

        let exec = woke.elapsed();
        diag.cycle_max_us = diag.cycle_max_us.max(exec.as_micros() as u32);
        if exec > period {
            on_time = false;
            diag.overruns = diag.overruns.saturating_add(1);
        }
        for (i, e) in events.drain(..) {
            log_event(names.get(i).map_or("?", String::as_str), &e);
        }
        if diag.overruns > logged_overruns
            && last_overrun_log.is_none_or(|t| woke.duration_since(t) >= Duration::from_secs(10))
        {
            tracing::warn!(
                overruns = diag.overruns,
                cycle_max_us = diag.cycle_max_us,
                "control cycle overruns"
            );
            logged_overruns = diag.overruns;
            last_overrun_log = Some(woke);
        }
        if let Some(f) = first.take() {
            f();
        }
        if on_time {
            ctx.notifier.cycle_on_time(woke);
        }

        if ctx.shutdown.load(Ordering::Acquire) {
            let deadline = *shutdown_deadline.get_or_insert_with(|| {
                cycle.begin_shutdown(now_s);
                tracing::info!(
                    moving = !cycle.at_standstill(),
                    "shutdown: ramping axes to standstill"
                );
                woke + cfg.control.shutdown_timeout
            });
            if cycle.at_standstill() || woke >= deadline {
                let standstill = cycle.at_standstill();
                if !standstill {
                    tracing::error!("shutdown timeout: axes still moving");
                }
                return LoopSummary {
                    cycles,
                    overruns: diag.overruns,
                    cycle_max_us: diag.cycle_max_us,
                    late_p50_us: jitter.quantile_us(0.5),
                    late_p99_us: jitter.quantile_us(0.99),
                    late_max_us: jitter.max_us(),
                    standstill,
                };
            }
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
        Event::Faulted(f) => tracing::error!(
            axis,
            code = f.code.code(),
            fault = ?f.code,
            value = f.value,
            "fault latched: controlled stop"
        ),
        Event::Arrived { error_m } => tracing::info!(axis, remaining_m = error_m, "arrived"),
    }
}
