//! `control.realtime_priority` / `control.cpu` on the real daemon: whatever the
//! machine grants or refuses, the daemon starts, logs one line per request, and
//! its control cycle runs.

use std::time::Duration;

use crane_testkit::daemon;
use crane_testkit::daemon::Daemon;

/// This build's daemon (and crane-sim beside it).
const BIN: crane_testkit::Bin = crane_testkit::bin!();

/// SCHED_FIFO 10 (granted or refused, depending on the machine) and a CPU that
/// does not exist (always refused): one warning for the CPU, no crash, cycles run.
#[test]
fn realtime_requests_are_granted_or_warned_about_never_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = daemon::config_file(&dir, "[control]\nrealtime_priority = 10\ncpu = 1023\n");
    let d = Daemon::start(BIN, &["--config", cfg.to_str().unwrap()]);
    daemon::assert_control_cycles_run(BIN, d.addr);
    std::thread::sleep(Duration::from_millis(100));
    let log = d.log_lines().join("\n");
    let pin_warnings = log.matches("could not pin the control thread").count();
    assert_eq!(pin_warnings, 1, "{log}");
    let fifo = log.contains("control thread runs SCHED_FIFO");
    let refused = log.contains("SCHED_FIFO refused");
    assert!(fifo ^ refused, "exactly one outcome for SCHED_FIFO:\n{log}");
    eprintln!(
        "realtime_priority 10: {}; cpu 1023: refused with one warning",
        if fifo { "granted" } else { "refused (warning)" }
    );
    assert!(d.terminate().success());
}
