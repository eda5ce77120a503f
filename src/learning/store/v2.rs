//! Reading a version-2 file (the braking fit persisted as its least-squares sums).
//!
//! Version 2 holds the same file shape with the braking fit's own serde form: the
//! fitted coefficients, the prior, the table's coast and the normal equations' sums
//! `Σw·φφᵀ`, `Σw·φ·c`. Version 3 keeps the same facts as a belief (the measured
//! coefficients and their information matrix, `planner::learn::facts`), from which
//! the sums follow again: the migration keeps delay, speed ratio, moves and the
//! braking fit. A braking entry whose sums give no belief (not positive
//! semi-definite) is dropped and marked, as a version-1 fit is.

use serde::Deserialize;

use super::{old, StateFile, StoreError};
use crane_core::planner::learn::{LearnedBraking, LearnedState};
use crane_core::planner::BrakingFit;

/// The version this module reads.
pub const VERSION: u32 = 2;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StateV2 {
    delay_s: Option<f64>,
    speed_ratio: Option<f64>,
    braking: Option<BrakingFit>,
    moves: u16,
}

/// A version-2 file (format and version already checked) as the current version.
pub fn migrate(v: serde_json::Value) -> Result<StateFile, StoreError> {
    old::migrate(v, |s: StateV2| {
        let braking = s.braking.as_ref().and_then(LearnedBraking::of);
        let dropped = (s.braking.is_some() && braking.is_none()).then_some(VERSION);
        let state = LearnedState {
            delay_s: s.delay_s,
            speed_ratio: s.speed_ratio,
            braking,
            moves: s.moves,
        };
        (state, dropped)
    })
}
