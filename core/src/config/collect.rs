//! Every deserialisation problem in one run, not just the first.
//!
//! serde stops at the first error it meets, and a struct that failed to
//! deserialise cannot be validated, so a user who left out five keys would
//! learn of them one run at a time, and of a rule among the keys present
//! (`v_min` above `v_max`) only at the end. Here the layered tree is
//! deserialised into the raw type again and again; after each error one
//! problem is recorded and the tree repaired:
//! - an unknown key is removed;
//! - a missing key, or a value of the wrong type, gets a *stand-in*: the
//!   embedded default's value for the same key (for a table of named tables
//!   such as `[axes.<name>]`, the same key of the default's first entry).
//!
//! When the raw type finally deserialises, validation runs on it, so the rules
//! among the keys that are present are checked in the same run; a validation
//! problem that concerns a stand-in is dropped ([`about_stand_in`]): it would
//! talk about a value the user did not write, and the key already has its
//! problem. A configuration with any problem is refused, stand-ins or not.
//!
//! Nothing here names a key: whatever a raw type gains is covered.

use config::{Value, ValueKind};
use serde::de::DeserializeOwned;

use super::error::Problem;

/// What [`deserialize_all`] found.
pub(super) struct Collected<T> {
    /// The raw configuration, possibly with stand-ins; `None` if the tree
    /// could not be repaired (a missing key the default does not have either).
    pub raw: Option<T>,
    pub problems: Vec<Problem>,
    /// Dotted keys that hold a stand-in, not what the user wrote.
    pub stand_ins: Vec<String>,
}

/// Bound on repairs: each removes or replaces one key, so a real file never
/// comes near it; it only guarantees the loop ends.
const MAX_REPAIRS: usize = 1000;

enum Repair {
    /// Take the key out of the tree.
    Remove(String),
    /// Replace or insert the default's value (or remove the key if the
    /// default has none).
    StandIn(String),
    Stop,
}

/// Deserialise `tree` into `T`, collecting every problem (see the module docs).
pub(super) fn deserialize_all<T: DeserializeOwned>(
    mut tree: Value,
    template: &Value,
) -> Collected<T> {
    let mut problems: Vec<Problem> = Vec::new();
    let mut stand_ins = Vec::new();
    let mut fractional = Vec::new();
    fractional_floats_as_text(&mut tree, String::new(), &mut fractional);
    for _ in 0..MAX_REPAIRS {
        let error = match tree.clone().try_deserialize::<T>() {
            Ok(raw) => {
                return Collected {
                    raw: Some(raw),
                    problems,
                    stand_ins,
                }
            }
            Err(e) => e,
        };
        let (mut problem, repair) = classify(error);
        if let Some(v) = fractional.iter().find(|(k, _)| *k == problem.key) {
            if let Some((_, expected)) = problem.message.split_once(", expected ") {
                problem.message = format!("must be {expected}, got {}", v.1);
            }
        }
        if problems.contains(&problem) {
            // The repair did not take; stop rather than report it twice.
            break;
        }
        problems.push(problem);
        let repaired = match repair {
            Repair::Remove(path) => remove(&mut tree, &path),
            Repair::StandIn(path) => {
                let stood_in =
                    template_at(template, &path, true).is_some_and(|v| set(&mut tree, &path, v));
                if stood_in {
                    stand_ins.push(path);
                    true
                } else {
                    remove(&mut tree, &path)
                }
            }
            Repair::Stop => false,
        };
        if !repaired {
            break;
        }
    }
    Collected {
        raw: None,
        problems,
        stand_ins,
    }
}

/// The `config` crate reads a float where an integer is expected by rounding
/// it (`cycle_ms = 10.5` would be 10, `nan` 0): a value the user wrote would
/// be silently changed. Every float that is not a whole number of moderate
/// size is turned into its exact text instead, which float fields still parse
/// (the crate parses numeric text, as it does for environment values) and
/// integer fields refuse. Returns their keys and texts.
fn fractional_floats_as_text(v: &mut Value, key: String, out: &mut Vec<(String, String)>) {
    match &mut v.kind {
        ValueKind::Float(f) => {
            let whole = f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15;
            if !whole {
                let text = format!("{f:?}");
                out.push((key, text.clone()));
                v.kind = ValueKind::String(text);
            }
        }
        ValueKind::Table(t) => {
            for (k, child) in t.iter_mut() {
                let key = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                fractional_floats_as_text(child, key, out);
            }
        }
        ValueKind::Array(a) => {
            for (i, child) in a.iter_mut().enumerate() {
                fractional_floats_as_text(child, format!("{key}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// True if a validation problem concerns a stand-in: its key is (inside) one,
/// or its message names one (by dotted key, or by its last segment when the
/// problem is in the same table).
pub(super) fn about_stand_in(p: &Problem, stand_ins: &[String]) -> bool {
    stand_ins.iter().any(|s| {
        let inside = p.key == *s
            || p.key
                .strip_prefix(s.as_str())
                .is_some_and(|r| r.starts_with('.') || r.starts_with('['));
        let (parent, leaf) = s.rsplit_once('.').unwrap_or(("", s));
        let same_table = p.key.rsplit_once('.').map_or("", |(t, _)| t) == parent;
        inside || names(&p.message, s) || (same_table && names(&p.message, leaf))
    })
}

/// `word` occurs in `text` not as part of a longer key.
fn names(text: &str, word: &str) -> bool {
    let is_key_char = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '.';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(is_key_char) && !after.is_some_and(|c| is_key_char(c) && c != '.')
    })
}

/// One problem, and how to repair the tree so deserialisation can go on.
fn classify(e: config::ConfigError) -> (Problem, Repair) {
    use config::ConfigError as E;
    let with_origin = |mut msg: String, origin: Option<String>| {
        if let Some(o) = origin {
            msg.push_str(&format!(" (from {o})"));
        }
        msg
    };
    match e {
        E::NotFound(key) => (
            Problem::new(&key, "required key missing"),
            Repair::StandIn(key),
        ),
        E::Type {
            origin,
            unexpected,
            expected,
            key,
        } => {
            let key = key.unwrap_or_else(|| "config".into());
            let msg = with_origin(
                format!("invalid type: {unexpected}, expected {expected}"),
                origin,
            );
            let field = field_of(&key);
            (Problem::new(key, msg), Repair::StandIn(field))
        }
        E::At { error, origin, key } => at(key.unwrap_or_default(), error.to_string(), origin),
        E::Message(msg) => at(String::new(), msg, None),
        other => (Problem::new("config", other.to_string()), Repair::Stop),
    }
}

/// An error inside table `key` ("" = the root): an unknown key there, or a
/// bad value at `key`.
fn at(key: String, msg: String, origin: Option<String>) -> (Problem, Repair) {
    if let Some(field) = msg
        .strip_prefix("unknown field `")
        .and_then(|r| r.split_once('`'))
        .map(|(f, _)| f.to_string())
    {
        let expected = msg.split_once(", expected ").map_or("", |(_, e)| e);
        let hint = crate::contract::layout::did_you_mean(&field, quoted(expected));
        if key.is_empty() {
            let msg = match hint {
                Some(m) => format!("unknown section (did you mean [{m}]?)"),
                None => format!("unknown section (expected {expected})"),
            };
            return (Problem::new(&field, msg), Repair::Remove(field));
        }
        let msg = match hint {
            Some(m) => format!("unknown field `{field}` (did you mean `{m}`?)"),
            None => msg,
        };
        let path = format!("{key}.{field}");
        return (Problem::new(key, msg), Repair::Remove(path));
    }
    if key.is_empty() {
        return (Problem::new("config", msg), Repair::Stop);
    }
    let mut msg = msg;
    if let Some(o) = origin {
        msg.push_str(&format!(" (from {o})"));
    }
    let field = field_of(&key);
    (Problem::new(key, msg), Repair::StandIn(field))
}

/// The words in backticks of serde's "expected one of `a`, `b`".
fn quoted(text: &str) -> impl Iterator<Item = &str> {
    text.split('`').skip(1).step_by(2)
}

/// The key holding a list element's value: `a.b[2][0]` → `a.b`.
fn field_of(key: &str) -> String {
    key.split('[').next().unwrap_or(key).to_string()
}

/// The longest key of `table` that `path` starts with (keys may hold dots,
/// like `"trolley.position"` in `[registers.addresses]`), and the rest.
fn split<'p>(table: &config::Map<String, Value>, path: &'p str) -> Option<(String, &'p str)> {
    let key = table
        .keys()
        .filter(|k| {
            path.strip_prefix(k.as_str())
                .is_some_and(|r| r.is_empty() || r.starts_with('.'))
        })
        .max_by_key(|k| k.len())?
        .clone();
    let rest = path[key.len()..].strip_prefix('.').unwrap_or("");
    Some((key, rest))
}

fn get_mut<'a>(v: &'a mut Value, path: &str) -> Option<&'a mut Value> {
    if path.is_empty() {
        return Some(v);
    }
    let ValueKind::Table(t) = &mut v.kind else {
        return None;
    };
    let (k, rest) = split(t, path)?;
    get_mut(t.get_mut(&k)?, rest)
}

fn remove(v: &mut Value, path: &str) -> bool {
    let ValueKind::Table(t) = &mut v.kind else {
        return false;
    };
    let Some((k, rest)) = split(t, path) else {
        return false;
    };
    if rest.is_empty() {
        t.remove(&k).is_some()
    } else {
        t.get_mut(&k).is_some_and(|child| remove(child, rest))
    }
}

/// Replace the value at `path`, or insert it under its parent table.
fn set(tree: &mut Value, path: &str, value: Value) -> bool {
    if let Some(slot) = get_mut(tree, path) {
        *slot = value;
        return true;
    }
    let (parent, leaf) = path.rsplit_once('.').unwrap_or(("", path));
    match get_mut(tree, parent).map(|p| &mut p.kind) {
        Some(ValueKind::Table(t)) => {
            t.insert(leaf.to_string(), value);
            true
        }
        _ => false,
    }
}

/// The default's value at `path`. In a table of named tables (every value a
/// table, like `[axes]`), a name the default lacks is read from its first
/// entry by name; not at the root, whose sections are not interchangeable.
fn template_at(v: &Value, path: &str, root: bool) -> Option<Value> {
    if path.is_empty() {
        return Some(v.clone());
    }
    let ValueKind::Table(t) = &v.kind else {
        return None;
    };
    if let Some((k, rest)) = split(t, path) {
        return template_at(t.get(&k)?, rest, false);
    }
    if root || !t.values().all(|x| matches!(x.kind, ValueKind::Table(_))) {
        return None;
    }
    let (_, rest) = path.split_once('.')?;
    let first = t.keys().min()?;
    template_at(t.get(first)?, rest, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(toml: &str) -> Value {
        config::Config::builder()
            .add_source(config::File::from_str(toml, config::FileFormat::Toml))
            .build()
            .unwrap()
            .cache
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Section {
        a: i64,
        b: String,
        #[serde(default)]
        c: Vec<f64>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Root {
        s: Section,
        named: std::collections::BTreeMap<String, Section>,
    }

    const TEMPLATE: &str = "[s]\na = 1\nb = \"x\"\n[named.first]\na = 2\nb = \"y\"\n";

    #[test]
    fn every_kind_of_problem_is_collected_and_repaired() {
        let t = tree(
            "[s]\na = \"nope\"\nzz = 1\nc = [1.0, \"q\"]\n[named.other]\nb = 3\nyy = true\n[extra]\nk = 1\n",
        );
        let c = deserialize_all::<Root>(t, &tree(TEMPLATE));
        let mut lines: Vec<String> = c.problems.iter().map(|p| p.to_string()).collect();
        lines.sort();
        assert!(c.raw.is_some(), "{lines:?}");
        let has = |key: &str, needle: &str| {
            c.problems
                .iter()
                .any(|p| p.key == key && p.message.contains(needle))
        };
        assert!(has("extra", "unknown section"), "{lines:?}");
        assert!(has("s", "unknown field `zz`"), "{lines:?}");
        assert!(has("s.a", "invalid type"), "{lines:?}");
        assert!(has("s.c[1]", "invalid type"), "{lines:?}");
        assert!(has("named.other", "unknown field `yy`"), "{lines:?}");
        assert!(has("named.other.a", "required key missing"), "{lines:?}");
        assert!(has("s.b", "required key missing"), "{lines:?}");
        assert_eq!(c.problems.len(), 7, "{lines:?}");
        // `b = 3` is read as the string "3" by the config crate: no problem.
        let mut s = c.stand_ins.clone();
        s.sort();
        assert_eq!(s, ["named.other.a", "s.a", "s.b"]);
    }

    #[test]
    fn a_fraction_where_an_integer_belongs_is_a_problem_and_floats_still_parse() {
        let c = deserialize_all::<Root>(
            tree("[s]\na = 10.5\nb = \"x\"\nc = [0.25, nan, -inf, 3.0, 1e300]\n[named.n]\na = nan\nb = \"y\"\n"),
            &tree(TEMPLATE),
        );
        let lines: Vec<String> = c.problems.iter().map(|p| p.to_string()).collect();
        assert_eq!(c.problems.len(), 2, "{lines:?}");
        assert!(
            lines.contains(&"s.a: must be an integer, got 10.5".to_string()),
            "{lines:?}"
        );
        assert!(
            lines.contains(&"named.n.a: must be an integer, got NaN".to_string()),
            "{lines:?}"
        );
        let raw = c.raw.unwrap();
        assert_eq!(raw.s.c[0], 0.25);
        assert!(raw.s.c[1].is_nan());
        assert_eq!(raw.s.c[2], f64::NEG_INFINITY);
        assert_eq!((raw.s.c[3], raw.s.c[4]), (3.0, 1e300));
        // whole floats stay numbers: `a = 10.0` is 10
        let c =
            deserialize_all::<Root>(tree("[s]\na = 10.0\nb = \"x\"\n[named]\n"), &tree(TEMPLATE));
        assert!(c.problems.is_empty());
        assert_eq!(c.raw.unwrap().s.a, 10);
    }

    #[test]
    fn a_missing_key_without_a_default_stops_with_what_was_found() {
        let c = deserialize_all::<Root>(tree("[s]\nzz = 1\n"), &tree("[s]\nb = \"x\"\n"));
        assert!(c.raw.is_none());
        assert!(c.problems.iter().any(|p| p.key == "s.a"));
    }

    #[test]
    fn stand_in_problems_are_recognised() {
        let p = |k: &str, m: &str| Problem::new(k, m);
        let s = vec!["axes.t.v_max".to_string(), "control.cycle_ms".to_string()];
        assert!(about_stand_in(&p("axes.t.v_max", "must be > 0"), &s));
        assert!(about_stand_in(
            &p("axes.t.v_min", "must be below v_max (1.0)"),
            &s
        ));
        assert!(about_stand_in(
            &p("axes.b.frozen_ms", "must be above control.cycle_ms (10)"),
            &s
        ));
        assert!(!about_stand_in(
            &p("axes.b.v_min", "must be below v_max (1.0)"),
            &s
        ));
        assert!(!about_stand_in(
            &p("axes.t.v_min", "must be below v_max_x"),
            &s
        ));
        assert!(!about_stand_in(
            &p("axes.t.dead_time_s", "must be in [0, 2]"),
            &s
        ));
    }
}
