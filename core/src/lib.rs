//! # crane-core
//!
//! The pure core of crane-planner: everything that decides what the crane does,
//! with no tokio, no clock and no sockets (time comes in as a parameter; the one
//! I/O is reading the config file, in [`config::load`]). The daemon
//! (`crane-planner`) and the simulator (`crane-sim`) are both built on it; most
//! of the project's tests are unit tests here.
//!
//! # Layout
//! - [`contract`]: the PLC contract — command, result, stage, fault and
//!   status codes, the register field table and its layout (pure, no deps).
//! - [`planner`]: the five-stage online planner, braking table, sway estimate,
//!   the estimators over laser samples (`planner::estimate`: least squares, ramp
//!   and slope fits, speed ratio, braking model, delay fusion, standstill, the
//!   commissioning delay test), learning, baselines (offline three-stage, PID).
//! - [`config`]: raw TOML → validated [`config::Config`], every problem in one run.
//! - [`registers`]: register map from the config, word codecs, the typed
//!   per-cycle views, the shared register image (one short lock).
//! - [`control`]: per-axis command handshake, supervision, heartbeat watchdog,
//!   faults and the control cycle. The thread that runs it every
//!   `control.cycle_ms` is the daemon's (`crane_planner::control`).
//! - [`zones`]: destinations and protected zones: geometry, the sway offset
//!   bound and the sequencing of a move around the zones.
//! - `test_support` (tests only: `cfg(test)` or the `test-support` feature the
//!   workspace's dev-dependencies turn on): fixtures the tests share.
//!
//! Why a crate of its own: the daemon's shell (Modbus server, console,
//! learned-state file, systemd) and the simulator's plant and plots both depend
//! on this crate, never the other way round, so the core cannot reach for a
//! runtime or a socket by accident (its dependencies are serde, toml/config
//! parsing, ipnet and thiserror; `core/clippy.toml` refuses the clock and
//! sleeping), and neither binary ships the other's code. A test that needs the
//! simulated plant (the control cycle learning on a crane) lives in crane-sim,
//! where the plant is.

pub mod commission;
pub mod config;
pub mod contract;
pub mod control;
pub mod planner;
pub mod registers;
#[cfg(any(test, feature = "test-support"))]
pub mod test_support;
pub mod zones;
