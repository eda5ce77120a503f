//! `[[destinations]]` and `[[zones]]`: raw tables → [`Destination`] and
//! [`Zone`], every problem reported (a destination inside a zone, a zone
//! outside the limits, ids or names used twice, keys that are no axis, ...).
//! Entries are named `destinations[N]` / `zones[N]`, counted from 1.

use std::collections::BTreeMap;

use super::error::Problems;
use super::raw::{RawNumber, RawValue};
use crate::zones::{Destination, Zone};

/// What validation knows of an axis: its name and, when valid, its limits.
pub(super) struct AxisLimits {
    pub name: String,
    pub limits_m: Option<(f64, f64)>,
}

type RawTable = BTreeMap<String, RawValue>;

/// Check both lists; `None` for an entry with a problem (already pushed).
pub(super) fn validate_sites(
    p: &mut Problems,
    destinations: &[RawTable],
    zones: &[RawTable],
    axes: &[AxisLimits],
) -> (Vec<Destination>, Vec<Zone>) {
    let axis_list = axes
        .iter()
        .map(|a| a.name.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let zones: Vec<Zone> = zones
        .iter()
        .enumerate()
        .filter_map(|(i, t)| zone(p, &format!("zones[{}]", i + 1), t, axes, &axis_list))
        .collect();
    let destinations: Vec<Destination> = destinations
        .iter()
        .enumerate()
        .filter_map(|(i, t)| {
            destination(p, &format!("destinations[{}]", i + 1), t, axes, &axis_list)
        })
        .collect();
    unique(
        p,
        "destinations",
        destinations.iter().map(|d| (Some(d.id), &d.name)),
    );
    unique(p, "zones", zones.iter().map(|z| (z.id, &z.name)));
    for (i, d) in destinations.iter().enumerate() {
        for z in &zones {
            if inside(d, z) {
                p.push(
                    format!("destinations[{}]", i + 1),
                    format!(
                        "{:?} (id {}) is inside zone {} grown by its clearance {} m: the load could never get there",
                        d.name, d.id, z.label(), z.clearance_m
                    ),
                );
            }
        }
    }
    (destinations, zones)
}

/// A destination is inside a zone when, on every axis the zone constrains,
/// it has a coordinate inside the grown range (an axis it leaves open takes
/// whatever position that axis has then: checked when the move is planned).
fn inside(d: &Destination, z: &Zone) -> bool {
    z.ranges_m.iter().enumerate().all(|(i, r)| match r {
        None => true,
        Some(_) => d.coordinates_m.get(i).copied().flatten().is_some_and(|x| {
            z.grown_range(i, 0.0)
                .is_some_and(|(lo, hi)| x > lo && x < hi)
        }),
    }) && z.ranges_m.iter().any(Option::is_some)
}

/// Ids and names used twice, one problem per repeat naming the first.
fn unique<'a>(
    p: &mut Problems,
    list: &str,
    entries: impl Iterator<Item = (Option<u16>, &'a String)>,
) {
    let mut ids: BTreeMap<u16, usize> = BTreeMap::new();
    let mut names: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, (id, name)) in entries.enumerate() {
        let n = i + 1;
        if let Some(id) = id {
            match ids.get(&id) {
                Some(&first) => p.push(
                    format!("{list}[{n}].id"),
                    format!("{id} is {list}[{first}]'s id already"),
                ),
                None => {
                    ids.insert(id, n);
                }
            }
        }
        if let Some(&first) = names.get(name.as_str()) {
            p.push(
                format!("{list}[{n}].name"),
                format!("{name:?} is {list}[{first}]'s name already"),
            );
        } else {
            names.insert(name, n);
        }
    }
}

fn destination(
    p: &mut Problems,
    key: &str,
    t: &RawTable,
    axes: &[AxisLimits],
    axis_list: &str,
) -> Option<Destination> {
    let before = p.0.len();
    let id = id(p, key, t.get("id"), true);
    let name = name(p, key, t.get("name"));
    let mut coordinates_m = vec![None; axes.len()];
    for (i, k, v) in axis_keys(p, key, t, &["id", "name"], axes, axis_list) {
        match number(v) {
            Some(x) if x.is_finite() => {
                if let Some((lo, hi)) = axes[i].limits_m {
                    if !(lo..=hi).contains(&x) {
                        p.push(
                            &k,
                            format!(
                                "{x} m is outside axes.{}.position_limits [{lo}, {hi}]",
                                axes[i].name
                            ),
                        );
                    }
                }
                coordinates_m[i] = Some(x);
            }
            _ => p.push(
                &k,
                format!("must be a finite number (m), got {}", describe(v)),
            ),
        }
    }
    if t.keys().all(|k| matches!(k.as_str(), "id" | "name")) {
        p.push(
            key,
            format!("has no coordinate: give one for at least one axis ({axis_list}), e.g. bridge = 12.5"),
        );
    }
    match (id, name) {
        (Some(Some(id)), Some(name)) if p.0.len() == before => Some(Destination {
            id,
            name,
            coordinates_m,
        }),
        _ => None,
    }
}

fn zone(
    p: &mut Problems,
    key: &str,
    t: &RawTable,
    axes: &[AxisLimits],
    axis_list: &str,
) -> Option<Zone> {
    let before = p.0.len();
    let id = id(p, key, t.get("id"), false);
    let name = name(p, key, t.get("name"));
    let clearance_m = match t.get("clearance_m").map(number) {
        None => Some(0.0),
        Some(Some(c)) if c.is_finite() && c >= 0.0 => Some(c),
        Some(_) => {
            p.push(
                format!("{key}.clearance_m"),
                format!(
                    "must be a finite number >= 0 (m), got {}",
                    t.get("clearance_m").map_or("nothing".into(), describe)
                ),
            );
            None
        }
    };
    let mut ranges_m = vec![None; axes.len()];
    for (i, k, v) in axis_keys(p, key, t, &["id", "name", "clearance_m"], axes, axis_list) {
        let pair = match v {
            RawValue::List(l) => l.iter().map(list_number).collect::<Option<Vec<f64>>>(),
            _ => None,
        };
        let Some(pair) = pair else {
            p.push(&k, format!("must be [min, max] in m, got {}", describe(v)));
            continue;
        };
        let Some(range) = p.limits(&k, &pair, false) else {
            continue;
        };
        if let Some((lo, hi)) = axes[i].limits_m {
            if range.1 <= lo || range.0 >= hi {
                p.push(
                    &k,
                    format!(
                        "[{}, {}] lies outside axes.{}.position_limits [{lo}, {hi}]: the zone could never be met",
                        range.0, range.1, axes[i].name
                    ),
                );
            }
        }
        ranges_m[i] = Some(range);
    }
    if ranges_m.iter().all(Option::is_none) && p.0.len() == before {
        p.push(
            key,
            format!("constrains no axis: give [min, max] for at least one ({axis_list})"),
        );
    }
    match (id, name, clearance_m) {
        (Some(id), Some(name), Some(clearance_m)) if p.0.len() == before => Some(Zone {
            id,
            name,
            ranges_m,
            clearance_m,
        }),
        _ => None,
    }
}

/// The entries of `t` that are not `known`: each an axis (its index, its
/// dotted key, its value), or a problem naming what the key could be.
fn axis_keys<'t>(
    p: &mut Problems,
    key: &str,
    t: &'t RawTable,
    known: &[&str],
    axes: &[AxisLimits],
    axis_list: &str,
) -> Vec<(usize, String, &'t RawValue)> {
    let mut out = Vec::new();
    for (k, v) in t.iter().filter(|(k, _)| !known.contains(&k.as_str())) {
        match axes.iter().position(|a| a.name == *k) {
            Some(i) => out.push((i, format!("{key}.{k}"), v)),
            None => p.push(
                format!("{key}.{k}"),
                format!(
                    "is neither {} nor an axis (axes: {axis_list})",
                    known.join(", ")
                ),
            ),
        }
    }
    out
}

/// `id`: 1..=65535; `Some(None)` when optional and absent, `None` on a problem.
fn id(p: &mut Problems, key: &str, v: Option<&RawValue>, required: bool) -> Option<Option<u16>> {
    let k = format!("{key}.id");
    match v {
        None if !required => Some(None),
        None => {
            p.push(
                k,
                "is missing (a number 1..=65535, what the PLC writes to <axis>.destination)",
            );
            None
        }
        Some(RawValue::Int(n)) => p.int::<u16>(&k, *n, 1..=65535).map(Some),
        Some(other) => {
            p.push(
                k,
                format!("must be an integer 1..=65535, got {}", describe(other)),
            );
            None
        }
    }
}

/// `name`: text of 1–64 characters (shown on the console and in `map`).
fn name(p: &mut Problems, key: &str, v: Option<&RawValue>) -> Option<String> {
    let k = format!("{key}.name");
    match v {
        None => {
            p.push(k, "is missing (e.g. name = \"press 2\")");
            None
        }
        Some(RawValue::Text(s)) => match super::crane_name(s) {
            Ok(n) => Some(n),
            Err(e) => {
                p.push(k, e.to_string());
                None
            }
        },
        Some(other) => {
            p.push(
                k,
                format!("must be a string (in quotes), got {}", describe(other)),
            );
            None
        }
    }
}

/// Quoted numbers in the file's `[[destinations]]` / `[[zones]]` (the layered
/// tree cannot tell them from the loader's own text numbers): a number in
/// quotes is text in TOML, and a user who quoted one may have quoted the
/// wrong thing (as `types` says for every other key).
pub(super) fn file_type_problems(file: &toml::Table) -> Vec<super::error::Problem> {
    let mut out = Vec::new();
    for list in ["destinations", "zones"] {
        let Some(toml::Value::Array(entries)) = file.get(list) else {
            continue;
        };
        for (i, e) in entries.iter().enumerate() {
            let Some(t) = e.as_table() else { continue };
            for (k, v) in t.iter().filter(|(k, _)| k.as_str() != "name") {
                let numeric =
                    |v: &toml::Value| v.as_str().is_some_and(|s| s.trim().parse::<f64>().is_ok());
                let quoted = match v {
                    toml::Value::Array(a) => a.iter().any(numeric),
                    v => numeric(v),
                };
                if quoted {
                    out.push(super::error::Problem::new(
                        format!("{list}[{}].{k}", i + 1),
                        "a number in quotes is text in TOML: write it without the quotes",
                    ));
                }
            }
        }
    }
    out
}

fn number(v: &RawValue) -> Option<f64> {
    match v {
        RawValue::Int(n) => Some(*n as f64),
        RawValue::Float(f) => Some(*f),
        RawValue::Text(s) => s.trim().parse().ok(),
        _ => None,
    }
}

fn list_number(v: &RawNumber) -> Option<f64> {
    match v {
        RawNumber::Number(x) => Some(*x),
        RawNumber::Text(s) => s.trim().parse().ok(),
    }
}

fn describe(v: &RawValue) -> String {
    match v {
        RawValue::Int(n) => format!("{n}"),
        RawValue::Float(f) => format!("{f:?}"),
        RawValue::Text(s) => format!("{s:?}"),
        RawValue::Bool(b) => format!("{b}"),
        RawValue::List(l) => format!("a list of {} values", l.len()),
    }
}

#[cfg(test)]
#[path = "sites_tests.rs"]
mod tests;
