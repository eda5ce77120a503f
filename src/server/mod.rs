//! The Modbus/TCP server shell: moves bytes between the network and a
//! [`RegisterBank`], and nothing else.
//!
//! # Shape
//! ```text
//! TcpStream ─► guard task: frame::parse_header + parse_pdu (once) ─► BankService::answer ─► RegisterBank
//!            ◄── one reply ADU, encoded in place (exceptions of its own included) ◄──┘
//! ```
//! [`serve`] accepts; [`Shared::on_connected`] decides access, displaces a
//! connection if full, sets TCP_NODELAY and keepalive and spawns one
//! [`guard`] task per connection. The guard owns the socket, cuts the stream
//! into frames, parses each header and PDU exactly once ([`frame`]: the one
//! place quantities, byte counts and lengths are checked, against
//! [`crane_core::registers::protocol`]) and hands the parsed request to
//! [`BankService::answer`], a plain synchronous function (rodbus style) that
//! checks the writer permission, calls the bank (which checks addresses) and
//! encodes the reply into the guard's reusable buffer. Frames are answered in
//! order (a Siemens MB_CLIENT has one request in flight; a client that
//! pipelines gets its replies in order, in one write per read).
//!
//! # Decode rules (they answered tokio-modbus 0.17.0's server defects, whose
//! decoder the daemon used until issue 14; the rules stay)
//! - **Coils and discrete inputs (FC1/2/5/15) are not served**: exception 01
//!   (tokio-modbus's decoder panicked on a malformed FC15).
//! - **Quantities**: FC16 1..=123, FC23 read 1..=125 / write 1..=121, FC3/4
//!   1..=125, and byte count == 2 × quantity, computed in u32 (tokio-modbus
//!   overflowed `quantity * 2` at ≥ 0x8000): exception 03.
//! - **Every frame with a valid MBAP header gets an answer**: the spec's
//!   exception (unsupported function → 01; bad quantity, byte count or PDU
//!   length → 03), and the connection stays usable. A *garbage header*
//!   (protocol id ≠ 0, or length outside 2..=254) cannot be resynchronised on
//!   a byte stream: the connection is closed and logged (rate-limited).
//! - **MBAP length capped**: the header is checked before its PDU is waited
//!   for; at most a few ADUs (4 × 260 bytes) are ever buffered per connection.
//! - **Idle/frame timeouts**: the first byte of a frame must come within
//!   `idle_timeout`, the rest within min(2 s, `idle_timeout`). Checked off the
//!   request path by one thread per server ([`sweeper`]), not by a timer per
//!   connection on the Modbus runtime.
//! - **An `accept()` error** (EMFILE, ENFILE, ENOBUFS, and the network errors
//!   Linux reports through accept) does not end [`serve`]: it logs
//!   (rate-limited), counts `accept_errors`, closes every open connection (as
//!   tokio-modbus's `serve` did; this also frees their descriptors after
//!   EMFILE; clients reconnect), backs off 100 ms and accepts again on the
//!   same listener. To keep this rare, the soft RLIMIT_NOFILE is raised to the
//!   hard limit at start ([`raise_fd_limit`], via rustix's safe API) and open
//!   sockets are bounded by `max_connections` (refused peers are closed at
//!   once).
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
//! - **Modbus/TCP Security** ([`tls`], `[server.tls]`): the TLS listener
//!   accepts and handshakes on a thread of its own (`modbus-tls`), bounded
//!   by `handshake_timeout` and by `max_connections` handshakes in flight
//!   plus `reserved_for_writers` (at least 1) for peers in `writers`; a
//!   finished session moves to the Modbus thread and is admitted by the
//!   rules above with its role deciding reader or writer (and `writers` on
//!   top). Public-key work on a reconnecting reader's handshake never runs
//!   between the PLC's requests on the Modbus thread.
//! - **No panic is reachable** from network input: the parser is pure and
//!   fuzzed; the release profile keeps unwinding, but nothing relies on it.

pub mod access;
pub mod frame;
mod guard;
mod registry;
pub mod service;
pub mod stats;
mod sweep_signal;
mod sweeper;
pub mod tls;

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};

pub use access::{Access, AccessPolicy};
pub use service::{BankService, Permission};
pub use stats::{ServerStats, StatsSnapshot};
pub use tls::TlsServer;

use crane_core::config::ServerConfig;
use crane_core::registers::RegisterBank;
use stats::{bump, RateLimit};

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
    pub(crate) deny_log: RateLimit,
    handshake_log: RateLimit,
    /// TLS handshakes in flight: at most `max_connections` ...
    handshakes: Arc<tokio::sync::Semaphore>,
    /// ... plus `reserved_for_writers` (at least 1) for peers in `writers`,
    /// so a flood of unfinished handshakes from elsewhere cannot keep the
    /// PLC's out.
    writer_handshakes: Arc<tokio::sync::Semaphore>,
}

impl Shared {
    /// The address check of `server.clients`; `None` (logged, counted) if
    /// refused.
    fn access_of(&self, peer: SocketAddr) -> Option<Access> {
        let access = self.policy.access(peer.ip());
        if access == Access::Refused {
            bump(&self.stats.connections_refused);
            if let Some(suppressed) = self.refuse_log.allow() {
                tracing::warn!(%peer, suppressed, "connection refused: peer not in server.clients");
            }
            return None;
        }
        Some(access)
    }

    /// A new plain TCP connection: decide access, displace a connection if
    /// full, set the socket options and start its [`guard`] task (or drop it).
    fn on_connected(self: &Arc<Self>, stream: TcpStream, peer: SocketAddr) {
        let Some(access) = self.access_of(peer) else {
            return;
        };
        configure_socket(&stream, peer);
        let permission = if access == Access::ReadWrite {
            Permission::ReadWrite
        } else {
            Permission::ReadOnly
        };
        self.admit(stream, peer, permission, None);
    }

    /// A new TCP connection on the TLS listener (on the `modbus-tls`
    /// thread): the address check, then the handshake on a task of its own
    /// (bounded in time and in number), then the session goes to the Modbus
    /// thread (`handed`) to be admitted as a writer or reader by its role.
    fn on_tls_connected(
        self: &Arc<Self>,
        stream: TcpStream,
        peer: SocketAddr,
        tls: &Arc<TlsServer>,
        handed: &tokio::sync::mpsc::UnboundedSender<tls::Handshaken>,
    ) {
        let Some(access) = self.access_of(peer) else {
            return;
        };
        let permit = Arc::clone(&self.handshakes)
            .try_acquire_owned()
            .or_else(|_| {
                if access == Access::ReadWrite {
                    Arc::clone(&self.writer_handshakes).try_acquire_owned()
                } else {
                    Err(tokio::sync::TryAcquireError::NoPermits)
                }
            });
        let Ok(permit) = permit else {
            bump(&self.stats.connections_refused);
            if let Some(suppressed) = self.refuse_log.allow() {
                tracing::warn!(%peer, suppressed, "connection refused: too many TLS handshakes in flight (server.max_connections)");
            }
            return;
        };
        configure_socket(&stream, peer);
        let shared = Arc::clone(self);
        let tls = Arc::clone(tls);
        let handed = handed.clone();
        let acceptor = tls.acceptor();
        tokio::spawn(async move {
            let limit = tls.handshake_timeout();
            let handshake =
                tokio::time::timeout(limit, acceptor.accept(tls::Relocatable::new(stream))).await;
            drop(permit);
            let mut session = match handshake {
                Ok(Ok(s)) => s,
                Ok(Err(e)) => {
                    bump(&shared.stats.tls_handshakes_failed);
                    if let Some(suppressed) = shared.handshake_log.allow() {
                        tracing::warn!(%peer, error = %e, suppressed, "TLS handshake failed: connection closed");
                    }
                    return;
                }
                Err(_) => {
                    bump(&shared.stats.tls_handshakes_failed);
                    bump(&shared.stats.tls_handshake_timeouts);
                    if let Some(suppressed) = shared.handshake_log.allow() {
                        tracing::warn!(%peer, timeout_ms = limit.as_millis() as u64, suppressed, "TLS handshake not finished within server.tls.handshake_timeout_ms: connection closed");
                    }
                    return;
                }
            };
            let role = tls.classify(
                session
                    .get_ref()
                    .1
                    .peer_certificates()
                    .and_then(<[_]>::first),
            );
            let permission = match (&role, access) {
                (tls::Role::Writer(_), Access::ReadWrite) => Permission::ReadWrite,
                (tls::Role::Writer(_) | tls::Role::Reader(_) | tls::Role::NoRole, _) => {
                    Permission::ReadOnly
                }
                (tls::Role::Unknown(_), _) => Permission::Nothing,
            };
            let version = session
                .get_ref()
                .1
                .protocol_version()
                .map(|v| format!("{v:?}"));
            tracing::debug!(%peer, ?role, ?version, "TLS handshake done");
            match session.get_mut().0.take() {
                Ok(tcp) => {
                    let _ = handed.send(tls::Handshaken {
                        session,
                        tcp,
                        peer,
                        permission,
                        role,
                    });
                }
                Err(e) => {
                    tracing::warn!(%peer, error = %e, "TLS session could not be handed over: closed")
                }
            }
        });
    }

    /// A finished TLS session, on the Modbus thread: its socket registered
    /// here, then admitted like any connection.
    fn on_handshaken(self: &Arc<Self>, h: tls::Handshaken) {
        let tls::Handshaken {
            mut session,
            tcp,
            peer,
            permission,
            role,
        } = h;
        match session.get_mut().0.put(tcp) {
            Ok(()) => self.admit(session, peer, permission, Some(role)),
            Err(e) => {
                tracing::warn!(%peer, error = %e, "TLS session could not be registered: closed")
            }
        }
    }

    /// Register a connection (displacing one if full) and start its guard.
    fn admit<S: guard::ModbusStream>(
        self: &Arc<Self>,
        stream: S,
        peer: SocketAddr,
        permission: Permission,
        role: Option<tls::Role>,
    ) {
        let writer = permission == Permission::ReadWrite;
        let Some((conn, displaced)) = self.registry.admit(peer, writer, self.limits) else {
            bump(&self.stats.connections_refused);
            if let Some(suppressed) = self.refuse_log.allow() {
                tracing::warn!(%peer, suppressed, "connection refused: server full of writers (server.max_connections)");
            }
            return;
        };
        if let Some(old) = displaced {
            bump(&self.stats.connections_displaced);
            if let Some(suppressed) = self.displace_log.allow() {
                tracing::info!(peer = %old, by = %peer, writer, suppressed, "server full: closing the least recently active reader (or writer, if only writers are open)");
            }
        }
        bump(&self.stats.connections_accepted);
        // Every writer's connection is logged; readers' at most once per 10 s
        // (a reader flood must not become a log flood).
        let role_label = role.as_ref().map(|r| r.label().to_string());
        if writer {
            tracing::info!(%peer, writer, role = role_label, "connection accepted");
        } else if let Some(suppressed) = self.reader_log.allow() {
            tracing::info!(%peer, writer, role = role_label, suppressed, "connection accepted");
        }
        let guard = guard::Guard {
            stream,
            service: BankService::with_permission(Arc::clone(&self.bank), permission),
            peer,
            conn,
            shared: Arc::clone(self),
            role,
        };
        tokio::spawn(guard.run());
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
    serve_all(Some(listener), None, cfg, bank, stats, shutdown).await
}

/// The listener of Modbus/TCP Security and its TLS state.
pub struct TlsListener {
    pub listener: TcpListener,
    pub tls: Arc<TlsServer>,
}

/// [`serve`] on the plain listener, the TLS one, or both: one table of
/// connections, so `max_connections`, the writers' reserve and displacement
/// span both (a reader on either never displaces the PLC on either).
pub async fn serve_all(
    plain: Option<TcpListener>,
    tls: Option<TlsListener>,
    cfg: ServerConfig,
    bank: Arc<dyn RegisterBank>,
    stats: Arc<ServerStats>,
    shutdown: impl Future<Output = ()> + Send + Sync + 'static,
) -> io::Result<()> {
    let nofile = raise_fd_limit();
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
        deny_log: RateLimit::new(LOG_INTERVAL),
        handshake_log: RateLimit::new(LOG_INTERVAL),
        handshakes: Arc::new(tokio::sync::Semaphore::new(cfg.max_connections.max(1))),
        writer_handshakes: Arc::new(tokio::sync::Semaphore::new(cfg.reserved_for_writers.max(1))),
    });
    sweeper::spawn(&shared.registry)?;
    if let Some(l) = &plain {
        tracing::info!(local = %l.local_addr()?, ?nofile, "Modbus/TCP server listening");
    }
    if let Some(t) = &tls {
        tracing::info!(local = %t.listener.local_addr()?, ?nofile, "Modbus/TCP Security (TLS) server listening");
    }
    let plain_loop = async {
        match &plain {
            Some(l) => {
                accept_loop(&shared, l, |stream, peer| shared.on_connected(stream, peer)).await
            }
            None => std::future::pending().await,
        }
    };
    // The TLS listener and its handshakes on a thread of their own; finished
    // sessions come back here.
    let (handed_tx, mut handed_rx) = tokio::sync::mpsc::unbounded_channel::<tls::Handshaken>();
    let (stop_tls_tx, stop_tls_rx) = tokio::sync::oneshot::channel::<()>();
    if let Some(t) = tls {
        spawn_tls_thread(t, Arc::clone(&shared), handed_tx, stop_tls_rx)?;
    }
    let handed_loop = async {
        while let Some(h) = handed_rx.recv().await {
            shared.on_handshaken(h);
        }
        std::future::pending::<()>().await;
    };
    tokio::select! {
        () = plain_loop => {}
        () = handed_loop => {}
        () = shutdown => tracing::info!("Modbus/TCP server shutting down"),
    }
    let _ = stop_tls_tx.send(());
    shared.registry.close_all();
    shared.registry.wait_empty(SHUTDOWN_GRACE).await;
    shared.registry.stop_sweeper();
    Ok(())
}

/// The `modbus-tls` thread: the TLS listener's accept loop and every
/// handshake, on a current-thread runtime of its own, until `stop`.
fn spawn_tls_thread(
    t: TlsListener,
    shared: Arc<Shared>,
    handed: tokio::sync::mpsc::UnboundedSender<tls::Handshaken>,
    stop: tokio::sync::oneshot::Receiver<()>,
) -> io::Result<()> {
    let listener = t.listener.into_std()?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    std::thread::Builder::new()
        .name("modbus-tls".into())
        .spawn(move || {
            rt.block_on(async move {
                let listener = match TcpListener::from_std(listener) {
                    Ok(l) => l,
                    Err(e) => {
                        tracing::error!(error = %e, "TLS listener lost: Modbus/TCP Security not served");
                        return;
                    }
                };
                let accept = accept_loop(&shared, &listener, |stream, peer| {
                    shared.on_tls_connected(stream, peer, &t.tls, &handed);
                });
                tokio::select! {
                    () = accept => {}
                    _ = stop => {}
                }
            });
        })?;
    Ok(())
}

/// Accept on `listener` for ever; an `accept()` error is survived (see the
/// module docs).
async fn accept_loop(
    shared: &Arc<Shared>,
    listener: &TcpListener,
    on_connected: impl Fn(TcpStream, SocketAddr),
) {
    loop {
        match listener.accept().await {
            Ok((stream, peer)) => on_connected(stream, peer),
            Err(e) => {
                bump(&shared.stats.accept_errors);
                if let Some(suppressed) = shared.accept_log.allow() {
                    tracing::error!(error = %e, suppressed, "accept failed: open connections closed, listener restarts");
                }
                // As tokio-modbus's server did (its `serve` cancelled every
                // connection task when accept failed): close them all,
                // which also frees their descriptors after EMFILE.
                shared.registry.close_all();
                tokio::time::sleep(ACCEPT_BACKOFF).await;
            }
        }
    }
}
