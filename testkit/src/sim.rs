//! The end-to-end sim runs: the real `crane-sim` binary running a scenario
//! against a daemon it spawns (`--spawn-daemon`) or one already running
//! (`--connect`), its JSON report, and accessors that say what was missing.

use std::ffi::OsStr;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use serde_json::Value;

/// The daemon binary of the calling build, and crane-sim beside it.
///
/// Cargo gives a test only its own package's binaries (`CARGO_BIN_EXE_*`, at
/// compile time), so the caller names the daemon ([`crate::bin!`]), and
/// crane-sim, another member of the workspace (sim/), is found as its sibling:
/// cargo builds every member's binaries into the same target directory, and
/// `cargo nextest run --workspace` (or plain `cargo nextest run` at the top
/// level: every member is a default member) builds it before any test runs,
/// because the crane-sim package has integration tests of its own (sim/tests).
/// A run that built only the daemon's package finds it missing and fails with
/// the command that builds it.
#[derive(Debug, Clone, Copy)]
pub struct Bin(&'static str);

impl Bin {
    /// The daemon at `daemon` (use [`crate::bin!`]).
    pub const fn new(daemon: &'static str) -> Bin {
        Bin(daemon)
    }

    /// The daemon's path.
    pub const fn daemon(self) -> &'static str {
        self.0
    }

    /// crane-sim's path, checked to exist (a clear failure instead of a spawn error).
    pub fn sim(self) -> &'static Path {
        static PATH: OnceLock<PathBuf> = OnceLock::new();
        PATH.get_or_init(|| {
            let exe = format!("crane-sim{}", std::env::consts::EXE_SUFFIX);
            let sim = Path::new(self.0).with_file_name(exe);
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

/// `Command::new(bin)` runs the daemon.
impl AsRef<OsStr> for Bin {
    fn as_ref(&self) -> &OsStr {
        OsStr::new(self.0)
    }
}

/// `sim/scenarios/<name>.toml`.
pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sim/scenarios")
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
pub fn run_with_args<S: AsRef<OsStr>>(bin: Bin, args: &[S], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(bin.sim());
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
pub fn run_json(bin: Bin, path: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args: Vec<&OsStr> = ["--spawn-daemon", bin.daemon(), "--scenario"]
        .map(OsStr::new)
        .to_vec();
    args.push(path.as_os_str());
    args.extend(extra.iter().map(OsStr::new));
    run_with_args(bin, &args, env)
}

/// [`run_json`] on `sim/scenarios/<name>.toml`: (exit code, report, description).
pub fn run(bin: Bin, name: &str, extra: &[&str], env: &[(&str, &str)]) -> (i32, Value, String) {
    report_of(&run_json(bin, &scenario(name), extra, env), name)
}

/// `sim/scenarios/<name>.toml` run against the daemon at `modbus` with its
/// `config` (`--connect`): (exit code, report, description).
pub fn run_connected(
    bin: Bin,
    modbus: SocketAddr,
    config: &Path,
    name: &str,
) -> (i32, Value, String) {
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
    report_of(&run_with_args(bin, &args, &[]), name)
}

/// `sim/scenarios/<name>.toml` on a daemon crane-sim spawns with the embedded
/// default config (not commissioned: `--no-commission`) and `state_dir`:
/// (exit code, report, description).
pub fn run_with_state(bin: Bin, state_dir: &str, name: &str) -> (i32, Value, String) {
    let path = scenario(name);
    let args = [
        "--spawn-daemon",
        bin.daemon(),
        "--no-commission",
        "--state-dir",
        state_dir,
        "--scenario",
        path.to_str().expect("a UTF-8 path"),
    ];
    report_of(&run_with_args(bin, &args, &[]), name)
}

/// The report of axis `name`.
pub fn axis<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["axes"]
        .as_array()
        .and_then(|a| a.iter().find(|x| x["axis"] == name))
        .unwrap_or_else(|| panic!("no axis {name} in {report}"))
}

/// The number `key` of `v` (a missing or non-numeric one fails the test).
pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The unsigned integer `key` of `v`.
pub fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}
