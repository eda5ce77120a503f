//! # crane-planner
//!
//! An online anti-sway positioning planner for overhead cranes (He, Fang et al.),
//! served to a PLC over Modbus/TCP: the daemon.
//!
//! # Layout
//! The decisions are made in the pure core, [`crane_core`] (planner, register
//! map and codecs, control cycle, validated config: no tokio, no clock, no
//! sockets). This crate is the thin shell around it:
//! - [`server`]: the guarded Modbus/TCP server (frames parsed once, answered
//!   by a synchronous register-bank handler; on a thread of its own with a
//!   current-thread runtime, its timeouts checked by a sweeper thread).
//! - [`control`]: the control thread that runs the core's cycle every
//!   `control.cycle_ms` ([`control::task`]), its optional real-time scheduling
//!   ([`control::realtime`]) and wake-up lateness histogram.
//! - [`http`]: the read-only commissioning console (axum): Prometheus
//!   `/metrics`, JSON status and move records, the live page. Its
//!   [`http::record`] (move records, traces) is pure and runs on the control
//!   thread; [`http::publish`] hands the results over without blocking it.
//! - [`learning`]: the learned-state file (format pure; writer thread, atomic writes).
//! - [`daemon`]: `crane-planner run` wiring and signals; [`systemd`]: sd_notify.
//!
//! The simulated crane, the closed-loop comparisons and the plots are in
//! `crane-sim` (sim/), so the daemon links none of them.

pub mod commission_follow;
pub mod control;
pub mod daemon;
pub mod http;
pub mod learning;
pub mod server;
pub mod systemd;
