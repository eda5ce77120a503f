//! The learned-state file format (pure: text in, decisions out).
//!
//! ```json
//! {
//!   "format": "crane-planner learned state",
//!   "version": 3,
//!   "axes": {
//!     "trolley": {
//!       "learned_against": { "dead_time_s": 0.15, "braking_table_rope_length_m": 4.0,
//!                            "braking_table": [[0.08, 0.017], ...] },
//!       "state": { "delay_s": 0.2, "speed_ratio": 0.985, "moves": 3,
//!                  "braking": { "coast_delay_s": 0.21, "coast_delay_s_per_mps2": 0.0,
//!                               "slide_m": -0.0001, "measurements": 2,
//!                               "measured": { "coefficients": [...], "information": [...] },
//!                               "prior_delay_s": 0.214, "table_coast": {...} } }
//!     }
//!   }
//! }
//! ```
//! `state` is the planner's own [`LearnedState`]. The fingerprint holds the
//! configured values themselves (not a hash), so the log can say which one changed.
//!
//! Versions: 2 (this build) holds the braking model whose coast depends on the brake
//! ramp (`crane_core::planner::estimate::braking`). A version-1 file is migrated where
//! that is clean ([`v1`]): its delay, speed ratio and move count are kept, its braking
//! fit (a coast without the ramp term, fitted from sums the new model cannot use) is
//! dropped, so that axis's braking starts from the configured table again; the
//! start-up log says so per axis.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crane_core::config::AxisConfig;
use crane_core::planner::learn::LearnedState;
use crane_core::planner::PlannerParams;

/// The file's name inside `learning.state_dir`.
pub const FILE_NAME: &str = "learned.json";
/// The `format` tag: refuses a JSON file that is something else.
pub const FORMAT: &str = "crane-planner learned state";
/// The format version this build writes and reads.
pub const VERSION: u32 = 3;

/// The configured values a state was learned against. Any change discards
/// that axis's state: the braking table and its rope length describe the
/// braking model the learning corrected, and a new `dead_time_s` means the
/// drive (or its parameters) was changed and re-entered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fingerprint {
    pub dead_time_s: f64,
    pub braking_table_rope_length_m: f64,
    /// `[v_b m/s, d_b m]` points.
    pub braking_table: Vec<(f64, f64)>,
}

impl Fingerprint {
    pub fn of(p: &PlannerParams) -> Fingerprint {
        Fingerprint {
            dead_time_s: p.dead_time_s(),
            braking_table_rope_length_m: p.braking_table_rope_length_m(),
            braking_table: p.braking_table().points().to_vec(),
        }
    }

    /// The config keys that differ between `self` (the file) and `now`.
    pub fn changed_keys(&self, now: &Fingerprint) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.dead_time_s != now.dead_time_s {
            v.push("dead_time_s");
        }
        if self.braking_table != now.braking_table {
            v.push("braking_table");
        }
        if self.braking_table_rope_length_m != now.braking_table_rope_length_m {
            v.push("braking_table_rope_length");
        }
        v
    }
}

/// One axis in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisEntry {
    pub learned_against: Fingerprint,
    pub state: LearnedState,
    /// Read from an older version whose braking fit could not be carried over
    /// (dropped: braking starts from the configured table). Never written.
    #[serde(skip)]
    pub braking_dropped_from_version: Option<u32>,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateFile {
    pub format: String,
    pub version: u32,
    pub axes: BTreeMap<String, AxisEntry>,
}

/// Why a file's content is not usable (the daemon then starts from the config).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("not valid JSON: {0}")]
    Json(String),
    #[error("not a crane-planner learned-state file (format {0:?})")]
    Format(String),
    #[error(
        "format version {found} is not supported (this build reads versions {}, {} and {VERSION})",
        v1::VERSION,
        v2::VERSION
    )]
    Version { found: u64 },
    #[error("malformed content: {0}")]
    Content(String),
}

/// What to do with one configured axis.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisRestore {
    /// Learned against the same configured values: restore it.
    Restore(LearnedState),
    /// Nothing in the file for this axis.
    Missing,
    /// Learned against other values: start from the config (these keys changed).
    Discard { changed: Vec<&'static str> },
}

impl StateFile {
    /// A file of `axes` (name, what it was learned against, state).
    pub fn new(axes: impl IntoIterator<Item = (String, Fingerprint, LearnedState)>) -> StateFile {
        StateFile {
            format: FORMAT.to_string(),
            version: VERSION,
            axes: axes
                .into_iter()
                .map(|(n, learned_against, state)| {
                    (
                        n,
                        AxisEntry {
                            learned_against,
                            state,
                            braking_dropped_from_version: None,
                        },
                    )
                })
                .collect(),
        }
    }

    /// Parse and check format and version first, so a file of a newer build
    /// says so instead of "unknown field".
    pub fn parse(text: &str) -> Result<StateFile, StoreError> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| StoreError::Json(e.to_string()))?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            other => return Err(StoreError::Format(other.unwrap_or("").to_string())),
        }
        match v.get("version").and_then(|n| n.as_u64()) {
            Some(n) if n == u64::from(VERSION) => {}
            Some(n) if n == u64::from(v1::VERSION) => return v1::migrate(v),
            Some(n) if n == u64::from(v2::VERSION) => return v2::migrate(v),
            Some(n) => return Err(StoreError::Version { found: n }),
            None => return Err(StoreError::Content("`version` missing".into())),
        }
        serde_json::from_value(v).map_err(|e| StoreError::Content(e.to_string()))
    }

    /// Pretty JSON, newline-terminated. (Non-finite floats would become
    /// `null`, which [`StateFile::parse`] refuses: the planner never holds any.)
    pub fn render(&self) -> Result<String, StoreError> {
        let mut s =
            serde_json::to_string_pretty(self).map_err(|e| StoreError::Content(e.to_string()))?;
        s.push('\n');
        Ok(s)
    }

    /// For each configured axis (in config order): restore, missing or discard.
    pub fn decide(&self, axes: &[AxisConfig]) -> Vec<AxisRestore> {
        axes.iter()
            .map(|a| match self.axes.get(&a.name) {
                None => AxisRestore::Missing,
                Some(e) => {
                    let changed = e.learned_against.changed_keys(&Fingerprint::of(&a.planner));
                    if changed.is_empty() {
                        AxisRestore::Restore(e.state.clone())
                    } else {
                        AxisRestore::Discard { changed }
                    }
                }
            })
            .collect()
    }

    /// Axis names in the file that the config does not have (dropped at the next write).
    pub fn unknown_axes<'a>(&'a self, axes: &'a [AxisConfig]) -> impl Iterator<Item = &'a str> {
        self.axes
            .keys()
            .filter(|n| !axes.iter().any(|a| &a.name == *n))
            .map(String::as_str)
    }
}

mod old;
mod v1;
mod v2;

#[cfg(test)]
mod tests;
