//! External programs a test needs (chromium, promtool, prometheus, openssl,
//! pymodbus): found, or the test is skipped with a note; under `CI` a missing
//! program fails the test instead, since `.ci/run` installs each of them and a
//! failed install must show as a failed test, not a skip.

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// `exe` when `exe probe…` runs and exits 0; else [`missing`]`(what)` and `None`.
pub fn external(exe: impl Into<PathBuf>, probe: &[&str], what: &str) -> Option<PathBuf> {
    let exe = exe.into();
    let found = Command::new(&exe)
        .args(probe)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if found {
        return Some(exe);
    }
    missing(what);
    None
}

/// [`external`] for the program named by the environment variable `var` when
/// set, else `default` on PATH.
pub fn external_from_env(var: &str, default: &str, probe: &[&str], what: &str) -> Option<PathBuf> {
    let exe = std::env::var_os(var).unwrap_or_else(|| OsStr::new(default).to_owned());
    external(exe, probe, what)
}

/// `what` (e.g. "promtool (apt-get install prometheus)") is not there: a panic
/// under `CI`, a note that the test is skipped otherwise.
pub fn missing(what: &str) {
    if std::env::var_os("CI").is_some() {
        panic!("CI: {what} is required for this test (.ci/run installs it)");
    }
    eprintln!("skipped: {what} not available");
}

/// A program of Debian's `prometheus` package (`prometheus`, `promtool`): the
/// one named by the environment variable `var` when set, else `name` on PATH;
/// probed with `--version`.
pub fn prometheus_package(var: &str, name: &str) -> Option<PathBuf> {
    external_from_env(
        var,
        name,
        &["--version"],
        &format!("{name} (apt-get install prometheus)"),
    )
}
