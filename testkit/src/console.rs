//! Shared by the console tests: the real daemon as a child process with its
//! Modbus and console ports read from its log, crane-sim runs, and a minimal
//! HTTP/1.1 client (one request per connection) that can send any method.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::sim::scenario;
use crate::Bin;

/// `crane-sim commission` for a scenario: the daemon config for its plant.
pub fn commissioned_config(bin: Bin, dir: &Path, name: &str) -> PathBuf {
    let out = dir.join("crane.toml");
    let status = Command::new(bin.sim())
        .args(["commission", "--scenario"])
        .arg(scenario(name))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .expect("run crane-sim commission");
    assert!(status.success(), "crane-sim commission failed");
    out
}

/// The daemon with its console, as a child process; stopped (SIGTERM, then
/// killed) on drop.
pub struct Daemon {
    child: Child,
    /// Where its Modbus server listens (from its log).
    pub modbus: SocketAddr,
    /// Where its console listens (from its log).
    pub http: SocketAddr,
    log: Arc<Mutex<VecDeque<String>>>,
}

impl Daemon {
    /// `crane-planner run --listen 127.0.0.1:0 --http 127.0.0.1:0 [--config]`.
    pub fn start(bin: Bin, config: Option<&Path>) -> Daemon {
        let mut cmd = Command::new(bin);
        cmd.args(["run", "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"]);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let mut child = cmd
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start crane-planner");
        let stderr = child.stderr.take().expect("stderr");
        let log = Arc::new(Mutex::new(VecDeque::new()));
        let (tx, rx) = mpsc::channel();
        {
            let log = log.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    let _ = tx.send(line.clone());
                    if let Ok(mut l) = log.lock() {
                        if l.len() >= 200 {
                            l.pop_front();
                        }
                        l.push_back(line);
                    }
                }
            });
        }
        let (mut modbus, mut http) = (None, None);
        while modbus.is_none() || http.is_none() {
            let line = rx
                .recv_timeout(Duration::from_secs(20))
                .expect("daemon did not log its addresses");
            if modbus.is_none() {
                modbus = after(&line, "listening on ", &[' ']);
            }
            if http.is_none() {
                http = after(&line, "console at http://", &['/']);
            }
        }
        Daemon {
            child,
            modbus: modbus.unwrap_or_else(|| unreachable!()),
            http: http.unwrap_or_else(|| unreachable!()),
            log,
        }
    }

    /// The last 200 lines of its log.
    pub fn log(&self) -> String {
        self.log
            .lock()
            .map(|l| l.iter().cloned().collect::<Vec<_>>().join("\n"))
            .unwrap_or_default()
    }

    /// `GET path` on its console: (status, body).
    pub fn get(&self, path: &str) -> (u16, String) {
        request(self.http, "GET", path)
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        for _ in 0..100 {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn after(line: &str, marker: &str, end: &[char]) -> Option<SocketAddr> {
    let rest = line.split(marker).nth(1)?;
    let token: String = rest.chars().take_while(|c| !end.contains(c)).collect();
    token.trim().parse().ok()
}

/// One HTTP/1.1 request on its own connection: (status, body).
pub fn request(addr: SocketAddr, method: &str, path: &str) -> (u16, String) {
    try_request(addr, method, path).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

/// [`request`], with a failed connection or a reply without a status line as an error.
pub fn try_request(addr: SocketAddr, method: &str, path: &str) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: 0\r\n\r\n"
    )?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    let text = String::from_utf8_lossy(&raw).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("no status line in {head:?}")))?;
    // The console answers with Content-Length (never chunked) for these bodies.
    Ok((status, body.to_string()))
}
