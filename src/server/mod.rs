//! The Modbus/TCP server shell: moves bytes between the network and a
//! [`RegisterBank`], and nothing else.
//!
//! # Shape
//! ```text
//! TcpStream ─► guard task ──(one valid frame)──► duplex ─► tokio-modbus ─► BankService ─► RegisterBank
//!            ◄── exception replies of its own ◄── one response frame ◄──┘
//! ```
//! [`tokio_modbus::server::tcp::Server`] accepts; its `on_connected` hook
//! ([`Shared::on_connected`]) decides access, displaces a connection if full,
//! sets TCP_NODELAY and keepalive, and hands tokio-modbus one end of a
//! [`tokio::io::duplex`]. A [`guard`] task owns the real socket and passes
//! tokio-modbus only frames that [`frame::parse_pdu`] accepted, one at a time,
//! in order (a Siemens MB_CLIENT has one request in flight). [`BankService`]
//! calls the synchronous bank inside `std::future::ready` (rodbus style).
//!
//! # Why the guard: tokio-modbus 0.17.0 server defects, and what is done
//! - **Malformed FC15 panics its decoder** (quantity > 8 × byte count): coils
//!   and discrete inputs (FC1/2/5/15) are not served; the guard answers
//!   exception 01 itself, so that decoder never runs.
//! - **FC16/FC23 quantity ≥ 0x8000 overflows `quantity * 2`**: the guard checks
//!   quantities (FC16 1..=123, FC23 read 1..=125 / write 1..=121, FC3/4
//!   1..=125) and byte count == 2 × quantity in u32, answering exception 03.
//! - **Every decode error closes the connection without a reply**: any frame
//!   with a valid MBAP header gets the spec's exception from the guard
//!   (unsupported function → 01; bad quantity, byte count or PDU length → 03),
//!   and the connection stays usable. A *garbage header* (protocol id ≠ 0, or
//!   length outside 2..=254) cannot be resynchronised on a byte stream: the
//!   connection is closed and logged (rate-limited).
//! - **MBAP length not capped (~64 KiB buffered)**: the header is checked
//!   before any PDU byte is read; at most 7 + 253 bytes are ever buffered.
//! - **No idle/read timeout**: the first byte of a frame must come within
//!   `idle_timeout`, the rest within min(2 s, `idle_timeout`).
//! - **Any `accept()` error ends `serve()`** (EMFILE, ENFILE, ENOBUFS, and the
//!   network errors Linux reports through accept): [`serve`] runs
//!   `Server::serve` in a loop, logs (rate-limited), counts
//!   `accept_errors`, backs off 100 ms and serves again on the same listener.
//!   Because tokio-modbus cancels its per-connection tasks when `serve`
//!   returns, a restart closes every open connection (each guard sees its
//!   duplex close and logs "listener restarted"); clients reconnect. To keep
//!   this rare, the soft RLIMIT_NOFILE is raised to the hard limit at start
//!   ([`raise_fd_limit`], via rustix's safe API) and open sockets are bounded
//!   by `max_connections` (refused peers are closed at once).
//!   `Server::serve_until` is not used for shutdown because it consumes the
//!   server (and its listener), so it could not be restarted without
//!   duplicating the listener fd — the very thing EMFILE forbids; `serve`
//!   does the same `select!` against the shutdown future around the loop.
//!
//! # Other decisions
//! - **Unit ids not in `unit_ids`** answer exception 0x0B (gateway target
//!   device failed to respond): the client learns at once instead of timing
//!   out, and the reply is what a gateway gives for an absent device.
//! - **FC22 (mask write)** is not served (exception 01): the bank has no
//!   atomic read-modify-write, and a torn one could mix two clients' writes.
//! - **Writers**: a write (FC6/16/23) from a peer outside `writers` answers
//!   exception 01 from [`BankService`] and never reaches the bank.
//! - **Full server** ([`access::admission`]): a connection that may only
//!   read never displaces a writer (the PLC): readers hold at most
//!   `max_connections - reserved_for_writers` slots and, when those are
//!   full, a new reader displaces the least recently active *reader*; with
//!   every slot a writer's it is closed at once (counted as refused). A new
//!   writer takes a free slot, else displaces the least recently active
//!   reader, else (only writers open) the least recently active writer, so a
//!   rebooted PLC always gets back in past its own half-open predecessor;
//!   TCP keepalive also reaps such half-open sockets. A reader flood
//!   therefore costs the PLC neither its link nor a heartbeat.
//! - **No panic is reachable** from network input: the parser is pure and
//!   fuzzed; the release profile keeps unwinding, but nothing relies on it.

pub mod access;
pub mod frame;
mod guard;
mod registry;
pub mod service;
pub mod stats;

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio_modbus::server::tcp::Server;

pub use access::{Access, AccessPolicy};
pub use service::BankService;
pub use stats::{ServerStats, StatsSnapshot};

use crate::config::ServerConfig;
use crate::registers::RegisterBank;
use stats::{bump, RateLimit};

/// In-memory buffer between a guard and tokio-modbus: larger than one
/// request plus one response, so neither side ever waits on the other's reads.
const DUPLEX_BUF: usize = 2 * (frame::MBAP_HEADER_LEN + frame::MAX_PDU_LEN);
/// Pause before serving again after an `accept()` error (EMFILE would spin).
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);
/// At most one log line per category per interval.
const LOG_INTERVAL: Duration = Duration::from_secs(10);
/// How long shutdown waits for connection tasks to finish.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);
/// TCP keepalive: first probe after this much silence.
const KEEPALIVE_TIME: Duration = Duration::from_secs(10);

/// State shared by the accept hook and every connection task.
pub(crate) struct Shared {
    policy: AccessPolicy,
    limits: registry::Limits,
    pub(crate) idle_timeout: Duration,
    pub(crate) unit_ids: Vec<u8>,
    bank: Arc<dyn RegisterBank>,
    pub(crate) stats: Arc<ServerStats>,
    registry: Arc<registry::Registry>,
    pub(crate) reject_log: RateLimit,
    refuse_log: RateLimit,
    displace_log: RateLimit,
    reader_log: RateLimit,
    accept_log: RateLimit,
}

impl Shared {
    /// tokio-modbus's `on_connected`: never returns `Err` (that would end
    /// `serve`); `None` closes the stream.
    fn on_connected(
        self: &Arc<Self>,
        stream: TcpStream,
        peer: SocketAddr,
    ) -> Option<(BankService, tokio::io::DuplexStream)> {
        let access = self.policy.access(peer.ip());
        if access == Access::Refused {
            bump(&self.stats.connections_refused);
            if let Some(suppressed) = self.refuse_log.allow() {
                tracing::warn!(%peer, suppressed, "connection refused: peer not in server.clients");
            }
            return None;
        }
        let writer = access == Access::ReadWrite;
        let Some((conn, displaced)) = self.registry.admit(peer, writer, self.limits) else {
            bump(&self.stats.connections_refused);
            if let Some(suppressed) = self.refuse_log.allow() {
                tracing::warn!(%peer, suppressed, "connection refused: server full of writers (server.max_connections)");
            }
            return None;
        };
        configure_socket(&stream, peer);
        if let Some(old) = displaced {
            bump(&self.stats.connections_displaced);
            if let Some(suppressed) = self.displace_log.allow() {
                tracing::info!(peer = %old, by = %peer, writer, suppressed, "server full: closing the least recently active reader (or writer, if only writers are open)");
            }
        }
        bump(&self.stats.connections_accepted);
        // Every writer's connection is logged; readers' at most once per 10 s
        // (a reader flood must not become a log flood).
        if writer {
            tracing::info!(%peer, writer, "connection accepted");
        } else if let Some(suppressed) = self.reader_log.allow() {
            tracing::info!(%peer, writer, suppressed, "connection accepted");
        }
        let (guard_end, modbus_end) = tokio::io::duplex(DUPLEX_BUF);
        let guard = guard::Guard {
            stream,
            modbus: guard_end,
            peer,
            conn,
            shared: Arc::clone(self),
        };
        tokio::spawn(guard.run());
        Some((BankService::new(Arc::clone(&self.bank), writer), modbus_end))
    }
}

/// TCP_NODELAY (one small frame each way per request) and keepalive (reaps
/// half-open connections of a PLC that rebooted). Failures are only logged.
fn configure_socket(stream: &TcpStream, peer: SocketAddr) {
    let sock = socket2::SockRef::from(stream);
    let keepalive = socket2::TcpKeepalive::new().with_time(KEEPALIVE_TIME);
    #[cfg(any(target_os = "linux", target_os = "macos", target_os = "freebsd"))]
    let keepalive = keepalive
        .with_interval(Duration::from_secs(5))
        .with_retries(3);
    if let Err(e) = sock
        .set_tcp_nodelay(true)
        .and_then(|()| sock.set_tcp_keepalive(&keepalive))
    {
        tracing::debug!(%peer, error = %e, "could not set TCP options");
    }
}

/// Raise the soft open-file limit to the hard limit, so `accept()` does not
/// hit EMFILE early (see the module docs). Returns the soft limit now in force
/// (`None` = unlimited or unknown). Idempotent.
pub fn raise_fd_limit() -> Option<u64> {
    #[cfg(unix)]
    {
        use rustix::process::{getrlimit, setrlimit, Resource, Rlimit};
        let lim = getrlimit(Resource::Nofile);
        if let (Some(current), Some(maximum)) = (lim.current, lim.maximum) {
            if current < maximum {
                let raised = Rlimit {
                    current: Some(maximum),
                    maximum: Some(maximum),
                };
                match setrlimit(Resource::Nofile, raised) {
                    Ok(()) => return Some(maximum),
                    Err(e) => tracing::debug!(error = %e, "could not raise RLIMIT_NOFILE"),
                }
            }
        }
        lim.current
    }
    #[cfg(not(unix))]
    None
}

/// Serve Modbus/TCP on `listener` until `shutdown` completes, then close every
/// connection (waiting up to 2 s for their tasks). Returns `Ok(())` after
/// shutdown; accept errors are survived, not returned.
pub async fn serve(
    listener: TcpListener,
    cfg: ServerConfig,
    bank: Arc<dyn RegisterBank>,
    stats: Arc<ServerStats>,
    shutdown: impl Future<Output = ()> + Send + Sync + 'static,
) -> io::Result<()> {
    let nofile = raise_fd_limit();
    let local = listener.local_addr()?;
    let shared = Arc::new(Shared {
        policy: AccessPolicy::new(cfg.clients, cfg.writers),
        limits: registry::Limits {
            max: cfg.max_connections,
            reserved_for_writers: cfg.reserved_for_writers,
        },
        idle_timeout: cfg.idle_timeout,
        unit_ids: cfg.unit_ids,
        bank,
        registry: Arc::new(registry::Registry::new(Arc::clone(&stats))),
        stats,
        reject_log: RateLimit::new(LOG_INTERVAL),
        refuse_log: RateLimit::new(LOG_INTERVAL),
        displace_log: RateLimit::new(LOG_INTERVAL),
        reader_log: RateLimit::new(LOG_INTERVAL),
        accept_log: RateLimit::new(LOG_INTERVAL),
    });
    tracing::info!(%local, ?nofile, "Modbus/TCP server listening");
    let server = Server::new(listener);
    let on_connected = |stream, peer| {
        let shared = Arc::clone(&shared);
        async move { Ok(shared.on_connected(stream, peer)) }
    };
    let on_process_error =
        |e: io::Error| tracing::debug!(error = %e, "tokio-modbus connection task ended");
    let accept_loop = async {
        loop {
            let result = server.serve(&on_connected, on_process_error).await;
            bump(&shared.stats.accept_errors);
            if let Some(suppressed) = shared.accept_log.allow() {
                let error = result.err().map(|e| e.to_string()).unwrap_or_default();
                tracing::error!(%error, suppressed, "accept failed: open connections closed, listener restarts");
            }
            tokio::time::sleep(ACCEPT_BACKOFF).await;
        }
    };
    tokio::select! {
        () = accept_loop => {}
        () = shutdown => tracing::info!("Modbus/TCP server shutting down"),
    }
    shared.registry.close_all();
    shared.registry.wait_empty(SHUTDOWN_GRACE).await;
    Ok(())
}
