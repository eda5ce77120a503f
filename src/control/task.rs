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
use crate::learning::{PersistRequest, StateWriter};
use crate::planner::learn::{LearnedState, Lesson};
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
    /// Per axis (config order): a persisted state to restore before the first cycle.
    pub restore: Vec<Option<LearnedState>>,
    /// Where new learned states go (`None`: in memory only). Never blocks.
    pub state_writer: Option<StateWriter>,
}

/// Run the control loop until shutdown and standstill (or the shutdown timeout).
pub fn run(cfg: &Config, mut ctx: LoopContext) -> LoopSummary {
    let period = cfg.control.cycle;
    let mut cycle = ControlCycle::new(cfg);
    let names: Vec<String> = cfg.axes.iter().map(|a| a.name.clone()).collect();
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

        let exec = woke.elapsed();
        diag.cycle_max_us = diag.cycle_max_us.max(exec.as_micros() as u32);
        if exec > period {
            on_time = false;
            diag.overruns = diag.overruns.saturating_add(1);
        }
        for (i, e) in events.drain(..) {
            let name = names.get(i).map_or("?", String::as_str);
            log_event(name, &e);
            match e {
                Event::Learned { state, .. } | Event::Forgotten { state } => {
                    persist(writer.as_ref(), name, i, state)
                }
                _ => {}
            }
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

/// Hand a state to the writer thread without blocking.
fn persist(writer: Option<&StateWriter>, axis: &str, i: usize, state: LearnedState) {
    if let Some(w) = writer {
        if let Err(e) = w.request(PersistRequest { axis: i, state }) {
            tracing::warn!(axis, error = %e, "learned state not persisted");
        }
    }
}

/// `delay 0.150 → 0.198 s, speed ratio 1.000 → 0.985, braking distance 0.020 → 0.041 m (measured 0.043 m)`
fn lesson_line(l: &Lesson) -> String {
    let measured = l
        .measured_braking_m
        .map_or(String::new(), |m| format!(" (measured {m:.3} m)"));
    format!(
        "delay {:.3} → {:.3} s, speed ratio {:.4} → {:.4}, braking distance {:.3} → {:.3} m{measured}",
        l.delay_s.0,
        l.delay_s.1,
        l.speed_ratio.0,
        l.speed_ratio.1,
        l.braking_distance_m.0,
        l.braking_distance_m.1,
    )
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
        Event::Learned { lesson, .. } => tracing::info!(
            axis,
            moves = lesson.moves,
            "learned from the move: {}",
            lesson_line(lesson)
        ),
        Event::Forgotten { .. } => {
            tracing::info!(
                axis,
                "command 4: learned state forgotten, back to the config"
            )
        }
    }
}
