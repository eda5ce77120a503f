//! `crane-planner run`: wires the register image, the Modbus server, the
//! control thread, the console, signals and systemd together. Only moves data.
//!
//! Threads: `control` (the cycle), `modbus` (the Modbus server on a
//! current-thread runtime of its own), `modbus-timeouts` (its sweeper),
//! `modbus-tls` (with `[server.tls]`: the TLS listener and its handshakes;
//! finished sessions are served on `modbus`), the
//! learned-state writer, and the main runtime's (`daemon`: console, signals).
//!
//! The console (`[http] listen`) is optional for the crane: a console address
//! that cannot be bound is logged as an error and the daemon runs without it
//! (Modbus and control are unaffected); only the Modbus port is fatal.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::signal::unix::{signal, SignalKind};

use crate::control::task::{self, LoopContext, LoopSummary};
use crate::http;
use crate::server::{self, ServerStats};
use crate::systemd::Notifier;
use crane_core::config::Config;
use crane_core::registers::{RegisterMap, SharedImage};

#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Self-contained (the OS error in the message, not as a `source`): the
    /// binary prints the error chain, which would repeat it.
    #[error("cannot listen on {addr}: {error}")]
    Bind {
        addr: SocketAddr,
        error: std::io::Error,
    },
    #[error(transparent)]
    Tls(#[from] crate::server::tls::TlsError),
    #[error("signal handler: {0}")]
    Signal(std::io::Error),
    #[error("modbus server: {0}")]
    Server(std::io::Error),
    #[error("control thread: {0}")]
    Control(String),
    #[error(transparent)]
    StateDirInUse(crate::learning::lock::LockError),
}

/// Serve until SIGTERM/SIGINT, ramp every axis to standstill, then close.
pub async fn run(cfg: Config) -> Result<LoopSummary, DaemonError> {
    // Before the port: a second daemon on this state directory says so, not
    // "address in use". Held until `run` returns (the OS drops it at exit).
    let _state_lock =
        crate::learning::startup::lock_state_dir(&cfg).map_err(DaemonError::StateDirInUse)?;
    // The TLS files before any port: a bad file is a clear error at start.
    let tls_server = match &cfg.server.tls {
        Some(t) => Some(Arc::new(server::TlsServer::new(t.clone())?)),
        None => None,
    };
    let listener = match cfg.server.listen {
        Some(addr) => Some(
            TcpListener::bind(addr)
                .await
                .map_err(|error| DaemonError::Bind { addr, error })?,
        ),
        None => None,
    };
    let tls_listener = match (&cfg.server.tls, &tls_server) {
        (Some(t), Some(tls)) => {
            let addr = t.listen;
            let listener = TcpListener::bind(addr)
                .await
                .map_err(|error| DaemonError::Bind { addr, error })?;
            Some(server::TlsListener {
                listener,
                tls: Arc::clone(tls),
            })
        }
        _ => None,
    };
    let plain_local = listener
        .as_ref()
        .and_then(|l| l.local_addr().ok())
        .or(cfg.server.listen);
    let tls_local = tls_listener
        .as_ref()
        .and_then(|l| l.listener.local_addr().ok());
    // "listening on" names the plain listener, or the TLS one without it.
    let Some(local) = plain_local.or(tls_local) else {
        return Err(DaemonError::Server(std::io::Error::other(
            "neither server.listen nor server.tls.listen is set",
        )));
    };
    // Handlers before "listening on": a supervisor (or test) that signals as
    // soon as it reads that line must not hit the default action (exit).
    let mut sigterm = signal(SignalKind::terminate()).map_err(DaemonError::Signal)?;
    let mut sigint = signal(SignalKind::interrupt()).map_err(DaemonError::Signal)?;
    let mut sighup = signal(SignalKind::hangup()).map_err(DaemonError::Signal)?;
    tracing::info!(%local, axes = cfg.axes.len(), cycle_ms = cfg.control.cycle.as_millis() as u64, "listening on {local}");
    if let Some(tls) = tls_local {
        tracing::info!(%tls, "Modbus/TCP Security (TLS) on {tls}");
    }

    let image = SharedImage::new(RegisterMap::from_config(&cfg));
    let stats = Arc::new(ServerStats::default());
    let shutdown = Arc::new(AtomicBool::new(false));
    let notifier = Notifier::from_env();
    let console = bind_console(&cfg, stats.clone()).await;
    let (console, publisher) = match console {
        Some((listener, console, publisher)) => (Some((listener, console)), Some(publisher)),
        None => (None, None),
    };
    if let Some(every) = notifier.ping_every() {
        tracing::info!(
            ping_every_ms = every.as_millis() as u64,
            "systemd watchdog enabled"
        );
    }

    // Reads the learned-state file (small, once) before the control thread starts.
    let learning = crate::learning::startup::start(&cfg);
    let (state_writer, writer_handle) = match learning.writer {
        Some((w, h)) => (Some(w), Some(h)),
        None => (None, None),
    };

    let (first_tx, first_rx) = tokio::sync::oneshot::channel::<()>();
    let (done_tx, done_rx) = tokio::sync::oneshot::channel::<LoopSummary>();
    let ctx = LoopContext {
        image: image.clone(),
        connections: {
            let stats = stats.clone();
            Box::new(move || {
                stats
                    .connections
                    .load(std::sync::atomic::Ordering::Relaxed)
                    .min(u64::from(u16::MAX)) as u16
            })
        },
        shutdown: shutdown.clone(),
        on_first_cycle: Box::new(move || {
            let _ = first_tx.send(());
        }),
        notifier,
        console: publisher,
        restore: learning.restore,
        state_writer,
    };
    let loop_cfg = cfg.clone();
    let control = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || {
            let summary = task::run(&loop_cfg, ctx);
            let _ = done_tx.send(summary);
        })
        .map_err(|e| DaemonError::Control(e.to_string()))?;

    let (stop_server_tx, stop_server_rx) = tokio::sync::oneshot::channel::<()>();
    let bank: Arc<dyn crane_core::registers::RegisterBank> = image.clone();
    let server = spawn_modbus_thread(
        listener,
        tls_listener,
        cfg.server.clone(),
        bank,
        stats.clone(),
        async move {
            let _ = stop_server_rx.await;
        },
    )?;

    let (stop_console_tx, stop_console_rx) = tokio::sync::oneshot::channel::<()>();
    let console = console.map(|(listener, console)| {
        tokio::spawn(console.serve(listener, async move {
            let _ = stop_console_rx.await;
        }))
    });

    if first_rx.await.is_ok() {
        Notifier::from_env().ready(&format!("serving {local}"));
        tracing::info!("first control cycle done: ready");
    }

    let mut done_rx = done_rx;
    let mut server_done = server.done;
    // The Modbus thread's outcome when it ended before the control thread did.
    let mut served_early = None;
    let summary = loop {
        tokio::select! {
            _ = sigterm.recv() => request_stop(&shutdown, "SIGTERM"),
            _ = sigint.recv() => request_stop(&shutdown, "SIGINT"),
            served = &mut server_done, if served_early.is_none() => {
                // Without its server the PLC cannot reach the crane: stop (a
                // controlled stop) and exit with the error, so that systemd
                // restarts the daemon instead of it running unreachable.
                match &served {
                    Ok(Ok(())) => tracing::error!("Modbus server ended while running"),
                    Ok(Err(e)) => tracing::error!(error = %e, "Modbus server failed"),
                    Err(_) => tracing::error!("Modbus thread ended unexpectedly"),
                }
                request_stop(&shutdown, "Modbus server ended");
                served_early = Some(served);
            }
            _ = sighup.recv() => on_sighup(tls_server.as_deref()),
            summary = &mut done_rx => break summary.map_err(|_| DaemonError::Control("control thread ended unexpectedly".into()))?,
        }
    };
    let _ = control.join();
    // The control thread dropped its writer handle: the writer finishes what
    // was queued and ends.
    if let Some(h) = writer_handle {
        match h.join() {
            Ok(w) => tracing::info!(
                writes = w.writes,
                failures = w.failures,
                "learned-state writer stopped"
            ),
            Err(_) => tracing::error!("learned-state writer thread panicked"),
        }
    }
    let _ = stop_server_tx.send(());
    let _ = stop_console_tx.send(());
    if let Some(task) = console {
        // A browser's open connection must not hold the daemon up.
        match tokio::time::timeout(std::time::Duration::from_secs(2), task).await {
            Ok(Ok(Err(e))) => tracing::warn!("console: {e}"),
            Ok(_) => {}
            Err(_) => tracing::warn!("console: connections still open at shutdown, closed"),
        }
    }
    let ended_early = served_early.is_some();
    let served = match served_early {
        Some(served) => served,
        None => server_done.await,
    };
    match served {
        Ok(Ok(())) if !ended_early => {}
        Ok(Ok(())) => {
            return Err(DaemonError::Server(std::io::Error::other(
                "Modbus server ended while running",
            )))
        }
        Ok(Err(e)) => return Err(DaemonError::Server(e)),
        Err(_) => {
            return Err(DaemonError::Control(
                "modbus thread ended unexpectedly".into(),
            ))
        }
    }
    let _ = server.thread.join();
    tracing::info!(
        cycles = summary.cycles,
        overruns = summary.overruns,
        cycle_max_us = summary.cycle_max_us,
        late_p50_us = summary.late_p50_us,
        late_p99_us = summary.late_p99_us,
        late_max_us = summary.late_max_us,
        standstill = summary.standstill,
        "stopped"
    );
    Ok(summary)
}

/// The Modbus server's own thread and its outcome.
struct ModbusThread {
    thread: std::thread::JoinHandle<()>,
    done: tokio::sync::oneshot::Receiver<std::io::Result<()>>,
}

/// Serve Modbus on a thread of its own with a current-thread tokio runtime:
/// every connection task on one thread (no work stealing, no cross-thread
/// wake-ups per request) and no other timer on it (the console's sampler and
/// the signals stay on the main runtime).
fn spawn_modbus_thread(
    listener: Option<TcpListener>,
    tls: Option<server::TlsListener>,
    cfg: crane_core::config::ServerConfig,
    bank: Arc<dyn crane_core::registers::RegisterBank>,
    stats: Arc<ServerStats>,
    shutdown: impl std::future::Future<Output = ()> + Send + Sync + 'static,
) -> Result<ModbusThread, DaemonError> {
    // Moved to the Modbus thread's runtime as std listeners.
    let listener = listener
        .map(TcpListener::into_std)
        .transpose()
        .map_err(DaemonError::Server)?;
    let tls = tls
        .map(|t| t.listener.into_std().map(|l| (l, t.tls)))
        .transpose()
        .map_err(DaemonError::Server)?;
    let (done_tx, done) = tokio::sync::oneshot::channel();
    let thread = std::thread::Builder::new()
        .name("modbus".into())
        .spawn(move || {
            let served = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .and_then(|rt| {
                    rt.block_on(async {
                        let listener = listener.map(TcpListener::from_std).transpose()?;
                        let tls = match tls {
                            Some((l, tls)) => Some(server::TlsListener {
                                listener: TcpListener::from_std(l)?,
                                tls,
                            }),
                            None => None,
                        };
                        server::serve_all(listener, tls, cfg, bank, stats, shutdown).await
                    })
                });
            let _ = done_tx.send(served);
        })
        .map_err(DaemonError::Server)?;
    Ok(ModbusThread { thread, done })
}

/// Bind the console if enabled. Failure is logged, never fatal.
async fn bind_console(
    cfg: &Config,
    stats: Arc<ServerStats>,
) -> Option<(TcpListener, http::Console, http::publish::Publisher)> {
    let Some(addr) = cfg.http.listen else {
        tracing::info!("console disabled (http.listen = \"\")");
        return None;
    };
    match TcpListener::bind(addr).await {
        Ok(listener) => {
            let local = listener.local_addr().unwrap_or(addr);
            tracing::info!(%local, "console at http://{local}/ (read-only)");
            let (console, publisher) = http::console(cfg, stats);
            Some((listener, console, publisher))
        }
        Err(e) => {
            tracing::error!(
                %addr,
                "console disabled: cannot bind {addr}: {e}; the crane control runs without it"
            );
            None
        }
    }
}

/// SIGHUP: re-read the TLS files (new connections use them; established
/// ones keep theirs; on an error the old set stays). The rest of the config
/// is not reloaded while running.
fn on_sighup(tls: Option<&server::TlsServer>) {
    if let Some(tls) = tls {
        match tls.reload() {
            Ok(()) => tracing::info!(
                "SIGHUP: TLS certificate, key and client CA re-read; new connections use them"
            ),
            Err(e) => tracing::error!(
                error = %e,
                "SIGHUP: TLS files not reloaded, the previous certificate, key and CA stay in use"
            ),
        }
    }
    tracing::warn!(
        "SIGHUP: the rest of the configuration is not reloaded while running; \
         restart the service to apply a changed config (check it first with \
         `crane-planner check-config`)"
    );
}

fn request_stop(flag: &AtomicBool, why: &str) {
    if !flag.swap(true, Ordering::AcqRel) {
        tracing::info!(
            signal = why,
            "stop requested: ramping moving axes to standstill"
        );
        Notifier::from_env().stopping();
    } else {
        tracing::info!(signal = why, "stop already in progress");
    }
}
