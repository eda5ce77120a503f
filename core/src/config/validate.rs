//! Raw → validated. Every rule pushes a `key: problem` and goes on, so one
//! run shows everything that is wrong.

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::time::Duration;

use super::error::{ConfigError, Problems};
use super::raw::{RawAxis, RawConfig};
use super::*;
use crate::contract::layout;
use crate::planner::{
    BrakingTable, MotionProfile, PlannerParams, PlannerParamsError, PlannerSettings,
    DEAD_TIME_MAX_S,
};

/// Axis names become register names (`<axis>.position`): short and plain.
pub const AXIS_NAME_MAX_LEN: usize = 16;
/// Names taken by the non-axis register groups.
const RESERVED_AXIS_NAMES: &[&str] = &["plc", "hoist", "controller"];

fn parse_net(s: &str) -> Result<ipnet::IpNet, String> {
    let net = match s.parse::<ipnet::IpNet>() {
        Ok(n) => n,
        Err(_) => match s.parse::<IpAddr>() {
            Ok(a) => ipnet::IpNet::from(a),
            Err(_) => return Err(format!("{s:?} is not an IP address or CIDR")),
        },
    };
    if net.trunc() != net {
        return Err(format!(
            "{s:?} has host bits set (did you mean {}?)",
            net.trunc()
        ));
    }
    Ok(net)
}

fn nets(p: &mut Problems, key: &str, list: &[String]) -> Vec<ipnet::IpNet> {
    let mut out = Vec::new();
    for s in list {
        match parse_net(s.trim()) {
            Ok(n) => out.push(n),
            Err(m) => p.push(key, m),
        }
    }
    out
}

/// Check a raw configuration and build the validated [`Config`].
pub fn validate(raw: RawConfig) -> Result<Config, ConfigError> {
    let mut p = Problems(Vec::new());

    // [server]
    let s = &raw.server;
    // Some(None): plain Modbus off ("", TLS only); None: a problem.
    let listen = match s.listen.trim() {
        "" => Some(None),
        text => match text.parse::<SocketAddr>() {
            Ok(a) => Some(Some(a)),
            Err(_) => {
                p.push(
                    "server.listen",
                    format!(
                        "must be IP:port (e.g. 0.0.0.0:502), or \"\" to turn plain Modbus off (with [server.tls]), got {:?}",
                        s.listen
                    ),
                );
                None
            }
        },
    };
    // [http]
    let http_listen = match raw.http.listen.trim() {
        "" => None,
        text => match text.parse::<SocketAddr>() {
            Ok(a) if listen == Some(Some(a)) => {
                p.push("http.listen", format!("{a} is server.listen already"));
                None
            }
            Ok(a) => Some(a),
            Err(_) => {
                p.push(
                    "http.listen",
                    format!(
                        "must be IP:port (e.g. 127.0.0.1:9020), or \"\" to disable the console, got {:?}",
                        raw.http.listen
                    ),
                );
                None
            }
        },
    };
    let crane = match raw.http.crane.as_deref().map(crane_name) {
        None => None,
        Some(Ok(name)) => Some(name),
        Some(Err(e)) => {
            p.push("http.crane", e.to_string());
            None
        }
    };
    if s.clients.is_empty() {
        p.push("server.clients", "must not be empty (nobody could connect)");
    }
    let clients = nets(&mut p, "server.clients", &s.clients);
    let writers = match &s.writers {
        None => clients.clone(),
        Some(w) => {
            let writers = nets(&mut p, "server.writers", w);
            for wn in &writers {
                if !clients.iter().any(|c| c.contains(wn)) {
                    p.push(
                        "server.writers",
                        format!("{wn} is not inside server.clients, so it could never connect"),
                    );
                }
            }
            writers
        }
    };
    let max_connections = p.int("server.max_connections", s.max_connections, 1..=1024);
    let reserved_for_writers = match (s.reserved_for_writers, max_connections) {
        (None, m) => Some(m.map_or(1, |m: usize| m.saturating_sub(1).min(1))),
        (Some(r), Some(m)) if r >= m as i64 => {
            p.push(
                "server.reserved_for_writers",
                format!(
                    "must be below server.max_connections ({m}) so readers can connect \
                     (to keep readers out, narrow server.clients), got {r}"
                ),
            );
            None
        }
        (Some(r), _) => p.int::<usize>("server.reserved_for_writers", r, 0..=1023),
    };
    let idle_s: Option<u64> = p.int("server.idle_timeout_s", s.idle_timeout_s, 1..=86_400);
    let tls = super::tls::validate_tls(&mut p, &s.tls, listen.flatten(), http_listen);
    if listen == Some(None) && tls == Some(None) {
        p.push(
            "server.listen",
            "is \"\" (plain Modbus off) and [server.tls] has no listen: nothing would serve the PLC",
        );
    }
    let mut unit_ids = Vec::new();
    if s.unit_ids.is_empty() {
        p.push("server.unit_ids", "must not be empty");
    }
    for &id in &s.unit_ids {
        if let Some(u) = p.int::<u8>("server.unit_ids", id, 0..=255) {
            if unit_ids.contains(&u) {
                p.push("server.unit_ids", format!("{u} is listed twice"));
            } else {
                unit_ids.push(u);
            }
        }
    }

    // [control]
    let c = &raw.control;
    let cycle_ms: Option<u64> = p.int("control.cycle_ms", c.cycle_ms, 1..=1000);
    let hb_ms = p.timeout_ms(
        "control.heartbeat_timeout_ms",
        c.heartbeat_timeout_ms,
        1..=600_000,
        cycle_ms,
    );
    let shutdown_ms: Option<u64> = p.int(
        "control.shutdown_timeout_ms",
        c.shutdown_timeout_ms,
        1..=3_600_000,
    );
    let realtime_priority: Option<u8> =
        p.int("control.realtime_priority", c.realtime_priority, 0..=99);
    let cpu: Option<Option<usize>> = match c.cpu {
        None => Some(None),
        Some(n) => p.int::<usize>("control.cpu", n, 0..=1023).map(Some),
    };

    // [hoist]
    let rope = p.limits(
        "hoist.rope_length_limits",
        &raw.hoist.rope_length_limits,
        true,
    );

    // [log]
    if raw.log.level.trim().is_empty() {
        p.push("log.level", "must not be empty (e.g. \"info\")");
    }

    // [learning]
    let learning = validate_learning(&mut p, &raw.learning);

    // [axes]
    if raw.axes.is_empty() {
        p.push(
            "axes",
            "at least one axis is required (e.g. [axes.trolley])",
        );
    }
    let mut axes = Vec::new();
    for (name, a) in &raw.axes {
        if let Some(axis) = validate_axis(&mut p, name, a, cycle_ms, rope.map(|r| r.0)) {
            axes.push(axis);
        }
    }

    // [[destinations]], [[zones]]
    let axis_limits: Vec<super::sites::AxisLimits> = raw
        .axes
        .iter()
        .map(|(name, a)| super::sites::AxisLimits {
            name: name.clone(),
            limits_m: match a.position_limits.as_slice() {
                &[lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => Some((lo, hi)),
                _ => None,
            },
        })
        .collect();
    let (destinations, zones) =
        super::sites::validate_sites(&mut p, &raw.destinations, &raw.zones, &axis_limits);

    // [registers]
    let r = &raw.registers;
    let word_order = match r.word_order.as_str() {
        "high_first" => Some(WordOrder::HighFirst),
        "low_first" => Some(WordOrder::LowFirst),
        other => {
            p.push(
                "registers.word_order",
                format!("must be \"high_first\" or \"low_first\", got {other:?}"),
            );
            None
        }
    };
    let base_address = p.int::<u16>("registers.base_address", r.base_address, 0..=65535);
    let mut addresses = BTreeMap::new();
    for (field, &addr) in &r.addresses {
        let key = format!("registers.addresses.\"{field}\"");
        if let Some(a) = p.int::<u16>(&key, addr, 0..=65535) {
            addresses.insert(field.clone(), a);
        }
    }
    if let Some(base) = base_address {
        // Axis names that failed validation are left out of the layout check;
        // their own problem is already reported.
        let names: Vec<String> = raw
            .axes
            .keys()
            .filter(|n| axis_name_ok(n))
            .cloned()
            .collect();
        if let Err(errs) = layout(&names, base, &addresses) {
            for (k, m) in errs {
                p.push(k, m);
            }
        }
    }

    match (
        listen,
        max_connections,
        idle_s,
        cycle_ms,
        hb_ms,
        shutdown_ms,
        rope,
        word_order,
        base_address,
        (reserved_for_writers, realtime_priority, cpu, tls),
    ) {
        (
            Some(listen),
            Some(max_connections),
            Some(idle),
            Some(cy),
            Some(hb),
            Some(sd),
            Some((rmin, rmax)),
            Some(word_order),
            Some(base_address),
            (Some(reserved_for_writers), Some(realtime_priority), Some(cpu), Some(tls)),
        ) if p.0.is_empty() => Ok(Config {
            server: ServerConfig {
                listen,
                clients,
                writers,
                max_connections,
                idle_timeout: Duration::from_secs(idle),
                unit_ids,
                reserved_for_writers,
                tls,
            },
            control: ControlConfig {
                cycle: Duration::from_millis(cy),
                heartbeat_timeout: Duration::from_millis(hb),
                shutdown_timeout: Duration::from_millis(sd),
                realtime_priority: (realtime_priority > 0).then_some(realtime_priority),
                cpu,
            },
            hoist: HoistConfig {
                rope_length_min_m: rmin,
                rope_length_max_m: rmax,
            },
            registers: RegistersConfig {
                word_order,
                base_address,
                addresses,
            },
            log: LogConfig {
                level: raw.log.level.trim().to_string(),
            },
            http: HttpConfig {
                listen: http_listen,
                crane,
            },
            learning,
            axes,
            destinations,
            zones,
        }),
        _ => Err(ConfigError { problems: p.0 }),
    }
}

fn validate_learning(p: &mut Problems, l: &super::raw::RawLearning) -> LearningConfig {
    let (state_dir, state_dir_source) = match l.state_dir.as_deref() {
        // Explicitly empty: in memory only (e.g. to opt out under systemd).
        None | Some("") => (None, StateDirSource::None),
        Some(d) => {
            if d.trim() != d || d.contains('\0') {
                p.push(
                    "learning.state_dir",
                    format!(
                        "must be a directory path without surrounding blanks or NUL, got {d:?}"
                    ),
                );
            }
            let source = if l.state_dir_from_env {
                StateDirSource::StateDirectoryEnv
            } else {
                StateDirSource::Config
            };
            (Some(std::path::PathBuf::from(d)), source)
        }
    };
    LearningConfig {
        enabled: l.enabled,
        state_dir,
        state_dir_source,
    }
}

fn axis_name_ok(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| matches!(c, 'a'..='z' | '0'..='9' | '_'))
        && name.len() <= AXIS_NAME_MAX_LEN
        && !RESERVED_AXIS_NAMES.contains(&name)
}

fn validate_axis(
    p: &mut Problems,
    name: &str,
    a: &RawAxis,
    cycle_ms: Option<u64>,
    shortest_rope_m: Option<f64>,
) -> Option<AxisConfig> {
    let k = |field: &str| format!("axes.{name}.{field}");
    let before = p.0.len();
    if !axis_name_ok(name) {
        p.push(
            format!("axes.{name}"),
            format!(
                "axis name must match [a-z][a-z0-9_]*, be at most {AXIS_NAME_MAX_LEN} characters and not be one of {RESERVED_AXIS_NAMES:?}"
            ),
        );
    }
    let table = braking_table(p, &k("braking_table"), &a.braking_table, a.v_min);
    let limits = p.limits(&k("position_limits"), &a.position_limits, false);
    if !(a.position_noise_m.is_finite() && a.position_noise_m >= 0.0) {
        p.push(
            k("position_noise_m"),
            format!("must be finite and >= 0, got {:?}", a.position_noise_m),
        );
    }
    let frozen = p.timeout_ms(
        &k("position_frozen_timeout_ms"),
        a.position_frozen_timeout_ms,
        1..=600_000,
        cycle_ms,
    );
    let profile = match a.profile.as_deref().map(str::trim) {
        None | Some("paper") => Some(MotionProfile::Paper),
        Some("direct") => Some(MotionProfile::Direct),
        Some(other) => {
            p.push(
                k("profile"),
                format!("must be \"paper\" or \"direct\", got {other:?}"),
            );
            None
        }
    };
    let settings = PlannerSettings {
        v_max_mps: a.v_max,
        v_min_mps: a.v_min,
        dead_time_s: a.dead_time_s,
        braking_table_rope_length_m: a.braking_table_rope_length,
        profile: profile.unwrap_or_default(),
        a_max_mps2: a.a_max,
    };
    for e in settings.problems() {
        // With the profile refused above, whether a_max fits it is unknown.
        if profile.is_some() || e != PlannerParamsError::AMaxWithoutDirect {
            let (field, msg) = planner_problem(e);
            p.push(k(field), msg);
        }
    }
    if let Some(d) = a.fault_decel_mps2 {
        super::fault_decel::validate(p, &k("fault_decel_mps2"), d, &settings, shortest_rope_m);
    }
    let sway = super::sway_sensor::validate(p, &k, a, cycle_ms);
    match (table, limits, frozen, profile, sway) {
        (Some(table), Some((lo, hi)), Some(f), Some(_), Some(sway)) if p.0.len() == before => {
            match PlannerParams::new(settings, table) {
                Ok(planner) => Some(AxisConfig {
                    name: name.to_string(),
                    planner,
                    position_min_m: lo,
                    position_max_m: hi,
                    position_noise_m: a.position_noise_m,
                    position_frozen_timeout: Duration::from_millis(f),
                    fault_decel_mps2: a.fault_decel_mps2,
                    sway,
                }),
                // Not reached: every rule `new` checks was reported above.
                Err(e) => {
                    let (field, msg) = planner_problem(e);
                    p.push(k(field), msg);
                    None
                }
            }
        }
        _ => None,
    }
}

/// The braking table's rows, checked as a commissioning engineer measures
/// them (rows counted from 1): each `[v_b, d_b]` finite and > 0, at least two
/// rows (the planner interpolates between rows, and one point cannot say how
/// the distance grows with the speed), v_b strictly increasing, d_b never
/// falling as v_b rises (a faster brake never stops shorter: a falling row is
/// a measuring or typing error), and the rows covering `v_min`: every move
/// that reaches the creep speed brakes from v_min (both profiles), so its
/// distance must be measured, not extrapolated. Moves too short to reach
/// v_min brake from below it, extrapolated from the first two rows (≥ 0).
fn braking_table(
    p: &mut Problems,
    key: &str,
    rows: &[Vec<f64>],
    v_min: f64,
) -> Option<BrakingTable> {
    let before = p.0.len();
    let mut points: Vec<(f64, f64)> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let n = i + 1;
        let &[v, d] = row.as_slice() else {
            p.push(
                key,
                format!("row {n} must be [v_b, d_b], got {} values", row.len()),
            );
            continue;
        };
        if !(v.is_finite() && d.is_finite() && v > 0.0 && d > 0.0) {
            p.push(
                key,
                format!("row {n}: v_b and d_b must be finite and > 0, got [{v:?}, {d:?}]"),
            );
            continue;
        }
        if let Some(&(pv, pd)) = points.last() {
            if v <= pv {
                p.push(
                    key,
                    format!(
                        "row {n}: v_b {v:?} m/s must be above row {}'s {pv:?} m/s (rows in increasing v_b, each speed once)",
                        n - 1
                    ),
                );
            } else if d < pd {
                p.push(
                    key,
                    format!(
                        "row {n}: d_b {d:?} m at {v:?} m/s is below row {}'s {pd:?} m at {pv:?} m/s: the braking distance cannot shrink as the speed rises (re-measure that row, or check it is [v_b, d_b])",
                        n - 1
                    ),
                );
            }
        }
        points.push((v, d));
    }
    if rows.len() < 2 {
        p.push(
            key,
            format!(
                "has {} row{}, at least 2 are needed: measure d_b at v_min and at speeds around it (e.g. [[0.08, 0.017], [0.10, 0.020], [0.12, 0.024]] for v_min = 0.1)",
                rows.len(),
                if rows.len() == 1 { "" } else { "s" }
            ),
        );
    }
    if let (Some(&(lo, _)), Some(&(hi, _))) = (points.first(), points.last()) {
        if v_min.is_finite() && !(lo..=hi).contains(&v_min) && p.0.len() == before {
            p.push(
                key,
                format!(
                    "covers v_b {lo:?} to {hi:?} m/s but not v_min = {v_min:?} m/s, the speed the planner brakes from: add rows at and around v_min (or set v_min inside the table)"
                ),
            );
        }
    }
    if p.0.len() > before {
        return None;
    }
    match BrakingTable::new(points) {
        Ok(t) => Some(t),
        // Not reached: every rule `new` checks was checked above.
        Err(e) => {
            p.push(key, e.to_string());
            None
        }
    }
}

/// A broken planner rule as this file's key (under `axes.<name>.`) and message.
fn planner_problem(e: PlannerParamsError) -> (&'static str, String) {
    use PlannerParamsError as E;
    let positive = |v: f64| format!("must be finite and > 0, got {v:?}");
    match e {
        E::VMax(v) => ("v_max", positive(v)),
        E::VMin(v) => ("v_min", positive(v)),
        E::VMinNotBelowVMax {
            v_min_mps,
            v_max_mps,
        } => (
            "v_min",
            format!("must be below v_max ({v_max_mps:?}), got {v_min_mps:?}"),
        ),
        E::DeadTime(v) => (
            "dead_time_s",
            format!("must be in [0, {DEAD_TIME_MAX_S}] s, got {v:?}"),
        ),
        E::BrakingTableRopeLength(v) => ("braking_table_rope_length", positive(v)),
        E::AMax(v) => ("a_max", positive(v)),
        E::AMaxWithoutDirect => (
            "a_max",
            "is used by profile = \"direct\" only (the paper's ramps are v_max/T); remove it or set the profile".to_string(),
        ),
    }
}
