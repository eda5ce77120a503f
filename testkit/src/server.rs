//! Shared helpers for the loopback server tests: an in-memory bank, a server
//! started on 127.0.0.1:0, and raw-frame I/O with timeouts.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crane_core::config::ServerConfig;
use crane_core::registers::{RegisterBank, RequestError};
use crane_planner::server::{serve, ServerStats};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// Registers 0..100; 90..100 are "controller" registers (writes → 02).
pub struct MemBank(pub Mutex<Vec<u16>>);

/// Registers in a [`MemBank`].
pub const MAP_LEN: u16 = 100;
/// The first of a [`MemBank`]'s read-only ("controller") registers.
pub const CONTROLLER_FROM: u16 = 90;

fn range(address: u16, quantity: usize) -> Result<std::ops::Range<usize>, RequestError> {
    let start = usize::from(address);
    let end = start + quantity;
    if quantity == 0 || end > usize::from(MAP_LEN) {
        return Err(RequestError::IllegalDataAddress);
    }
    Ok(start..end)
}

impl RegisterBank for MemBank {
    fn read(&self, address: u16, quantity: u16) -> Result<Vec<u16>, RequestError> {
        let r = range(address, usize::from(quantity))?;
        Ok(self.0.lock().unwrap()[r].to_vec())
    }
    fn write(&self, address: u16, words: &[u16]) -> Result<(), RequestError> {
        let r = range(address, words.len())?;
        if r.end > usize::from(CONTROLLER_FROM) {
            return Err(RequestError::IllegalDataAddress);
        }
        self.0.lock().unwrap()[r].copy_from_slice(words);
        Ok(())
    }
}

impl MemBank {
    /// The register at `address`.
    pub fn get(&self, address: u16) -> u16 {
        self.0.lock().unwrap()[usize::from(address)]
    }
}

/// 127.0.0.1:0; clients 127.0.0.0/8, writers 127.0.0.1 only; 8 connections,
/// one reserved for writers; units 0, 1, 255; 60 s idle timeout.
pub fn config() -> ServerConfig {
    ServerConfig {
        listen: Some("127.0.0.1:0".parse().unwrap()),
        clients: vec!["127.0.0.0/8".parse().unwrap()],
        writers: vec!["127.0.0.1/32".parse().unwrap()],
        max_connections: 8,
        idle_timeout: Duration::from_secs(60),
        unit_ids: vec![0, 1, 255],
        reserved_for_writers: 1,
        tls: None,
    }
}

/// The server on a fresh [`MemBank`] (each register holds its own address).
pub struct TestServer {
    pub addr: SocketAddr,
    pub stats: Arc<ServerStats>,
    pub bank: Arc<MemBank>,
    stop: Option<oneshot::Sender<()>>,
    pub task: JoinHandle<std::io::Result<()>>,
}

impl TestServer {
    /// Bind and serve `cfg` on a task of the current runtime.
    pub async fn start(cfg: ServerConfig) -> Self {
        let bank = Arc::new(MemBank(Mutex::new((0..MAP_LEN).collect())));
        let (addr, stats, stop, task) = spawn_server(cfg, bank.clone()).await;
        Self {
            addr,
            stats,
            bank,
            stop: Some(stop),
            task,
        }
    }

    /// A server on `cfg` and one client connection to it.
    pub async fn connected(cfg: ServerConfig) -> (Self, TcpStream) {
        let srv = Self::start(cfg).await;
        let s = TcpStream::connect(srv.addr).await.unwrap();
        (srv, s)
    }

    /// A server on `cfg` and a tokio-modbus client of it for `unit`.
    pub async fn with_modbus_client(
        cfg: ServerConfig,
        unit: tokio_modbus::Slave,
    ) -> (Self, tokio_modbus::client::Context) {
        let srv = Self::start(cfg).await;
        let ctx = tokio_modbus::client::tcp::connect_slave(srv.addr, unit)
            .await
            .unwrap();
        (srv, ctx)
    }

    /// Stop it and return what `serve` returned (within 5 s).
    pub async fn shutdown(mut self) -> std::io::Result<()> {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        tokio::time::timeout(Duration::from_secs(5), &mut self.task)
            .await
            .expect("server did not shut down")
            .expect("server task panicked")
    }
}

/// Bind 127.0.0.1:0 and run `serve` on `bank` until the sender fires.
pub async fn spawn_server(
    cfg: ServerConfig,
    bank: Arc<dyn RegisterBank>,
) -> (
    SocketAddr,
    Arc<ServerStats>,
    oneshot::Sender<()>,
    JoinHandle<std::io::Result<()>>,
) {
    let listener = tokio::net::TcpListener::bind(cfg.listen.expect("a plain listener"))
        .await
        .unwrap();
    let addr = listener.local_addr().unwrap();
    let stats = Arc::new(ServerStats::default());
    let (tx, rx) = oneshot::channel::<()>();
    let shutdown = async move {
        let _ = rx.await;
    };
    let task = tokio::spawn(serve(listener, cfg, bank, Arc::clone(&stats), shutdown));
    (addr, stats, tx, task)
}

/// How long a reply may take.
pub const TIMEOUT: Duration = Duration::from_secs(3);

/// Connect from a given loopback source address (e.g. 127.0.0.2).
pub async fn connect_from(src: [u8; 4], addr: SocketAddr) -> TcpStream {
    let sock = TcpSocket::new_v4().unwrap();
    sock.bind(SocketAddr::from((src, 0))).unwrap();
    sock.connect(addr).await.unwrap()
}

/// One ADU with the given header fields and PDU.
pub fn adu(tid: u16, unit: u8, pdu: &[u8]) -> Vec<u8> {
    let mut v = tid.to_be_bytes().to_vec();
    v.extend_from_slice(&[0, 0]);
    v.extend_from_slice(&u16::try_from(pdu.len() + 1).unwrap().to_be_bytes());
    v.push(unit);
    v.extend_from_slice(pdu);
    v
}

/// Read one response ADU (header + PDU), failing the test after [`TIMEOUT`].
pub async fn read_adu(s: &mut TcpStream) -> Vec<u8> {
    tokio::time::timeout(TIMEOUT, async {
        let mut head = [0u8; 7];
        s.read_exact(&mut head).await.expect("response header");
        let len = usize::from(u16::from_be_bytes([head[4], head[5]]));
        let mut v = head.to_vec();
        v.resize(6 + len, 0);
        s.read_exact(&mut v[7..]).await.expect("response pdu");
        v
    })
    .await
    .expect("no response in time")
}

/// Send a request and return the response PDU.
pub async fn request(s: &mut TcpStream, tid: u16, unit: u8, pdu: &[u8]) -> Vec<u8> {
    s.write_all(&adu(tid, unit, pdu)).await.unwrap();
    let r = read_adu(s).await;
    assert_eq!(
        u16::from_be_bytes([r[0], r[1]]),
        tid,
        "transaction id echoed"
    );
    assert_eq!(r[6], unit, "unit id echoed");
    r[7..].to_vec()
}

/// FC3 of one register at `address` over `s` answers `value` (the bank of a fresh
/// [`TestServer`] holds each address's own number).
pub async fn assert_reads(s: &mut TcpStream, tid: u16, unit: u8, address: u16, value: u16) {
    let [hi, lo] = value.to_be_bytes();
    assert_eq!(
        request(s, tid, unit, &read_pdu(address, 1)).await,
        [3, 2, hi, lo],
        "FC3 of register {address}"
    );
}

/// FC3 PDU.
pub fn read_pdu(address: u16, quantity: u16) -> Vec<u8> {
    let mut v = vec![0x03];
    v.extend_from_slice(&address.to_be_bytes());
    v.extend_from_slice(&quantity.to_be_bytes());
    v
}

/// Whether the server closes the connection within `within` (EOF or reset).
pub async fn closed_within(s: &mut TcpStream, within: Duration) -> bool {
    let mut buf = [0u8; 256];
    let deadline = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => continue, // drain anything the server still sent
        }
    }
}
