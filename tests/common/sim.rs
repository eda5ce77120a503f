//! Test harness for the end-to-end sim tests: the real `crane-sim` binary
//! running a scenario against a daemon it spawns (`--spawn-daemon`), its JSON
//! report, and accessors that say what was missing.
//!
//! Included by path (`#[path = "common/sim.rs"] mod sim;`) by the tests that
//! drive `crane-sim`, so that the daemon-only tests do not depend on it.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use serde_json::Value;

/// `Command::new(SIM)` runs the `crane-sim` binary.
///
/// Cargo gives a test only its own package's binaries (`CARGO_BIN_EXE_*`), and
/// crane-sim is another member of the workspace (sim/). Cargo builds every
/// member's binaries into the same target directory, so crane-sim is the
/// daemon's sibling there: `cargo nextest run --workspace` (or plain `cargo
/// nextest run` at the top level: every member is a default member) builds it
/// before any test runs, because the crane-sim package has integration tests
/// of its own (sim/tests). A run that built only this package finds it missing
/// and fails with the command that builds it.
pub const SIM: SimBinary = SimBinary;
pub const DAEMON: &str = env!("CARGO_BIN_EXE_crane-planner");

/// The crane-sim executable next to [`DAEMON`].
pub struct SimBinary;

impl SimBinary {
    /// Its path, checked to exist (a clear failure instead of a spawn error).
    pub fn path(&self) -> &'static Path {
        static PATH: OnceLock<PathBuf> = OnceLock::new();
        PATH.get_or_init(|| {
            let exe = format!("crane-sim{}", std::env::consts::EXE_SUFFIX);
            let sim = Path::new(DAEMON).with_file_name(exe);
            assert!(
                sim.is_file(),
                "{} is missing: these tests run the crane-sim binary of the workspace's sim/ \
                 package; build it with `cargo build -p crane-sim` (same profile), or run the \
                 tests with `cargo nextest run --workspace`",
                sim.display()
            );
            sim
        })
    }
}

impl AsRef<OsStr> for SimBinary {
    fn as_ref(&self) -> &OsStr {
        self.path().as_os_str()
    }
}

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

/// `crane-sim run --quiet --json <args>` with `env` set (a daemon it spawns
/// inherits it).
pub fn run_with_args<S: AsRef<OsStr>>(args: &[S], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(SIM);
    cmd.args(["run", "--quiet", "--json"])
        .args(args)
        .stdin(Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run crane-sim")
}

/// The JSON report of a run: (exit code, report, description); `what` names the run.
pub fn report_of(out: &Output, what: &str) -> (i32, Value, String) {
    let text = describe(out);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{what}: no JSON report ({e})\n{text}"));
    (out.status.code().unwrap_or(-1), report, text)
}

/// [`run_with_args`] on the scenario file `path` with a daemon crane-sim spawns.
pub fn run_json(path: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args: Vec<&OsStr> = ["--spawn-daemon", DAEMON, "--scenario"]
        .map(OsStr::new)
        .to_vec();
    args.push(path.as_os_str());
    args.extend(extra.iter().map(OsStr::new));
    run_with_args(&args, env)
}

/// [`run_json`] on `sim/scenarios/<name>.toml`: (exit code, report, description).
pub fn run(name: &str, extra: &[&str], env: &[(&str, &str)]) -> (i32, Value, String) {
    report_of(&run_json(&scenario(name), extra, env), name)
}

/// `sim/scenarios/<name>.toml` run against the daemon at `modbus` with its
/// `config` (`--connect`): (exit code, report, description).
pub fn run_connected(modbus: SocketAddr, config: &Path, name: &str) -> (i32, Value, String) {
    let path = scenario(name);
    let addr = modbus.to_string();
    let args: [&OsStr; 6] = [
        "--connect".as_ref(),
        addr.as_ref(),
        "--config".as_ref(),
        config.as_os_str(),
        "--scenario".as_ref(),
        path.as_os_str(),
    ];
    report_of(&run_with_args(&args, &[]), name)
}

/// `sim/scenarios/<name>.toml` on a daemon crane-sim spawns with the embedded
/// default config (not commissioned: `--no-commission`) and `state_dir`:
/// (exit code, report, description).
pub fn run_with_state(state_dir: &str, name: &str) -> (i32, Value, String) {
    let path = scenario(name);
    let args = [
        "--spawn-daemon",
        DAEMON,
        "--no-commission",
        "--state-dir",
        state_dir,
        "--scenario",
        path.to_str().expect("a UTF-8 path"),
    ];
    report_of(&run_with_args(&args, &[]), name)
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
