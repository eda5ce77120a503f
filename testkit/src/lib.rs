//! The test kit of the workspace: what the integration tests (`tests/`,
//! `sim/tests/`), the load bench (`benches/`) and the fuzz targets (`fuzz/`)
//! share, in one crate instead of files included by path into each of them.
//!
//! - [`daemon`]: the real `crane-planner` binary on a loopback port, its
//!   register map from its own `map --format csv` output (the contract a PLC
//!   programmer sees), and a named-field Modbus client ([`daemon::Plc`]);
//! - [`plc`]: the PLC's side of the contract (one FC3 for the whole block, a
//!   command written as docs/PLC.md asks), free of any test binary's
//!   environment so the bench uses it too;
//! - [`rig`]: a PLC with an ideal crane that can lie about any input;
//! - [`sim`]: the real `crane-sim` binary running scenarios, its JSON report;
//! - [`console`]: the daemon with its HTTP console, a minimal HTTP client;
//! - [`server`]: the Modbus server alone on an in-memory bank, raw frames;
//! - [`tls`]: Modbus/TCP Security: certificates made with rcgen (the role
//!   extension), `[server.tls]`, a rustls client;
//! - [`tool`]: external programs a test needs (skipped without them, failed
//!   under `CI`);
//! - [`log`]: a child's stderr read line by line on a thread of its own;
//! - [`closed_loop`], [`envelope`]: in-process moves on the simulated plant
//!   with a planner commissioned on it (no daemon, no Modbus);
//! - [`fuzz`]: the fuzz harness bodies, run by the cargo-fuzz targets and
//!   replayed over the kept corpus by `tests/fuzz_replay.rs`.
//!
//! The daemon's path exists only in its own package's tests and benches
//! (`CARGO_BIN_EXE_crane-planner`), so whatever starts a program takes a
//! [`Bin`], made at the call site by [`bin!`]. A dev-dependency only: nothing
//! here is linked into the daemon or crane-sim's binary. Everything but
//! [`fuzz`] is behind the default `harness` feature, so fuzz/ builds with the
//! daemon's library and crane-core alone.
//!
//! Helpers panic with a message on anything unexpected: a failed harness step
//! is a failed test.

pub mod fuzz;

#[cfg(feature = "harness")]
pub mod closed_loop;
#[cfg(feature = "harness")]
pub mod console;
#[cfg(feature = "harness")]
pub mod daemon;
#[cfg(feature = "harness")]
pub mod envelope;
#[cfg(feature = "harness")]
pub mod log;
#[cfg(feature = "harness")]
pub mod plc;
#[cfg(feature = "harness")]
pub mod rig;
#[cfg(feature = "harness")]
pub mod server;
#[cfg(feature = "harness")]
pub mod sim;
#[cfg(feature = "harness")]
pub mod tls;
#[cfg(feature = "harness")]
pub mod tool;

#[cfg(feature = "harness")]
pub use sim::Bin;

/// The [`Bin`] of this build's `crane-planner`, for a test or bench of the
/// crane-planner package (the only one cargo gives its path:
/// `env!("CARGO_BIN_EXE_crane-planner")` is expanded at the call site).
#[cfg(feature = "harness")]
#[macro_export]
macro_rules! bin {
    () => {
        $crate::Bin::new(env!("CARGO_BIN_EXE_crane-planner"))
    };
}
