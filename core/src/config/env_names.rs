//! Problems that come from an environment variable are named by the
//! variable, not by the dotted key as if they were in the file: a user who
//! looks for `control.cycle_ms` in the file and finds it right there (or not
//! at all) would otherwise look in the wrong place.

use std::collections::BTreeSet;

use super::error::Problem;

/// How a problem's key names the variable.
pub(super) fn label(var: &str) -> String {
    format!("{var} (environment variable)")
}

/// One of our variables: its name as set and the dotted key it sets.
pub(super) struct EnvKey {
    pub var: String,
    /// Lower case, `__` → `.` (as the `config` crate reads it).
    pub dotted: String,
}

/// The variables of `env` with our `prefix__`, with their dotted keys.
pub(super) fn env_keys<'a>(env: impl Iterator<Item = &'a String>, prefix: &str) -> Vec<EnvKey> {
    let pattern = format!("{prefix}__").to_lowercase();
    env.filter_map(|var| {
        let rest = var.to_lowercase().strip_prefix(&pattern)?.to_string();
        Some(EnvKey {
            var: var.clone(),
            dotted: rest.replace("__", "."),
        })
    })
    .collect()
}

/// Rename the problems caused by a variable of `env` to it. `file_sections`:
/// the file's top-level keys; `axes`: the axes the default and the file
/// define (an axis only a variable names is a typo of an axis name, most
/// likely, and its missing keys are one problem: the variable's).
pub(super) fn attribute(
    problems: Vec<Problem>,
    env: &[EnvKey],
    file_sections: &BTreeSet<String>,
    axes: &BTreeSet<String>,
) -> Vec<Problem> {
    let mut out: Vec<Problem> = Vec::new();
    let mut named_axes = BTreeSet::new();
    for mut p in problems {
        // An axis that only a variable names.
        if let Some(e) = env.iter().find(|e| {
            env_only_axis(&e.dotted, axes).is_some_and(|a| {
                let k = format!("axes.{a}");
                p.key == k || p.key.starts_with(&format!("{k}."))
            })
        }) {
            let Some(axis) = env_only_axis(&e.dotted, axes) else {
                continue;
            };
            if named_axes.insert(axis.to_string()) {
                let list: Vec<&str> = axes.iter().map(String::as_str).collect();
                let hint = crate::contract::layout::did_you_mean(axis, list.iter().copied())
                    .map_or_else(String::new, |m| format!("; did you mean `{m}`?"));
                out.push(Problem::new(
                    label(&e.var),
                    format!(
                        "names axis `{axis}`, which the configuration does not define (axes: {}{hint})",
                        list.join(", ")
                    ),
                ));
            }
            continue;
        }
        let from_env = env.iter().find(|e| {
            let is_key = p.key == e.dotted
                || p.key
                    .strip_prefix(e.dotted.as_str())
                    .is_some_and(|r| r.starts_with('['));
            let unknown_here = e.dotted.rsplit_once('.').is_some_and(|(table, leaf)| {
                p.key == table && p.message.starts_with(&format!("unknown field `{leaf}`"))
            });
            let unknown_section = !file_sections.contains(&p.key)
                && e.dotted.split('.').next() == Some(p.key.as_str())
                && p.message.starts_with("unknown section");
            is_key || unknown_here || unknown_section
        });
        if let Some(e) = from_env {
            p.key = label(&e.var);
            p.message = p
                .message
                .replace(" (from the environment)", "")
                .trim()
                .to_string();
        }
        out.push(p);
    }
    out
}

/// The axis of `axes.<name>.<key>` when no file or default defines it.
fn env_only_axis<'a>(dotted: &'a str, axes: &BTreeSet<String>) -> Option<&'a str> {
    let rest = dotted.strip_prefix("axes.")?;
    let (name, _) = rest.split_once('.')?;
    (!axes.contains(name)).then_some(name)
}
