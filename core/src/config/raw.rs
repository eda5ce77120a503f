//! Raw configuration as written in TOML / the environment: every key, no
//! meaning checked yet. `deny_unknown_fields` everywhere so a typo is an error
//! naming the key instead of a silently ignored setting.
//!
//! Integers are read as `i64` and checked in `validate`, so an out-of-range
//! value gets the same "key: problem" message as every other problem instead
//! of a bare serde overflow error.

use std::collections::BTreeMap;

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    pub server: RawServer,
    pub control: RawControl,
    pub hoist: RawHoist,
    pub registers: RawRegisters,
    pub log: RawLog,
    #[serde(default)]
    pub http: RawHttp,
    pub learning: RawLearning,
    /// Ordered by name (BTreeMap): the register layout and every per-axis list
    /// follow this order.
    #[serde(default)]
    pub axes: BTreeMap<String, RawAxis>,
    /// `[[destinations]]`: each a table of `id`, `name` and one coordinate per
    /// axis it defines (keyed by the axis name, so not a fixed struct).
    #[serde(default)]
    pub destinations: Vec<BTreeMap<String, RawValue>>,
    /// `[[zones]]`: each `name`, optional `id`, `clearance_m` and a
    /// `[min, max]` per axis it constrains.
    #[serde(default)]
    pub zones: Vec<BTreeMap<String, RawValue>>,
}

/// A value of a `[[destinations]]` / `[[zones]]` table, whose keys include
/// the axis names: kept as written and checked in validation, where every
/// key is either known or a problem. Numbers may arrive as text (the loader
/// turns fractional floats into their exact text, see `collect`).
#[derive(Debug, Clone, PartialEq)]
pub enum RawValue {
    Int(i64),
    Float(f64),
    Text(String),
    Bool(bool),
    /// A list of numbers (`[min, max]`); numbers as text as above.
    List(Vec<RawNumber>),
}

/// A number in a [`RawValue::List`], as written (or as its text).
#[derive(Debug, Clone, PartialEq)]
pub enum RawNumber {
    Number(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for RawValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number, a string, true/false or a list of numbers")
            }
            fn visit_bool<E>(self, v: bool) -> Result<RawValue, E> {
                Ok(RawValue::Bool(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawValue, E> {
                Ok(RawValue::Int(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<RawValue, E> {
                i64::try_from(v)
                    .map(RawValue::Int)
                    .map_err(|_| E::custom(format!("{v} is too large")))
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawValue, E> {
                Ok(RawValue::Float(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<RawValue, E> {
                Ok(RawValue::Text(v.to_string()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<RawValue, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element()? {
                    out.push(x);
                }
                Ok(RawValue::List(out))
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for RawNumber {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = RawNumber;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number")
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawNumber, E> {
                Ok(RawNumber::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawNumber, E> {
                Ok(RawNumber::Number(v as f64))
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawNumber, E> {
                Ok(RawNumber::Number(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<RawNumber, E> {
                Ok(RawNumber::Text(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawServer {
    pub listen: String,
    #[serde(default = "default_clients", deserialize_with = "one_or_many")]
    pub clients: Vec<String>,
    #[serde(default, deserialize_with = "opt_one_or_many")]
    pub writers: Option<Vec<String>>,
    #[serde(default = "default_max_connections")]
    pub max_connections: i64,
    #[serde(default = "default_idle_timeout_s")]
    pub idle_timeout_s: i64,
    #[serde(default = "default_unit_ids", deserialize_with = "one_or_many")]
    pub unit_ids: Vec<i64>,
    /// Slots readers may not take; absent = 1 (0 when max_connections = 1).
    #[serde(default)]
    pub reserved_for_writers: Option<i64>,
    /// Modbus/TCP Security (`[server.tls]`); absent = off.
    #[serde(default)]
    pub tls: RawTls,
}

/// `[server.tls]`: Modbus/TCP Security (TLS, client certificates, roles).
/// Every key has a default so an absent table is "off" (`listen = ""`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTls {
    #[serde(default)]
    pub listen: String,
    #[serde(default)]
    pub cert: String,
    #[serde(default)]
    pub key: String,
    #[serde(default)]
    pub client_ca: String,
    #[serde(default = "default_writer_roles", deserialize_with = "one_or_many")]
    pub writer_roles: Vec<String>,
    #[serde(default = "default_reader_roles", deserialize_with = "one_or_many")]
    pub reader_roles: Vec<String>,
    #[serde(default = "default_true")]
    pub require_role: bool,
    #[serde(default = "default_handshake_timeout_ms")]
    pub handshake_timeout_ms: i64,
}

impl Default for RawTls {
    fn default() -> Self {
        Self {
            listen: String::new(),
            cert: String::new(),
            key: String::new(),
            client_ca: String::new(),
            writer_roles: default_writer_roles(),
            reader_roles: default_reader_roles(),
            require_role: true,
            handshake_timeout_ms: default_handshake_timeout_ms(),
        }
    }
}

fn default_writer_roles() -> Vec<String> {
    vec!["plc".into()]
}
fn default_reader_roles() -> Vec<String> {
    vec!["monitor".into()]
}
fn default_handshake_timeout_ms() -> i64 {
    2000
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawControl {
    #[serde(default = "default_cycle_ms")]
    pub cycle_ms: i64,
    #[serde(default = "default_heartbeat_timeout_ms")]
    pub heartbeat_timeout_ms: i64,
    #[serde(default = "default_shutdown_timeout_ms")]
    pub shutdown_timeout_ms: i64,
    /// SCHED_FIFO priority of the control thread, 1..=99; 0 = off (default).
    #[serde(default)]
    pub realtime_priority: i64,
    /// CPU (core id) to pin the control thread to; absent = not pinned.
    #[serde(default)]
    pub cpu: Option<i64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHoist {
    /// [min, max] accepted rope length, m.
    pub rope_length_limits: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRegisters {
    #[serde(default = "default_word_order")]
    pub word_order: String,
    #[serde(default)]
    pub base_address: i64,
    /// Explicit addresses by field name.
    #[serde(default)]
    pub addresses: BTreeMap<String, i64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLog {
    #[serde(default = "default_log_level")]
    pub level: String,
}

/// `[http]`: the read-only commissioning console.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHttp {
    /// `IP:port`, or `""` to disable the console.
    #[serde(default = "default_http_listen")]
    pub listen: String,
    /// The crane's name on the console page and as the `crane` label of every
    /// metric; absent = none.
    #[serde(default)]
    pub crane: Option<String>,
}

impl Default for RawHttp {
    fn default() -> Self {
        Self {
            listen: default_http_listen(),
            crane: None,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLearning {
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Where the learned state file lives; `""` = in memory only.
    #[serde(default)]
    pub state_dir: Option<String>,
    /// Not a key: `state_dir` came from `$STATE_DIRECTORY` (set by the loader).
    #[serde(skip)]
    pub state_dir_from_env: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAxis {
    pub v_max: f64,
    pub v_min: f64,
    pub dead_time_s: f64,
    /// [[v_b m/s, d_b m], ...]
    pub braking_table: Vec<Vec<f64>>,
    pub braking_table_rope_length: f64,
    /// [min, max], m.
    #[serde(deserialize_with = "one_or_many")]
    pub position_limits: Vec<f64>,
    #[serde(default = "default_position_noise_m")]
    pub position_noise_m: f64,
    #[serde(default = "default_position_frozen_timeout_ms")]
    pub position_frozen_timeout_ms: i64,
    /// "paper" (default) or "direct".
    #[serde(default)]
    pub profile: Option<String>,
    /// The drive's acceleration limit, m/s² (direct profile only).
    #[serde(default)]
    pub a_max: Option<f64>,
    /// Deceleration of the ramp to 0 after a fault, m/s² (default: the planner's
    /// own ramp at the rope length of the moment).
    #[serde(default)]
    pub fault_decel_mps2: Option<f64>,
    /// The PLC writes a sway sensor's samples (`<axis>.sway_sensor`, `_seq`).
    #[serde(default)]
    pub sway_sensor: bool,
    /// Age of a sensor sample when the PLC writes it, s.
    #[serde(default = "default_sway_sensor_latency_s")]
    pub sway_sensor_latency_s: f64,
    /// The sample counter unchanged this long: the sensor is lost, ms.
    #[serde(default = "default_sway_sensor_timeout_ms")]
    pub sway_sensor_timeout_ms: i64,
    /// A move is refused (8) above this sway, degrees.
    #[serde(default = "default_max_start_sway_deg")]
    pub max_start_sway_deg: f64,
}

fn default_sway_sensor_latency_s() -> f64 {
    0.06
}
fn default_sway_sensor_timeout_ms() -> i64 {
    200
}
fn default_max_start_sway_deg() -> f64 {
    5.0
}

fn default_true() -> bool {
    true
}
fn default_clients() -> Vec<String> {
    vec!["0.0.0.0/0".into(), "::/0".into()]
}
fn default_max_connections() -> i64 {
    8
}
fn default_idle_timeout_s() -> i64 {
    60
}
fn default_unit_ids() -> Vec<i64> {
    vec![0, 1, 255]
}
fn default_cycle_ms() -> i64 {
    10
}
fn default_heartbeat_timeout_ms() -> i64 {
    500
}
fn default_shutdown_timeout_ms() -> i64 {
    30_000
}
fn default_word_order() -> String {
    "high_first".into()
}
fn default_http_listen() -> String {
    "127.0.0.1:9020".into()
}
fn default_log_level() -> String {
    "info".into()
}
fn default_position_noise_m() -> f64 {
    0.005
}
fn default_position_frozen_timeout_ms() -> i64 {
    1000
}

/// A list, or a single value standing for a one-element list. Needed because
/// the environment source parses `CRANE_PLANNER__SERVER__UNIT_IDS=255` as a
/// number before it considers splitting it into a list. List elements go
/// through the source's own deserializer, which parses numeric strings
/// (`"0,1,255"` from the environment arrives as three strings).
fn one_or_many<'de, D, T>(d: D) -> Result<Vec<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    use serde::de::{value, IntoDeserializer, SeqAccess, Visitor};
    use std::marker::PhantomData;

    struct V<T>(PhantomData<T>);
    impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
        type Value = Vec<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a list or a single value")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let mut out = Vec::new();
            while let Some(x) = seq.next_element()? {
                out.push(x);
            }
            Ok(out)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Vec<T>, E> {
            T::deserialize(IntoDeserializer::<E>::into_deserializer(v)).map(|x| vec![x])
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Vec<T>, E> {
            T::deserialize(IntoDeserializer::<E>::into_deserializer(v)).map(|x| vec![x])
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Vec<T>, E> {
            T::deserialize(IntoDeserializer::<E>::into_deserializer(v)).map(|x| vec![x])
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Vec<T>, E> {
            T::deserialize(value::StrDeserializer::<E>::new(v)).map(|x| vec![x])
        }
    }
    d.deserialize_any(V(PhantomData))
}

fn opt_one_or_many<'de, D, T>(d: D) -> Result<Option<Vec<T>>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    one_or_many(d).map(Some)
}
