//! What the readers of older versions share: the file shape with another state
//! type, and the step that turns each axis's old state into the current one.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;
use serde::Deserialize;

use super::{AxisEntry, Fingerprint, StateFile, StoreError, FORMAT, VERSION};
use crane_core::planner::learn::LearnedState;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry<S> {
    learned_against: Fingerprint,
    state: S,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, bound = "S: DeserializeOwned")]
struct File<S> {
    #[allow(dead_code)]
    format: String,
    #[allow(dead_code)]
    version: u32,
    axes: BTreeMap<String, Entry<S>>,
}

/// Read a file of an older version whose state is `S` (format and version already
/// checked) and convert each axis's state: `convert` gives the current state and,
/// when the braking model could not be carried over, the version it was dropped from.
pub fn migrate<S: DeserializeOwned>(
    v: serde_json::Value,
    convert: impl Fn(S) -> (LearnedState, Option<u32>),
) -> Result<StateFile, StoreError> {
    let old: File<S> = serde_json::from_value(v).map_err(|e| StoreError::Content(e.to_string()))?;
    let axes = old
        .axes
        .into_iter()
        .map(|(name, e)| {
            let (state, braking_dropped_from_version) = convert(e.state);
            let entry = AxisEntry {
                learned_against: e.learned_against,
                state,
                braking_dropped_from_version,
            };
            (name, entry)
        })
        .collect();
    Ok(StateFile {
        format: FORMAT.to_string(),
        version: VERSION,
        axes,
    })
}
