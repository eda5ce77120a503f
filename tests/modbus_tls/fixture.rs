//! What every test here shares: a PKI and a config with `[server.tls]`, a TLS
//! session to the daemon, the request PDUs and the daemon's log.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crane_testkit::daemon::{self, Daemon};
use crane_testkit::server::read_pdu;
use crane_testkit::tls::{self, Ca, Issued};
use tokio::net::TcpStream;
use tokio_rustls::client::TlsStream;
use tokio_rustls::rustls;

/// This build's daemon (and crane-sim beside it).
pub const BIN: crane_testkit::Bin = crane_testkit::bin!();
/// The unit id an S7 MB_CLIENT sends.
pub const UNIT: u8 = 255;

/// `[server]` keys: every loopback address may connect, only the PLC's
/// 127.0.0.2 may write.
pub const PLC_AT_127_0_0_2: &str = "clients = [\"127.0.0.0/8\"]\nwriters = [\"127.0.0.2/32\"]\n";

/// A TLS session to the daemon.
pub type Session = TlsStream<TcpStream>;

/// A PKI and a config with `[server.tls]` in a temporary directory.
pub struct Fixture {
    pub dir: tempfile::TempDir,
    pub ca: Ca,
    pub ca_path: PathBuf,
    pub server: Issued,
    pub config: PathBuf,
}

impl Fixture {
    /// `tls_extra`: more `[server.tls]` keys; `toml`: more config before it.
    pub fn new(toml: &str, tls_extra: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let ca = Ca::new("crane test CA");
        let ca_path = ca.write(dir.path(), "ca.pem");
        let server = ca.server(dir.path(), "server");
        let text = format!(
            "{toml}\n{}",
            tls::server_tls_toml(&server, &ca_path, tls_extra)
        );
        let config = daemon::config_file(&dir, &text);
        Self {
            dir,
            ca,
            ca_path,
            server,
            config,
        }
    }

    /// A fixture with these `[server]` keys (and `[server.tls]` ones), and
    /// its daemon [started](Self::start).
    pub fn started(server: &str, tls_extra: &str) -> (Self, Daemon, SocketAddr) {
        let fx = Self::new(&format!("[server]\n{server}"), tls_extra);
        let (d, addr) = fx.start(&[]);
        (fx, d, addr)
    }

    /// A client certificate of this CA with `role` (none: no role extension).
    pub fn client(&self, name: &str, role: Option<&str>) -> Issued {
        self.ca.client_with_role(self.dir.path(), name, role)
    }

    /// The PLC's certificate (role `plc`).
    pub fn plc(&self) -> Issued {
        self.client("plc", Some("plc"))
    }

    /// A SCADA reader's certificate (role `monitor`).
    pub fn monitor(&self) -> Issued {
        self.client("monitor", Some("monitor"))
    }

    pub fn client_config(&self, c: Option<&Issued>) -> Arc<rustls::ClientConfig> {
        tls::client_config(&[self.ca.der()], c, None)
    }

    /// A TLS session to `addr` with `c`'s certificate (the handshake must
    /// succeed).
    pub async fn session(&self, addr: SocketAddr, c: &Issued) -> Session {
        tls::connect(addr, self.client_config(Some(c)))
            .await
            .unwrap()
    }

    /// The same from loopback source address `from` (see `server.writers`).
    pub async fn session_from(&self, from: [u8; 4], addr: SocketAddr, c: &Issued) -> Session {
        let tcp = crane_testkit::server::connect_from(from, addr).await;
        tls::over(tcp, addr, self.client_config(Some(c)))
            .await
            .unwrap()
    }

    /// The daemon on this config (plain Modbus on 127.0.0.1:0 too) and its
    /// TLS address.
    pub fn start(&self, extra: &[&str]) -> (Daemon, SocketAddr) {
        let mut args = vec!["--config", self.config.to_str().unwrap()];
        args.extend_from_slice(extra);
        let d = Daemon::start(BIN, &args);
        let addr = tls::tls_addr(&d);
        (d, addr)
    }
}

/// One request on `s` that must be answered (an exception is an answer); the
/// response PDU.
pub async fn ask(s: &mut Session, tid: u16, pdu: &[u8]) -> Vec<u8> {
    tls::request(s, tid, UNIT, pdu).await.unwrap()
}

/// Whether the server refused: the handshake failed, or (TLS 1.3 sends a
/// refused client certificate's alert after the client finished) the first
/// request did.
pub async fn refused(addr: SocketAddr, config: Arc<rustls::ClientConfig>) -> bool {
    match tls::connect(addr, config).await {
        Err(_) => true,
        Ok(mut s) => tls::request(&mut s, 1, UNIT, &read_pdu(0, 1))
            .await
            .is_err(),
    }
}

pub fn fc6(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x06, a0, a1, v0, v1]
}

pub fn fc16(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x10, a0, a1, 0, 1, 2, v0, v1]
}

pub fn fc23(address: u16, value: u16) -> Vec<u8> {
    let [a0, a1] = address.to_be_bytes();
    let [v0, v1] = value.to_be_bytes();
    vec![0x17, a0, a1, 0, 1, a0, a1, 0, 1, 2, v0, v1]
}

/// The value a read of one register answered.
pub fn word(pdu: &[u8]) -> u16 {
    assert_eq!(pdu.len(), 4, "a one-register read answer: {pdu:02x?}");
    u16::from_be_bytes([pdu[2], pdu[3]])
}

/// The next log line containing `needle` within 10 s.
pub fn wait_log(d: &Daemon, needle: &str) -> String {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = d
            .stderr
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("daemon never logged {needle:?}"));
        if line.contains(needle) {
            return line;
        }
    }
}

/// `name` if it runs (`args` exits 0); `None` with a note when absent, a
/// panic under `CI`.
pub fn tool(name: &str, args: &[&str]) -> Option<String> {
    crane_testkit::tool::external(name, args, name).map(|_| name.to_string())
}

/// SIGHUP to the daemon (re-read the TLS files).
pub fn hup(pid: u32) -> std::process::ExitStatus {
    std::process::Command::new("kill")
        .args(["-HUP", &pid.to_string()])
        .status()
        .unwrap()
}
