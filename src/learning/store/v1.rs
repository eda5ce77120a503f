//! Reading a version-1 file (written before the braking model's ramp term).
//!
//! Version 1 holds the same file shape with a braking fit of a coast `τ_b·v + s_b`
//! and its sums over `(v, c)`; the new model's sums over `(v, v·a, 1)` cannot be
//! rebuilt from them (the ramps were not kept). The migration keeps what is the
//! same quantity in both (delay, speed ratio, moves) and drops the braking fit, which
//! the next moves learn again from the configured table. A version-1 braking entry
//! must still be well-formed JSON of that old shape: anything else is a content
//! error, as for a current file.

use serde::Deserialize;

use super::{old, StateFile, StoreError};
use crane_core::planner::learn::LearnedState;

/// The version this module reads.
pub const VERSION: u32 = 1;

/// Version 1's braking fit (checked for shape, then dropped).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct BrakingFitV1 {
    delay_s: f64,
    slide_m: f64,
    prior_delay_s: f64,
    table_coast: (f64, f64),
    sums: [f64; 5],
    measurements: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StateV1 {
    delay_s: Option<f64>,
    speed_ratio: Option<f64>,
    braking: Option<BrakingFitV1>,
    moves: u16,
}

/// A version-1 file (format and version already checked) as the current version.
pub fn migrate(v: serde_json::Value) -> Result<StateFile, StoreError> {
    old::migrate(v, |s: StateV1| {
        let state = LearnedState {
            delay_s: s.delay_s,
            speed_ratio: s.speed_ratio,
            braking: None,
            moves: s.moves,
        };
        (state, s.braking.is_some().then_some(VERSION))
    })
}
