//! Shared by the console tests: the real daemon as a child process with its
//! Modbus and console ports read from its log, crane-sim runs, and a minimal
//! HTTP/1.1 client (one request per connection) that can send any method.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use crate::log::addr_after;
use crate::sim::scenario;
use crate::Bin;

/// `crane-sim commission` for a scenario: the daemon config for its plant.
pub fn commissioned_config(bin: Bin, dir: &Path, name: &str) -> PathBuf {
    let out = dir.join("crane.toml");
    commission(bin, &scenario(name), &out);
    out
}

/// `crane-sim commission --scenario <scenario> --out <out>`: writes the daemon
/// config for the scenario file's plant to `out`.
pub fn commission(bin: Bin, scenario: &Path, out: &Path) {
    let status = Command::new(bin.sim())
        .args(["commission", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .status()
        .expect("run crane-sim commission");
    assert!(status.success(), "crane-sim commission failed");
}

/// The daemon with its console, as a child process; stopped (SIGTERM, then
/// killed) on drop.
pub struct Daemon {
    child: Child,
    /// Where its Modbus server listens (from its log).
    pub modbus: SocketAddr,
    /// Where its console listens (from its log).
    pub http: SocketAddr,
    log: crate::log::Kept,
}

impl Daemon {
    /// `crane-planner run --listen 127.0.0.1:0 --http 127.0.0.1:0 [--config]`.
    pub fn start(bin: Bin, config: Option<&Path>) -> Daemon {
        let mut cmd = Command::new(bin);
        cmd.args(["run", "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"]);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let (child, log, rx) = crate::log::spawn_kept(&mut cmd, Some(200));
        let (mut modbus, mut http) = (None, None);
        while modbus.is_none() || http.is_none() {
            let line = rx
                .recv_timeout(Duration::from_secs(20))
                .expect("daemon did not log its addresses");
            if modbus.is_none() {
                modbus = addr_after(&line, "listening on ", &[' ']);
            }
            if http.is_none() {
                http = addr_after(&line, "console at http://", &['/']);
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

/// One HTTP/1.1 request on its own connection: (status, body).
pub fn request(addr: SocketAddr, method: &str, path: &str) -> (u16, String) {
    try_request(addr, method, path).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

/// [`request`], with a failed connection or a reply without a status line as an error.
pub fn try_request(addr: SocketAddr, method: &str, path: &str) -> std::io::Result<(u16, String)> {
    // The console answers with Content-Length (never chunked) for these bodies.
    exchange(
        addr,
        &format!(
            "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: 0\r\n\r\n"
        ),
    )
}

/// `GET path` as HTTP/1.0, so that a server written in Go (Prometheus)
/// answers without chunking: (status, body).
pub fn get_http_1_0(addr: SocketAddr, path: &str) -> std::io::Result<(u16, String)> {
    exchange(
        addr,
        &format!("GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n"),
    )
}

/// Send `request` on a new connection, read to its close: (status, body).
fn exchange(addr: SocketAddr, request: &str) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    s.write_all(request.as_bytes())?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    let text = String::from_utf8_lossy(&raw).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("no status line in {head:?}")))?;
    Ok((status, body.to_string()))
}
