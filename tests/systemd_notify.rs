//! The sd_notify protocol as systemd sees it, against the real daemon binary:
//! the test plays the service manager by binding the `NOTIFY_SOCKET` datagram
//! socket itself. Bounds are lenient: the machine is shared.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::os::unix::net::UnixDatagram;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Kills the daemon if a test fails half-way, so no process outlives the test.
struct Daemon {
    child: Child,
    stderr: Arc<Mutex<Vec<String>>>,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Daemon {
    fn start(notify_socket: &std::path::Path, watchdog_usec: Option<u32>) -> Daemon {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_crane-planner"));
        cmd.args(["run", "--listen", "127.0.0.1:0"])
            .env("NOTIFY_SOCKET", notify_socket)
            .env("RUST_LOG", "info")
            .env_remove("WATCHDOG_PID")
            .env_remove("WATCHDOG_USEC")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if let Some(usec) = watchdog_usec {
            cmd.env("WATCHDOG_USEC", usec.to_string());
        }
        let mut child = cmd.spawn().expect("spawn crane-planner run");
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let pipe = child.stderr.take().expect("stderr piped");
        let lines = stderr.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                lines.lock().expect("stderr lock").push(line);
            }
        });
        Daemon { child, stderr }
    }

    fn stderr_text(&self) -> String {
        self.stderr.lock().expect("stderr lock").join("\n")
    }

    /// Wait (bounded) for a stderr line containing `needle`; returns its index.
    fn wait_for_line(&self, needle: &str, within: Duration) -> Option<(usize, String)> {
        let end = Instant::now() + within;
        loop {
            if let Some(found) = self
                .stderr
                .lock()
                .expect("stderr lock")
                .iter()
                .enumerate()
                .find(|(_, l)| l.contains(needle))
                .map(|(i, l)| (i, l.clone()))
            {
                return Some(found);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn terminate(&self) {
        let status = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .expect("run kill");
        assert!(status.success(), "kill -TERM failed: {status}");
    }

    fn wait_exit(&mut self, within: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + within;
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return Some(status);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// One datagram may carry several assignments (`READY=1\nSTATUS=...`).
fn recv_states(sock: &UnixDatagram) -> Option<Vec<String>> {
    let mut buf = [0u8; 4096];
    match sock.recv(&mut buf) {
        Ok(n) => Some(
            String::from_utf8_lossy(&buf[..n])
                .lines()
                .map(str::to_owned)
                .collect(),
        ),
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("notify socket recv: {e}"),
    }
}

/// Receive until `want` shows up or `within` passes; counts WATCHDOG=1 seen on the way.
fn wait_for_state(sock: &UnixDatagram, want: &str, within: Duration) -> (bool, usize) {
    let end = Instant::now() + within;
    let mut pings = 0;
    while Instant::now() < end {
        if let Some(states) = recv_states(sock) {
            pings += states.iter().filter(|s| *s == "WATCHDOG=1").count();
            if states.iter().any(|s| s == want) {
                return (true, pings);
            }
        }
    }
    (false, pings)
}

fn count_pings(sock: &UnixDatagram, during: Duration) -> (usize, Vec<String>) {
    let end = Instant::now() + during;
    let mut pings = 0;
    let mut other = Vec::new();
    while Instant::now() < end {
        if let Some(states) = recv_states(sock) {
            for s in states {
                if s == "WATCHDOG=1" {
                    pings += 1;
                } else {
                    other.push(s);
                }
            }
        }
    }
    (pings, other)
}

fn listen_addr(line: &str) -> String {
    let rest = line
        .split("listening on ")
        .nth(1)
        .unwrap_or_else(|| panic!("no address in {line:?}"));
    rest.split_whitespace()
        .next()
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_owned()
}

/// A `NOTIFY_SOCKET` in a fresh directory (`notify.sock` in it), read with a 50 ms timeout.
fn notify_socket() -> (tempfile::TempDir, UnixDatagram) {
    let dir = tempfile::tempdir().expect("tempdir");
    let sock = UnixDatagram::bind(dir.path().join("notify.sock")).expect("bind notify socket");
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("read timeout");
    (dir, sock)
}

#[test]
fn ready_after_listening_then_watchdog_pings_then_stopping_and_clean_exit() {
    let (dir, sock) = notify_socket();
    let path = dir.path().join("notify.sock");

    // WatchdogSec=200ms: the daemon must ping every 100 ms.
    let mut daemon = Daemon::start(&path, Some(200_000));

    let (ready, _) = wait_for_state(&sock, "READY=1", Duration::from_secs(20));
    assert!(
        ready,
        "no READY=1 within 20 s; stderr:\n{}",
        daemon.stderr_text()
    );
    // READY promises a bound listener: connecting right now must work.
    let (listening_idx, line) = daemon
        .wait_for_line("listening on", Duration::from_secs(5))
        .unwrap_or_else(|| {
            panic!(
                "READY=1 without `listening on` on stderr:\n{}",
                daemon.stderr_text()
            )
        });
    let addr = listen_addr(&line);
    TcpStream::connect(&addr).unwrap_or_else(|e| panic!("READY=1 but connect {addr}: {e}"));
    // And the log tells the same order: listening first, ready after the first cycle.
    if let Some((ready_idx, _)) =
        daemon.wait_for_line("first control cycle", Duration::from_secs(2))
    {
        assert!(
            listening_idx < ready_idx,
            "`listening on` logged after ready:\n{}",
            daemon.stderr_text()
        );
    }

    let (pings, other) = count_pings(&sock, Duration::from_secs(1));
    assert!(
        pings >= 3,
        "only {pings} WATCHDOG=1 in 1 s (expected ~10 at WATCHDOG_USEC=200000); other: {other:?}"
    );
    assert!(
        pings <= 20,
        "{pings} WATCHDOG=1 in 1 s: pinging every cycle, not every WatchdogSec/2"
    );
    assert!(
        !other.iter().any(|s| s == "READY=1" || s == "STOPPING=1"),
        "unexpected state while running: {other:?}"
    );

    daemon.terminate();
    let (stopping, _) = wait_for_state(&sock, "STOPPING=1", Duration::from_secs(5));
    assert!(
        stopping,
        "no STOPPING=1 within 5 s of SIGTERM; stderr:\n{}",
        daemon.stderr_text()
    );
    let status = daemon
        .wait_exit(Duration::from_secs(15))
        .unwrap_or_else(|| panic!("no exit 15 s after SIGTERM:\n{}", daemon.stderr_text()));
    assert_eq!(
        status.code(),
        Some(0),
        "exit status {status}; stderr:\n{}",
        daemon.stderr_text()
    );
}

#[test]
fn no_watchdog_pings_when_systemd_asks_for_none() {
    let (dir, sock) = notify_socket();
    let path = dir.path().join("notify.sock");

    let mut daemon = Daemon::start(&path, None);
    let (ready, early_pings) = wait_for_state(&sock, "READY=1", Duration::from_secs(20));
    assert!(
        ready,
        "no READY=1 within 20 s; stderr:\n{}",
        daemon.stderr_text()
    );
    let (pings, _) = count_pings(&sock, Duration::from_millis(500));
    assert_eq!(
        early_pings + pings,
        0,
        "WATCHDOG=1 sent without WATCHDOG_USEC"
    );

    daemon.terminate();
    let status = daemon
        .wait_exit(Duration::from_secs(15))
        .unwrap_or_else(|| panic!("no exit 15 s after SIGTERM:\n{}", daemon.stderr_text()));
    assert_eq!(status.code(), Some(0), "exit status {status}");
}
