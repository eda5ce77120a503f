//! # crane-planner
//!
//! An online anti-sway positioning planner for overhead cranes (He, Fang et al.),
//! served to a PLC over Modbus/TCP.
//!
//! # Layout
//! Pure core (no tokio, no clock, no I/O; most tests live here):
//! - [`planner`]: the five-stage online planner, braking table, sway estimate,
//!   slip estimate, baselines (offline three-stage, PID).
//! - [`plant`]: simulated crane axis (drive, pendulum, laser) and commissioning.
//! - [`runner`]: closed-loop runs of a controller against the plant in simulated time.
//! - [`compare`]: the paper's Table 2, online vs offline vs PID.
//! - [`compare_profiles`]: `paper` vs `direct` vs the zero-sway time bound.
//! - [`contract`]: the PLC contract — command, result, stage, fault and
//!   status codes, the register field table and its layout (pure, no deps).
//! - [`config`]: raw TOML → validated [`config::Config`], every problem in one run.
//! - [`registers`]: register map from the config, word codecs, the shared
//!   register image (one short lock).
//! - [`control`]: per-axis command handshake, supervision, faults and the
//!   control cycle, plus the thin loop thread ([`control::task`]) and its
//!   optional real-time scheduling ([`control::realtime`]).
//!
//! Thin shell:
//! - [`server`]: the guarded Modbus/TCP server (frames parsed once, answered
//!   by a synchronous register-bank handler).
//! - [`http`]: the read-only commissioning console (axum): Prometheus
//!   `/metrics`, JSON status and move records, the live page. Its
//!   [`http::record`] (move records, traces) is pure and runs on the control
//!   thread; [`http::publish`] hands the results over without blocking it.
//! - [`learning`]: the learned-state file (format pure; writer thread, atomic writes).
//! - [`daemon`]: `crane-planner run` wiring and signals; [`systemd`]: sd_notify.
#![forbid(unsafe_code)]

pub mod compare;
pub mod compare_profiles;
pub mod config;
pub mod contract;
pub mod control;
pub mod daemon;
pub mod http;
pub mod learning;
pub mod planner;
pub mod plant;
pub mod registers;
pub mod runner;
pub mod server;
pub mod systemd;
