//! `[axes.<name>]` sway sensor keys: `sway_sensor`, `sway_sensor_latency_s`,
//! `sway_sensor_timeout_ms`, `max_start_sway_deg` (docs/PLC.md, "Sway sensor").

use super::error::Problems;
use super::raw::RawAxis;
use crate::planner::estimate::SensorParams;

/// The longest sensor latency accepted, s: the observer keeps this much history.
pub const SWAY_SENSOR_LATENCY_MAX_S: f64 = 0.5;
/// The largest `max_start_sway_deg` accepted (the observer's plausible range).
pub const MAX_START_SWAY_MAX_DEG: f64 = 15.0;

/// An axis's sway sensor and start refusal, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwayConfig {
    /// `None`: no sensor (`sway_sensor = false`), the model alone.
    pub sensor: Option<SensorParams>,
    /// A move is refused (8) above this sway amplitude, rad.
    pub max_start_sway_rad: f64,
}

/// Check the keys of axis `k(..)`; `cycle_ms` the control cycle when valid.
pub(super) fn validate(
    p: &mut Problems,
    k: &dyn Fn(&str) -> String,
    a: &RawAxis,
    cycle_ms: Option<u64>,
) -> Option<SwayConfig> {
    let before = p.0.len();
    let lat = a.sway_sensor_latency_s;
    if !(lat.is_finite() && (0.0..=SWAY_SENSOR_LATENCY_MAX_S).contains(&lat)) {
        p.push(
            k("sway_sensor_latency_s"),
            format!("must be finite and in [0, {SWAY_SENSOR_LATENCY_MAX_S}] s, got {lat:?}"),
        );
    }
    let timeout = p.timeout_ms(
        &k("sway_sensor_timeout_ms"),
        a.sway_sensor_timeout_ms,
        1..=10_000,
        cycle_ms,
    );
    let m = a.max_start_sway_deg;
    if !(m.is_finite() && m > 0.0 && m <= MAX_START_SWAY_MAX_DEG) {
        p.push(
            k("max_start_sway_deg"),
            format!("must be finite, > 0 and <= {MAX_START_SWAY_MAX_DEG}°, got {m:?}"),
        );
    }
    if p.0.len() != before {
        return None;
    }
    Some(SwayConfig {
        sensor: a.sway_sensor.then(|| SensorParams {
            latency_s: lat,
            timeout_s: timeout.unwrap_or(200) as f64 / 1000.0,
        }),
        max_start_sway_rad: m.to_radians(),
    })
}
