//! Starting, restarting and stopping a `crane-planner run` child process
//! (`--spawn-daemon`, `demo`, and the `restart_daemon` fault).
//!
//! The daemon is started with `--listen 127.0.0.1:0` and its port is read
//! from the `listening on ADDR` line it logs to stderr. Its stderr keeps being
//! drained by a thread (a full pipe would block the daemon): every line goes to
//! the log file when one is given (`<demo folder>/daemon.log`, `run
//! --daemon-log`), warnings and errors (every line with `CRANE_SIM_DAEMON_LOG`
//! set) to the [`Feed`] that the progress prints, and the last lines are kept
//! for error messages. So the daemon's log is never hidden.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::progress::Feed;

const LOG_LINES: usize = 40;
/// Lines the feed holds when nobody prints them (older ones are dropped).
const FEED_LINES: usize = 200;
const START_TIMEOUT: Duration = Duration::from_secs(15);

#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    #[error("cannot start {exe}: {source}")]
    Start { exe: String, source: std::io::Error },
    #[error(
        "the daemon did not report `listening on ADDR` within {secs} s; its last output:\n{log}"
    )]
    NoListenLine { secs: u64, log: String },
    #[error("sending SIGTERM with `kill`: {0}")]
    Kill(std::io::Error),
    #[error("the daemon did not exit within {secs} s of SIGTERM (killed)")]
    StopTimeout { secs: u64 },
    #[error("waiting for the daemon: {0}")]
    Wait(std::io::Error),
    #[error("writing the daemon's log {path}: {source}")]
    LogFile {
        path: String,
        source: std::io::Error,
    },
}

/// A daemon child process.
pub struct DaemonProcess {
    exe: PathBuf,
    config: Option<PathBuf>,
    /// `--state-dir` for the daemon (kept across `restart`).
    state_dir: Option<PathBuf>,
    child: Option<Child>,
    addr: SocketAddr,
    log: Arc<Mutex<VecDeque<String>>>,
    /// Every line of the daemon's stderr, across restarts.
    log_file: Option<PathBuf>,
    /// Warnings and errors for the progress to print.
    feed: Feed,
    starts: u32,
}

/// A tracing line at WARN or ERROR (`<time>  WARN target: message`).
pub fn is_warning(line: &str) -> bool {
    line.split_whitespace()
        .take(2)
        .any(|w| w == "WARN" || w == "ERROR")
}

/// `listening on 127.0.0.1:40123` anywhere in a log line → the address.
pub fn parse_listen_line(line: &str) -> Option<SocketAddr> {
    let rest = line.split("listening on ").nth(1)?;
    let token: String = rest
        .chars()
        .take_while(|c| !c.is_whitespace() && *c != '"' && *c != '\u{1b}')
        .collect();
    token.trim_end_matches([',', '.']).parse().ok()
}

impl DaemonProcess {
    /// Start `exe run [--config FILE] [--state-dir DIR] --listen ADDR` and
    /// wait for its listen line; its whole log goes to `log_file` (created
    /// afresh) when given.
    pub fn spawn(
        exe: &Path,
        config: Option<&Path>,
        state_dir: Option<&Path>,
        listen: SocketAddr,
        log_file: Option<&Path>,
    ) -> Result<Self, SpawnError> {
        let mut d = DaemonProcess {
            exe: exe.to_path_buf(),
            config: config.map(Path::to_path_buf),
            state_dir: state_dir.map(Path::to_path_buf),
            child: None,
            addr: listen,
            log: Arc::new(Mutex::new(VecDeque::new())),
            log_file: log_file.map(Path::to_path_buf),
            feed: Arc::new(Mutex::new(VecDeque::new())),
            starts: 0,
        };
        d.start(listen)?;
        Ok(d)
    }

    /// The log file, appended to by every start after the first.
    fn open_log(&self) -> Result<Option<File>, SpawnError> {
        let Some(path) = &self.log_file else {
            return Ok(None);
        };
        let opened = if self.starts == 0 {
            File::create(path)
        } else {
            std::fs::OpenOptions::new().append(true).open(path)
        };
        let mut f = opened.map_err(|source| SpawnError::LogFile {
            path: path.display().to_string(),
            source,
        })?;
        if self.starts > 0 {
            let _ = writeln!(
                f,
                "--- crane-sim: daemon started again (start {})",
                self.starts + 1
            );
        }
        Ok(Some(f))
    }

    fn start(&mut self, listen: SocketAddr) -> Result<(), SpawnError> {
        let mut file = self.open_log()?;
        self.starts += 1;
        let mut cmd = Command::new(&self.exe);
        cmd.arg("run");
        if let Some(c) = &self.config {
            cmd.arg("--config").arg(c);
        }
        if let Some(d) = &self.state_dir {
            cmd.arg("--state-dir").arg(d);
        }
        cmd.arg("--listen")
            .arg(listen.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            // info level at least, so the listen line is logged.
            .env(
                "RUST_LOG",
                std::env::var("CRANE_SIM_DAEMON_LOG").unwrap_or_else(|_| "info".into()),
            );
        let mut child = cmd.spawn().map_err(|source| SpawnError::Start {
            exe: self.exe.display().to_string(),
            source,
        })?;
        let (tx, rx) = mpsc::channel::<SocketAddr>();
        if let Some(stderr) = child.stderr.take() {
            let log = self.log.clone();
            let feed = self.feed.clone();
            let echo = std::env::var_os("CRANE_SIM_DAEMON_LOG").is_some();
            std::thread::spawn(move || {
                let mut sent = false;
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    if !sent {
                        if let Some(a) = parse_listen_line(&line) {
                            let _ = tx.send(a);
                            sent = true;
                        }
                    }
                    if let Some(f) = file.as_mut() {
                        // A full disk must not stop the drain (the daemon would block).
                        if writeln!(f, "{line}").is_err() {
                            file = None;
                        }
                    }
                    if echo || is_warning(&line) {
                        if let Ok(mut q) = feed.lock() {
                            if q.len() >= FEED_LINES {
                                q.pop_front();
                            }
                            q.push_back(line.clone());
                        }
                    }
                    if let Ok(mut l) = log.lock() {
                        if l.len() >= LOG_LINES {
                            l.pop_front();
                        }
                        l.push_back(line);
                    }
                }
            });
        }
        self.child = Some(child);
        match rx.recv_timeout(START_TIMEOUT) {
            Ok(a) => {
                self.addr = a;
                Ok(())
            }
            Err(_) => {
                self.kill();
                Err(SpawnError::NoListenLine {
                    secs: START_TIMEOUT.as_secs(),
                    log: self.log_tail(),
                })
            }
        }
    }

    /// Where the daemon listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The file with the daemon's whole log, if any.
    pub fn log_file(&self) -> Option<&Path> {
        self.log_file.as_deref()
    }

    /// Its warnings and errors, for [`crate::progress::Progress::follow`].
    pub fn feed(&self) -> Feed {
        self.feed.clone()
    }

    pub fn log_tail(&self) -> String {
        self.log
            .lock()
            .map(|l| l.iter().cloned().collect::<Vec<_>>().join("\n"))
            .unwrap_or_default()
    }

    /// SIGKILL and reap (a crash, as far as the PLC can tell).
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Kill the daemon and start it again on the same address. Binding may
    /// briefly fail while the old socket closes, so it is retried.
    pub fn restart(&mut self) -> Result<(), SpawnError> {
        self.kill();
        let addr = self.addr;
        let mut last = None;
        for _ in 0..20 {
            match self.start(addr) {
                Ok(()) => return Ok(()),
                Err(e) => {
                    last = Some(e);
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        }
        Err(last.unwrap_or(SpawnError::NoListenLine {
            secs: 0,
            log: String::new(),
        }))
    }

    /// SIGTERM (via the `kill` utility, so no unsafe code), then wait up to
    /// `timeout` for the exit status; SIGKILL when it does not come.
    pub fn terminate(&mut self, timeout: Duration) -> Result<ExitStatus, SpawnError> {
        let Some(mut child) = self.child.take() else {
            return Err(SpawnError::Wait(std::io::Error::other(
                "the daemon is not running",
            )));
        };
        if let Ok(Some(status)) = child.try_wait() {
            return Ok(status);
        }
        let sent = Command::new("kill")
            .arg("-TERM")
            .arg(child.id().to_string())
            .status();
        match sent {
            Ok(s) if s.success() => {}
            Ok(s) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(SpawnError::Kill(std::io::Error::other(format!(
                    "kill exited with {s}"
                ))));
            }
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(SpawnError::Kill(e));
            }
        }
        let deadline = Instant::now() + timeout;
        loop {
            match child.try_wait() {
                Ok(Some(status)) => return Ok(status),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                Ok(None) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(SpawnError::StopTimeout {
                        secs: timeout.as_secs(),
                    });
                }
                Err(e) => return Err(SpawnError::Wait(e)),
            }
        }
    }
}

impl Drop for DaemonProcess {
    fn drop(&mut self) {
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_line_is_found_in_tracing_output() {
        let l = "2026-01-01T00:00:00Z  INFO crane_planner::daemon: listening on 127.0.0.1:40123 local=127.0.0.1:40123 axes=2";
        assert_eq!(
            parse_listen_line(l),
            Some("127.0.0.1:40123".parse().expect("addr"))
        );
        assert_eq!(
            parse_listen_line("listening on [::1]:502"),
            Some("[::1]:502".parse().expect("addr"))
        );
        assert_eq!(parse_listen_line("nothing here"), None);
        assert_eq!(parse_listen_line("listening on nowhere"), None);
    }

    #[test]
    fn warnings_and_errors_are_told_from_info() {
        assert!(is_warning(
            "2026-01-01T00:00:00.000Z  WARN crane_planner::control: trolley: fault 1 latched"
        ));
        assert!(is_warning(
            "2026-01-01T00:00:00Z ERROR crane_planner: bind failed"
        ));
        assert!(!is_warning(
            "2026-01-01T00:00:00Z  INFO crane_planner::daemon: listening on 127.0.0.1:1 (a WARN later)"
        ));
    }
}
