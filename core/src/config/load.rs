//! Layering with the `config` crate: embedded default ← file ← environment,
//! then deserialisation into [`RawConfig`] and validation.

use std::collections::HashMap;
use std::path::Path;

use super::collect::{about_stand_in, deserialize_all};
use super::env_names::{self, env_keys};
use super::error::{ConfigError, Problem};
use super::raw::RawConfig;
use super::types;
use super::validate::validate;
use super::Config;

/// Prefix of the environment variables, separated from the keys by `__`.
pub const ENV_PREFIX: &str = "CRANE_PLANNER";

/// Set by systemd for `StateDirectory=`: the default of `learning.state_dir`.
pub const STATE_DIRECTORY_ENV: &str = "STATE_DIRECTORY";

const DEFAULT_TOML: &str = include_str!("default.toml");

/// Keys whose environment value is split on `,` into a list.
const ENV_LIST_KEYS: &[&str] = &[
    "server.clients",
    "server.writers",
    "server.unit_ids",
    "server.tls.writer_roles",
    "server.tls.reader_roles",
    "hoist.rope_length_limits",
];

/// Load the configuration: embedded default ← `path` (if any) ← the process
/// environment (`CRANE_PLANNER__...`).
pub fn load(path: Option<&Path>) -> Result<Config, ConfigError> {
    // vars_os: `std::env::vars` would panic on a non-Unicode variable
    // somewhere in the environment; such variables cannot be ours anyway.
    let env = std::env::vars_os()
        .filter_map(|(k, v)| Some((k.into_string().ok()?, v.into_string().ok()?)))
        .collect();
    load_with_env(path, env)
}

/// As [`load`], with the environment given explicitly (tests, tools).
pub fn load_with_env(
    path: Option<&Path>,
    env: HashMap<String, String>,
) -> Result<Config, ConfigError> {
    let file = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| {
                ConfigError::single(p.display().to_string(), format!("cannot read: {e}"))
            })?;
            Some((p.display().to_string(), text))
        }
        None => None,
    };
    build(file.as_ref().map(|(n, t)| (n.as_str(), t.as_str())), env)
}

/// Default ← the TOML text `s` (no environment).
pub fn from_toml_str(s: &str) -> Result<Config, ConfigError> {
    build(Some(("<string>", s)), HashMap::new())
}

fn build(file: Option<(&str, &str)>, env: HashMap<String, String>) -> Result<Config, ConfigError> {
    let mut problems = Vec::new();
    let mut replaces_axes = false;
    // Values of the wrong TOML type in the file (the `config` crate would
    // convert them leniently).
    let mut type_problems = Vec::new();
    let mut file_sections = std::collections::BTreeSet::new();
    let mut axes = std::collections::BTreeSet::new();
    if let Some((name, text)) = file {
        match text.parse::<toml::Table>() {
            Ok(table) => {
                replaces_axes = table.contains_key("axes");
                file_sections = table.keys().cloned().collect();
                if let Some(toml::Value::Table(a)) = table.get("axes") {
                    axes.extend(a.keys().cloned());
                }
                type_problems = types::problems(&table, &types::schema::<RawConfig>());
                type_problems.extend(super::sites::file_type_problems(&table));
            }
            Err(e) => return Err(ConfigError::single(name, toml_error(text, &e))),
        }
    }

    let default =
        default_layer(replaces_axes).map_err(|m| ConfigError::single("default.toml", m))?;
    if let Ok(t) = default.parse::<toml::Table>() {
        if let Some(toml::Value::Table(a)) = t.get("axes") {
            axes.extend(a.keys().cloned());
        }
    }
    let ours = env_keys(env.keys(), ENV_PREFIX);

    // Variables that look meant for us but miss the `__` separator would be
    // silently ignored by the source; say so instead.
    let pattern = format!("{ENV_PREFIX}__");
    for k in env.keys() {
        let upper = k.to_ascii_uppercase();
        if upper.starts_with(ENV_PREFIX) && !upper.starts_with(&pattern) {
            problems.push(Problem::new(
                env_names::label(k),
                format!("ignored: use {pattern}<SECTION>__<KEY>"),
            ));
        }
    }

    let mut env_source = config::Environment::with_prefix(ENV_PREFIX)
        .prefix_separator("__")
        .separator("__")
        .try_parsing(true)
        .list_separator(",");
    for key in ENV_LIST_KEYS {
        env_source = env_source.with_list_parse_key(key);
    }
    let pos_suffix = ".position_limits";
    for k in env.keys() {
        let key = k.to_lowercase();
        if let Some(rest) = key.strip_prefix(&pattern.to_lowercase()) {
            let dotted = rest.replace("__", ".");
            if dotted.starts_with("axes.") && dotted.ends_with(pos_suffix) {
                env_source = env_source.with_list_parse_key(&dotted);
            }
        }
    }
    // systemd's StateDirectory= (several are `:`-separated; the first is ours).
    let state_directory = env
        .get(STATE_DIRECTORY_ENV)
        .and_then(|v| v.split(':').next())
        .filter(|v| !v.is_empty())
        .map(str::to_string);
    let env_source = env_source.source(Some(env.into_iter().collect()));

    let mut builder = config::Config::builder()
        .add_source(config::File::from_str(&default, config::FileFormat::Toml));
    if let Some((_, text)) = file {
        builder = builder.add_source(config::File::from_str(text, config::FileFormat::Toml));
    }
    let built = builder
        .add_source(env_source)
        .build()
        .map_err(|e| ConfigError::single("config", e.to_string()))?;
    let template = config::Config::builder()
        .add_source(config::File::from_str(
            DEFAULT_TOML,
            config::FileFormat::Toml,
        ))
        .build()
        .map_err(|e| ConfigError::single("default.toml", e.to_string()))?
        .cache;
    let collected = deserialize_all::<RawConfig>(built.cache, &template);
    problems.extend(collected.problems);
    if let Some(mut raw) = collected.raw {
        if raw.learning.state_dir.is_none() {
            raw.learning.state_dir_from_env = state_directory.is_some();
            raw.learning.state_dir = state_directory;
        }
        match validate(raw) {
            Ok(cfg) if problems.is_empty() && type_problems.is_empty() => return Ok(cfg),
            Ok(_) => {}
            Err(e) => problems.extend(
                e.problems
                    .into_iter()
                    .filter(|p| !about_stand_in(p, &collected.stand_ins)),
            ),
        }
    }
    // A mistyped value the `config` crate also refused is reported once, as
    // the type check words it.
    problems.retain(|p| {
        !type_problems
            .iter()
            .any(|t| p.key == t.key || p.key.split('[').next() == Some(t.key.as_str()))
    });
    problems.extend(type_problems);
    let mut problems = env_names::attribute(problems, &ours, &file_sections, &axes);
    // One table's problems together, in a stable order.
    problems.sort_by(|a, b| a.key.cmp(&b.key));
    // Non-empty: `raw` is `None` only after a problem, validation passes
    // here only with one, and a dropped validation problem needs a stand-in,
    // which needs a problem.
    Err(ConfigError { problems })
}

/// The embedded default, without its axes when the file brings its own.
fn default_layer(without_axes: bool) -> Result<String, String> {
    if !without_axes {
        return Ok(DEFAULT_TOML.to_string());
    }
    let mut table: toml::Table = DEFAULT_TOML.parse().map_err(|e| format!("{e}"))?;
    table.remove("axes");
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// `line:column: message` for a TOML syntax error, on one line.
fn toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!(
                "TOML syntax error at line {line}, column {col}: {}",
                e.message().trim()
            )
        }
        None => format!("TOML syntax error: {}", e.message().trim()),
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::config::WordOrder;
    use std::time::Duration;

    /// An environment of `pairs` for [`load_with_env`].
    pub(in crate::config) fn env(pairs: &[(&str, &str)]) -> HashMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    /// `text` as the config file `c.toml` in a fresh directory (gone with the `TempDir`).
    pub(in crate::config) fn config_file(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, text).unwrap();
        (dir, p)
    }

    #[test]
    fn list_env_values_split_on_commas() {
        let c = load_with_env(
            None,
            env(&[("CRANE_PLANNER__SERVER__UNIT_IDS", "0,1,255,7")]),
        )
        .unwrap();
        assert_eq!(c.server.unit_ids, vec![0, 1, 255, 7]);
        let c = load_with_env(
            None,
            env(&[("CRANE_PLANNER__HOIST__ROPE_LENGTH_LIMITS", "1,12.5")]),
        )
        .unwrap();
        assert_eq!(
            (c.hoist.rope_length_min_m, c.hoist.rope_length_max_m),
            (1.0, 12.5)
        );
    }

    #[test]
    fn env_overrides_with_snake_case_keys_and_lists() {
        let c = load_with_env(
            None,
            env(&[
                ("CRANE_PLANNER__CONTROL__CYCLE_MS", "20"),
                ("CRANE_PLANNER__AXES__TROLLEY__V_MAX", "0.8"),
                ("CRANE_PLANNER__AXES__TROLLEY__DEAD_TIME_S", "0.2"),
                ("CRANE_PLANNER__AXES__BRIDGE__POSITION_LIMITS", "-5,50.5"),
                ("CRANE_PLANNER__SERVER__WRITERS", "127.0.0.1,10.1.0.0/16"),
                ("CRANE_PLANNER__SERVER__UNIT_IDS", "255"),
                (
                    "CRANE_PLANNER__SERVER__CLIENTS",
                    "127.0.0.0/8,10.1.0.0/16,::1",
                ),
                ("CRANE_PLANNER__SERVER__LISTEN", "0.0.0.0:1502"),
                ("CRANE_PLANNER__REGISTERS__WORD_ORDER", "low_first"),
                ("PATH", "/usr/bin"),
            ]),
        )
        .unwrap();
        assert_eq!(c.control.cycle, Duration::from_millis(20));
        let t = c.axis("trolley").unwrap();
        assert_eq!(t.planner.v_max_mps(), 0.8);
        assert_eq!(t.planner.dead_time_s(), 0.2);
        let b = c.axis("bridge").unwrap();
        assert_eq!((b.position_min_m, b.position_max_m), (-5.0, 50.5));
        assert_eq!(c.server.writers.len(), 2);
        assert_eq!(c.server.unit_ids, vec![255]);
        assert_eq!(c.server.listen.map(|a| a.port()), Some(1502));
        assert_eq!(c.registers.word_order, WordOrder::LowFirst);
    }

    #[test]
    fn env_wins_over_the_file() {
        let (_dir, p) = config_file("[control]\ncycle_ms = 20\nheartbeat_timeout_ms = 400\n");
        let c = load_with_env(Some(&p), env(&[("CRANE_PLANNER__CONTROL__CYCLE_MS", "5")])).unwrap();
        assert_eq!(c.control.cycle, Duration::from_millis(5));
        assert_eq!(c.control.heartbeat_timeout, Duration::from_millis(400));
    }

    /// The error of loading with only `var` = `value` set (no file).
    fn env_error(var: &str, value: &str) -> ConfigError {
        load_with_env(None, env(&[(var, value)])).unwrap_err()
    }

    /// Loading with only `var` = `value` set is refused with a problem that names
    /// the variable and says `what`.
    #[track_caller]
    fn env_refused(var: &str, value: &str, what: &str) {
        let e = env_error(var, value);
        assert!(
            e.mentions(&format!("{var} (environment variable)"), what),
            "{e}"
        );
    }

    /// Loading with only `var` = `value` set fails with exactly the message
    /// `<var> (environment variable): <rest>`.
    #[track_caller]
    fn env_message(var: &str, value: &str, rest: &str) {
        let e = env_error(var, value);
        assert_eq!(
            e.to_string(),
            format!("{var} (environment variable): {rest}")
        );
    }

    #[test]
    fn env_typos_are_refused_naming_the_variable() {
        env_message(
            "CRANE_PLANNER__CONTROL__CYCLE_MSS",
            "20",
            "unknown field `cycle_mss` (did you mean `cycle_ms`?)",
        );
        env_refused("CRANE_PLANNER_CONTROL__CYCLE_MS", "20", "ignored");
        env_message(
            "CRANE_PLANNER__AXES__TROLLY__V_MAX",
            "0.5",
            "names axis `trolly`, which the configuration does not define \
             (axes: bridge, trolley; did you mean `trolley`?)",
        );
        env_message(
            "CRANE_PLANNER__CONTROL__CYCLE_MS",
            "fast",
            "invalid type: string \"fast\", expected an integer",
        );
        env_refused(
            "CRANE_PLANNER__CONTROL__CYCLE_MS",
            "0",
            "must be in 1..=1000",
        );
        env_refused(
            "CRANE_PLANNER__CONTRL__CYCLE_MS",
            "5",
            "did you mean [control]?",
        );
        // The same mistake in the file is named by its key.
        let (_dir, p) = config_file("[control]\ncycle_ms = 0\n");
        let e = load_with_env(Some(&p), HashMap::new()).unwrap_err();
        assert!(e.mentions("control.cycle_ms", "must be in 1..=1000"), "{e}");
    }

    #[test]
    fn file_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.toml");
        let e = load_with_env(Some(&missing), HashMap::new()).unwrap_err();
        assert!(
            e.to_string().contains("nope.toml") && e.to_string().contains("cannot read"),
            "{e}"
        );
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, "[control]\ncycle_ms = = 3\n").unwrap();
        let e = load_with_env(Some(&bad), HashMap::new()).unwrap_err();
        assert!(
            e.to_string()
                .contains("bad.toml: TOML syntax error at line 2"),
            "{e}"
        );
        assert_eq!(e.to_string().lines().count(), 1);
    }
}
