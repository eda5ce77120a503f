//! One state directory, one daemon: two real daemons on one `--state-dir`.
//! The second refuses within 5 s, naming the directory and the first's PID;
//! the first goes on serving Modbus and cycling.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crane_testkit::daemon::{assert_control_cycles_run, Daemon};

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// Run `crane-planner run` to its end (killed after `limit`): (exit code, stderr, took).
fn run_to_end(args: &[&str], limit: Duration) -> (Option<i32>, String, Duration) {
    let t0 = Instant::now();
    let mut child = Command::new(BIN)
        .arg("run")
        .args(["--listen", "127.0.0.1:0", "--http", ""])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = t0.elapsed();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        took,
    )
}

#[test]
fn a_second_daemon_on_the_same_state_dir_exits_within_5_s_naming_it_and_the_first_serves_on() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let state_s = state.to_str().unwrap();
    let first = Daemon::start(BIN, &["--http", "", "--state-dir", state_s]);
    let first_pid = first.child.id();
    assert_control_cycles_run(BIN, first.addr);

    let (code, stderr, took) = run_to_end(&["--state-dir", state_s], Duration::from_secs(10));
    assert!(took < Duration::from_secs(5), "took {took:?}: {stderr}");
    assert!(code.is_some_and(|c| c != 0), "exit {code:?}: {stderr}");
    assert!(stderr.contains(state_s), "directory not named: {stderr}");
    assert!(
        stderr.contains(&format!("PID {first_pid}")),
        "holder's PID {first_pid} not named: {stderr}"
    );
    assert!(
        !stderr.contains("listening on"),
        "the second daemon served: {stderr}"
    );

    // The first still answers Modbus and its cycle runs.
    assert_control_cycles_run(BIN, first.addr);
    assert!(first.terminate().success());

    // Once the first has ended (its lock gone with it), a new daemon starts there.
    let again = Daemon::start(BIN, &["--http", "", "--state-dir", state_s]);
    assert_control_cycles_run(BIN, again.addr);
}

#[test]
fn without_a_state_dir_two_daemons_run_side_by_side() {
    let a = Daemon::start(BIN, &["--http", ""]);
    let b = Daemon::start(BIN, &["--http", ""]);
    assert_control_cycles_run(BIN, a.addr);
    assert_control_cycles_run(BIN, b.addr);
}
