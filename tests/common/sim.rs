//! Test harness for the end-to-end sim tests: the real `crane-sim` binary
//! running a scenario against a daemon it spawns (`--spawn-daemon`), its JSON
//! report, and accessors that say what was missing.
//!
//! Included by path (`#[path = "common/sim.rs"] mod sim;`) by the tests that
//! drive `crane-sim`, so that the daemon-only tests do not depend on it.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;

pub const SIM: &str = env!("CARGO_BIN_EXE_crane-sim");
pub const DAEMON: &str = env!("CARGO_BIN_EXE_crane-planner");

/// `sim/scenarios/<name>.toml`.
pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sim/scenarios")
        .join(format!("{name}.toml"))
}

/// Exit code, stdout and stderr, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "exit {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// `crane-sim run --quiet --json --spawn-daemon DAEMON --scenario <path> <extra>`
/// with `env` set (the spawned daemon inherits it).
pub fn run_json(path: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(SIM);
    cmd.args([
        "run",
        "--quiet",
        "--json",
        "--spawn-daemon",
        DAEMON,
        "--scenario",
    ])
    .arg(path)
    .args(extra)
    .stdin(Stdio::null());
    for (k, v) in env {
        cmd.env(OsStr::new(k), OsStr::new(v));
    }
    cmd.output().expect("run crane-sim")
}

/// [`run_json`] on `sim/scenarios/<name>.toml`: (exit code, report, description).
pub fn run(name: &str, extra: &[&str], env: &[(&str, &str)]) -> (i32, Value, String) {
    let out = run_json(&scenario(name), extra, env);
    let text = describe(&out);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{name}: no JSON report ({e})\n{text}"));
    (out.status.code().unwrap_or(-1), report, text)
}

/// The report of axis `name`.
pub fn axis<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["axes"]
        .as_array()
        .and_then(|a| a.iter().find(|x| x["axis"] == name))
        .unwrap_or_else(|| panic!("no axis {name} in {report}"))
}

pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

pub fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}
