//! Configuration: embedded default ← TOML file ← environment, parsed into raw
//! serde types (unknown keys refused), then validated into [`Config`], which
//! cannot hold an invalid value.
//!
//! API CONTRACT: the validated types below are used by control/, server/, sim/.
//!
//! Layers, later wins: the embedded `default.toml` (the paper's numbers, axes
//! `bridge` and `trolley`) ← an optional TOML file ← environment variables
//! `CRANE_PLANNER__<SECTION>__<KEY>` (e.g. `CRANE_PLANNER__CONTROL__CYCLE_MS=20`,
//! `CRANE_PLANNER__AXES__TROLLEY__V_MAX=0.8`, lists comma-separated:
//! `CRANE_PLANNER__SERVER__WRITERS=10.0.0.5,10.0.0.6`). A file that defines
//! `[axes]` replaces the default axes entirely (so a one-axis crane is
//! possible). Axes are ordered by name, and that order is the register order.
//!
//! Every problem is collected, not just the first: [`ConfigError`] prints one
//! `key: problem` line each.

mod collect;
mod env_names;
mod error;
mod fault_decel;
mod load;
pub mod raw;
mod sites;
mod sway_sensor;
mod tls;
mod types;
mod validate;

pub use error::{ConfigError, Problem};
pub use load::{from_toml_str, load, load_with_env, ENV_PREFIX, STATE_DIRECTORY_ENV};
pub use validate::{validate, AXIS_NAME_MAX_LEN};

use std::net::SocketAddr;
use std::time::Duration;

use crate::planner::PlannerParams;

/// 32-bit value word order in the register image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WordOrder {
    /// High word first (Siemens S7 REAL/DINT). Default.
    #[default]
    HighFirst,
    LowFirst,
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub server: ServerConfig,
    pub control: ControlConfig,
    pub hoist: HoistConfig,
    pub registers: RegistersConfig,
    pub log: LogConfig,
    pub http: HttpConfig,
    pub learning: LearningConfig,
    /// Axes ordered by name (the default has `bridge` then `trolley`); the
    /// register layout and the control cycle's per-axis vectors use this order.
    pub axes: Vec<AxisConfig>,
    /// `[[destinations]]` in file order (ids unique, inside the limits, outside
    /// every zone on the axes they define).
    pub destinations: Vec<crate::zones::Destination>,
    /// `[[zones]]` in file order (each constrains an axis and meets its limits).
    pub zones: Vec<crate::zones::Zone>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    /// Plain Modbus/TCP; `None` = off (`server.listen = ""`, TLS only).
    pub listen: Option<SocketAddr>,
    /// Who may connect.
    pub clients: Vec<ipnet::IpNet>,
    /// Who may write; defaults to `clients`.
    pub writers: Vec<ipnet::IpNet>,
    pub max_connections: usize,
    pub idle_timeout: Duration,
    /// Modbus unit ids served (default 0, 1, 255).
    pub unit_ids: Vec<u8>,
    /// Slots of `max_connections` that readers (peers not in `writers`) may
    /// not take; always below `max_connections`.
    pub reserved_for_writers: usize,
    /// Modbus/TCP Security (`[server.tls]`); `None` = off.
    pub tls: Option<TlsConfig>,
}

/// `[server.tls]`: Modbus/TCP Security, TLS 1.2/1.3 with client certificates
/// and the role of the certificate's extension (OID 1.3.6.1.4.1.50316.802.1).
/// The files were readable PEM of the right kind when the config was loaded;
/// the daemon parses them (and re-reads them on SIGHUP).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsConfig {
    pub listen: SocketAddr,
    /// The server's certificate chain (PEM, leaf first).
    pub cert: std::path::PathBuf,
    /// The server's private key (PEM: PKCS#8, PKCS#1 or SEC1).
    pub key: std::path::PathBuf,
    /// The CA(s) client certificates must chain to (PEM).
    pub client_ca: std::path::PathBuf,
    /// Roles that may write (the PLC).
    pub writer_roles: Vec<String>,
    /// Roles that may only read.
    pub reader_roles: Vec<String>,
    /// A client certificate without a valid role is refused at the
    /// handshake; `false`: it is a reader.
    pub require_role: bool,
    /// A TCP connection that has not finished the handshake by then is closed.
    pub handshake_timeout: Duration,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControlConfig {
    pub cycle: Duration,
    pub heartbeat_timeout: Duration,
    /// Longest time SIGTERM waits for moving axes to ramp to standstill.
    pub shutdown_timeout: Duration,
    /// SCHED_FIFO priority (1..=99) for the control thread; `None` = the
    /// normal scheduler.
    pub realtime_priority: Option<u8>,
    /// Core id the control thread is pinned to; `None` = not pinned.
    pub cpu: Option<usize>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct HoistConfig {
    /// Accepted rope length range, m (outside → fault 5).
    pub rope_length_min_m: f64,
    pub rope_length_max_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RegistersConfig {
    pub word_order: WordOrder,
    /// Address of the first register of the automatic layout.
    pub base_address: u16,
    /// Explicit addresses by field name (e.g. "trolley.position" = 100).
    pub addresses: std::collections::BTreeMap<String, u16>,
}

/// The read-only commissioning console (`src/http`).
#[derive(Debug, Clone, PartialEq)]
pub struct HttpConfig {
    /// Where the console listens; `None` = disabled (`http.listen = ""`).
    pub listen: Option<SocketAddr>,
    /// `http.crane`: the crane's name on the page and as the `crane` label of
    /// every metric ([`crane_name`]); `None` = not set.
    pub crane: Option<String>,
}

/// Longest `http.crane` (a Prometheus label value and a page heading).
pub const CRANE_NAME_MAX_LEN: usize = 64;

/// Why a crane name (`http.crane`) is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CraneNameError {
    #[error("must not be empty (leave the key out for no name)")]
    Empty,
    #[error("must not start or end with white space, got {0:?}")]
    Untrimmed(String),
    #[error("must be at most {max} characters, got {len}", max = CRANE_NAME_MAX_LEN)]
    TooLong { len: usize },
    #[error("must not contain control characters, got {0:?}")]
    Control(String),
}

/// Check a crane name: 1–64 characters, no control characters, no white
/// space at either end (`"bay-3 crane 2"`).
pub fn crane_name(name: &str) -> Result<String, CraneNameError> {
    if name.is_empty() {
        return Err(CraneNameError::Empty);
    }
    if name.trim() != name {
        return Err(CraneNameError::Untrimmed(name.to_string()));
    }
    let len = name.chars().count();
    if len > CRANE_NAME_MAX_LEN {
        return Err(CraneNameError::TooLong { len });
    }
    if name.chars().any(char::is_control) {
        return Err(CraneNameError::Control(name.to_string()));
    }
    Ok(name.to_string())
}

#[derive(Debug, Clone, PartialEq)]
pub struct LogConfig {
    /// tracing filter used when RUST_LOG is not set (e.g. "info").
    pub level: String,
}

/// `[learning]`: identify the crane from the laser and keep what was learned.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningConfig {
    /// Off: the planner uses the configured values only, nothing is persisted.
    pub enabled: bool,
    /// Directory of the learned-state file; `None`: kept in memory only.
    pub state_dir: Option<std::path::PathBuf>,
    /// Where `state_dir` came from (logged at start).
    pub state_dir_source: StateDirSource,
}

/// Where [`LearningConfig::state_dir`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateDirSource {
    /// `learning.state_dir` in the file or `CRANE_PLANNER__LEARNING__STATE_DIR`.
    Config,
    /// `$STATE_DIRECTORY` (systemd `StateDirectory=`).
    StateDirectoryEnv,
    /// `crane-planner run --state-dir`.
    CommandLine,
    /// Neither: in memory only (or `state_dir = ""` given explicitly).
    None,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AxisConfig {
    pub name: String,
    pub planner: PlannerParams,
    pub position_min_m: f64,
    pub position_max_m: f64,
    /// Laser noise margin added to the travel-based jump limit, m.
    pub position_noise_m: f64,
    /// A position that does not change for this long while the axis is
    /// commanded above v_min/2 is stale (fault 3).
    pub position_frozen_timeout: Duration,
    /// `fault_decel_mps2`: the ramp to 0 after a fault, m/s²; `None` = the
    /// planner's own ramp at the rope length of the moment
    /// ([`crate::control::stopping::fault_decel_mps2`]).
    pub fault_decel_mps2: Option<f64>,
    /// The sway sensor and the start refusal ([`SwayConfig`]).
    pub sway: SwayConfig,
}

pub use sway_sensor::{SwayConfig, MAX_START_SWAY_MAX_DEG, SWAY_SENSOR_LATENCY_MAX_S};

impl Default for Config {
    /// The embedded default configuration (`default.toml`).
    fn default() -> Self {
        // The embedded default is a build artefact, not input; a unit test
        // proves it valid, so this cannot fail in a shipped build.
        #[allow(clippy::expect_used)]
        from_toml_str("").expect("embedded default.toml is valid")
    }
}

impl Config {
    /// The axis with this name.
    pub fn axis(&self, name: &str) -> Option<&AxisConfig> {
        self.axes.iter().find(|a| a.name == name)
    }

    /// The destination with this id (what the PLC writes to `<axis>.destination`).
    pub fn destination(&self, id: u16) -> Option<&crate::zones::Destination> {
        self.destinations.iter().find(|d| d.id == id)
    }
}

#[cfg(test)]
mod commissioning_tests;
#[cfg(test)]
mod fault_decel_tests;
#[cfg(test)]
mod learning_tests;
#[cfg(test)]
mod tests;
