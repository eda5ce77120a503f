//! The release daemon as a child process: its addresses, log, signals,
//! metrics, RSS and priority.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use crane_testkit::console::try_request;
use crane_testkit::log::{addr_after, spawn_kept, Kept};

use crate::BIN;

/// The daemon, its Modbus address and (with `--http`) its console's; its whole
/// log kept. Killed on drop if still running.
pub struct Daemon {
    child: Child,
    pub modbus: SocketAddr,
    pub http: Option<SocketAddr>,
    log: Kept,
}

impl Daemon {
    pub fn start(config: &Path, http: bool) -> Daemon {
        let mut cmd = Command::new(BIN);
        cmd.args(["run", "--listen", "127.0.0.1:0", "--http"])
            .arg(if http { "127.0.0.1:0" } else { "" })
            .arg("--config")
            .arg(config);
        let (child, log, rx) = spawn_kept(&mut cmd, None);
        let (mut modbus, mut console) = (None, None);
        while modbus.is_none() || (http && console.is_none()) {
            let line = rx
                .recv_timeout(Duration::from_secs(20))
                .expect("daemon did not log its addresses");
            modbus = modbus.or_else(|| addr_after(&line, "listening on ", &[' ']));
            console = console.or_else(|| addr_after(&line, "console at http://", &['/']));
        }
        Daemon {
            child,
            modbus: modbus.unwrap(),
            http: console,
            log,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn signal(&self, sig: rustix::process::Signal) {
        let pid = rustix::process::Pid::from_raw(self.pid() as i32).unwrap();
        rustix::process::kill_process(pid, sig).unwrap();
    }

    pub fn log(&self) -> Vec<String> {
        self.log.lock().unwrap().iter().cloned().collect()
    }

    /// SIGTERM, wait for the exit (≤ 30 s).
    pub fn terminate(&mut self) -> std::process::ExitStatus {
        self.signal(rustix::process::Signal::CONT);
        self.signal(rustix::process::Signal::TERM);
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                // The log thread drains the pipe after the exit.
                std::thread::sleep(Duration::from_millis(200));
                return st;
            }
            assert!(Instant::now() < deadline, "daemon did not exit");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn metrics(&self) -> String {
        self.http
            .and_then(|h| try_request(h, "GET", "/metrics").ok())
            .map(|(_, body)| body)
            .unwrap_or_default()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

pub fn rss_kb(pid: u32) -> i64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(-1)
}

pub fn renice(pid: u32, prio: i32) -> bool {
    rustix::process::Pid::from_raw(pid as i32)
        .is_some_and(|p| rustix::process::setpriority_process(Some(p), prio).is_ok())
}

/// The daemon's warnings and errors counted by message, and the errors that
/// fail the soak (every ERROR but a latched fault's, which the faults'
/// classification judges, and any panic).
pub fn log_summary(log: &[String]) -> (BTreeMap<String, usize>, Vec<String>) {
    let warn_lines: Vec<&String> = log
        .iter()
        .filter(|l| l.contains(" WARN ") || l.contains(" ERROR ") || l.contains("panicked"))
        .collect();
    let mut warn_kinds: BTreeMap<String, usize> = BTreeMap::new();
    for l in &warn_lines {
        // The message: after the target's "crane_planner...: ", up to the
        // first field (`key=value`).
        let msg = l
            .split_once(": ")
            .map(|(_, m)| m)
            .unwrap_or(l)
            .split(' ')
            .take_while(|w| !w.contains('='))
            .collect::<Vec<_>>()
            .join(" ");
        *warn_kinds.entry(msg).or_default() += 1;
    }
    let errors = warn_lines
        .into_iter()
        .filter(|l| {
            (l.contains(" ERROR ") && !l.contains("fault latched")) || l.contains("panicked")
        })
        .cloned()
        .collect();
    (warn_kinds, errors)
}
