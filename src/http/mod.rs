//! The commissioning console: a small read-only HTTP server (axum) on the
//! daemon's tokio runtime, with Prometheus metrics and a live page.
//!
//! - [`record`] (pure): move records, traces and live figures, built on the
//!   control thread; [`publish`]: hands them over without ever making the
//!   control thread wait (`try_lock`, `try_send`).
//! - [`metrics`]: `/metrics` (prometheus-client); [`api`]: the JSON and CSV bodies.
//! - Routes: `GET /`, `/metrics`, `/api/status`, `/api/live` (the last 60 s
//!   of speed reference and sway, for the page's chart), `/api/moves`,
//!   `/api/moves/<id>.csv`, `/api/commission/<axis>` (+ `.toml`, [`commission`]),
//!   and the page's two vendored uPlot files. Any other
//!   method → 405, any other path → 404. Nothing can be written: there is no
//!   route that changes anything.
//!
//! - [`limit`]: at most 64 connections, idle ones closed after 30 s.
//!
//! The crane control does not depend on the console: a port that cannot be
//! bound is logged and the daemon runs without it (see `daemon`).

pub mod api;
pub mod commission;
pub mod limit;
pub mod metrics;
pub mod publish;
pub mod record;

use std::collections::VecDeque;
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use tokio::net::TcpListener;
use tokio::sync::mpsc;

use crate::server::ServerStats;
use api::AxisInfo;
use crane_core::config::Config;
use publish::{LiveCell, Publisher, MOVE_CHANNEL};
use record::{FinishedMove, LiveSnapshot};

/// Finished moves the console keeps (oldest dropped first).
pub const MOVES_KEPT: usize = 50;
/// The live history behind `/api/live`: one point per 100 ms for 60 s.
pub const HISTORY_EVERY: std::time::Duration = std::time::Duration::from_millis(100);
pub const HISTORY_POINTS: usize = 600;

const INDEX_HTML: &str = include_str!("assets/index.html");
const UPLOT_JS: &str = include_str!("assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("assets/uPlot.min.css");

/// What the handlers share. Only tokio tasks lock `moves`; the live snapshot
/// is copied out of its cell and the lock released before any encoding.
pub struct ConsoleState {
    axes: Vec<AxisInfo>,
    names: Vec<String>,
    /// `http.crane`: the `crane` label of every metric, and the page's heading.
    crane: Option<String>,
    /// Per axis, the configured `dead_time_s` (`crane_configured_delay_seconds`).
    configured_delay_s: Vec<f64>,
    cycle_s: f64,
    started_unix_s: f64,
    live: Arc<LiveCell>,
    moves: Mutex<VecDeque<Arc<FinishedMove>>>,
    stats: Arc<ServerStats>,
    requests: AtomicU64,
    metrics_cache: Mutex<Rendered>,
    status_cache: Mutex<Rendered>,
    history: Mutex<VecDeque<api::HistoryPoint>>,
    commission: Arc<commission::Board>,
}

/// A body rendered from the snapshot of one control cycle.
#[derive(Default)]
struct Rendered {
    cycles: Option<u64>,
    body: Bytes,
}

impl ConsoleState {
    /// `render`'s body for the last published cycle, rendered at most once
    /// per cycle however many requests ask (a flood costs copies, not renders).
    fn cached(
        &self,
        slot: &Mutex<Rendered>,
        render: impl FnOnce(&LiveSnapshot) -> String,
    ) -> Bytes {
        let mut c = slot.lock().unwrap_or_else(PoisonError::into_inner);
        if c.cycles.is_some() && c.cycles == Some(self.live.published_cycles()) {
            return c.body.clone();
        }
        let live = self.live.read();
        let body = Bytes::from(render(&live));
        *c = Rendered {
            cycles: Some(live.controller.cycles),
            body: body.clone(),
        };
        body
    }

    /// Keep a finished move (newest last).
    pub fn push_move(&self, m: FinishedMove) {
        let mut moves = self.moves.lock().unwrap_or_else(PoisonError::into_inner);
        if moves.len() >= MOVES_KEPT {
            moves.pop_front();
        }
        moves.push_back(Arc::new(m));
    }

    fn find_move(&self, id: u64) -> Option<Arc<FinishedMove>> {
        let moves = self.moves.lock().unwrap_or_else(PoisonError::into_inner);
        moves.iter().find(|m| m.id == id).cloned()
    }

    fn recent_moves(&self) -> Vec<Arc<FinishedMove>> {
        let moves = self.moves.lock().unwrap_or_else(PoisonError::into_inner);
        moves.iter().rev().cloned().collect()
    }

    /// Add the last published snapshot to the live history (if it is new).
    pub fn sample_history(&self) {
        let live = self.live.read();
        let mut h = self.history.lock().unwrap_or_else(PoisonError::into_inner);
        if live.controller.cycles == 0
            || h.back()
                .is_some_and(|p| p.uptime_s >= live.controller.uptime_s)
        {
            return;
        }
        if h.len() >= HISTORY_POINTS {
            h.pop_front();
        }
        h.push_back(api::HistoryPoint::of(&live));
    }

    fn hit(&self) {
        self.requests.fetch_add(1, Ordering::Relaxed);
    }
}

/// The console's half; the control loop gets the [`Publisher`].
pub struct Console {
    state: Arc<ConsoleState>,
    moves_rx: mpsc::Receiver<FinishedMove>,
}

/// Build both halves for this configuration.
pub fn console(cfg: &Config, stats: Arc<ServerStats>) -> (Console, Publisher) {
    let live = Arc::new(LiveCell::default());
    let board = Arc::new(commission::Board::new(
        cfg.axes.iter().map(|a| a.name.clone()).collect(),
    ));
    let (tx, rx) = mpsc::channel(MOVE_CHANNEL);
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let state = Arc::new(ConsoleState {
        axes: cfg
            .axes
            .iter()
            .map(|a| AxisInfo {
                name: a.name.clone(),
                position_min_m: a.position_min_m,
                position_max_m: a.position_max_m,
                v_max_mps: a.planner.v_max_mps(),
                destinations: {
                    let i = cfg.axes.iter().position(|x| x.name == a.name).unwrap_or(0);
                    cfg.destinations
                        .iter()
                        .filter_map(|d| {
                            Some((d.coordinates_m.get(i).copied().flatten()?, d.name.clone()))
                        })
                        .collect()
                },
            })
            .collect(),
        names: cfg.axes.iter().map(|a| a.name.clone()).collect(),
        crane: cfg.http.crane.clone(),
        configured_delay_s: cfg.axes.iter().map(|a| a.planner.dead_time_s()).collect(),
        cycle_s: cfg.control.cycle.as_secs_f64(),
        started_unix_s,
        live: live.clone(),
        moves: Mutex::new(VecDeque::with_capacity(MOVES_KEPT)),
        stats,
        requests: AtomicU64::new(0),
        metrics_cache: Mutex::default(),
        status_cache: Mutex::default(),
        history: Mutex::new(VecDeque::with_capacity(HISTORY_POINTS)),
        commission: board.clone(),
    });
    let mut publisher = Publisher::new(cfg.axes.len(), live, tx)
        .with_rope_limits(cfg.hoist.rope_length_min_m, cfg.hoist.rope_length_max_m);
    publisher.commission = Some(commission::Feed::new(board));
    (
        Console {
            state,
            moves_rx: rx,
        },
        publisher,
    )
}

impl Console {
    pub fn state(&self) -> Arc<ConsoleState> {
        self.state.clone()
    }

    /// Serve until `shutdown` completes.
    pub async fn serve(
        self,
        listener: TcpListener,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> std::io::Result<()> {
        let Console {
            state,
            mut moves_rx,
        } = self;
        let sink = state.clone();
        let drain = tokio::spawn(async move {
            while let Some(m) = moves_rx.recv().await {
                sink.push_move(m);
            }
        });
        let sampled = state.clone();
        let sampler = tokio::spawn(async move {
            let mut every = tokio::time::interval(HISTORY_EVERY);
            every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            loop {
                every.tick().await;
                sampled.sample_history();
            }
        });
        let listener =
            limit::LimitedListener::new(listener, limit::MAX_CONNECTIONS, limit::IDLE_TIMEOUT);
        let r = axum::serve(listener, router(state))
            .with_graceful_shutdown(shutdown)
            .await;
        drain.abort();
        sampler.abort();
        r
    }
}

/// The routes (public for in-process tests).
pub fn router(state: Arc<ConsoleState>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/uPlot.iife.min.js", get(uplot_js))
        .route("/uPlot.min.css", get(uplot_css))
        .route("/metrics", get(metrics_text))
        .route("/api/status", get(status))
        .route("/api/live", get(live_history))
        .route("/api/moves", get(moves))
        .route("/api/moves/{file}", get(move_csv))
        .route("/api/commission/{file}", get(commission::get))
        .fallback(fallback)
        .with_state(state)
}

type Shared = State<Arc<ConsoleState>>;

fn body(content_type: &'static str, text: impl Into<Bytes>) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-store"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        ],
        text.into(),
    )
        .into_response()
}

fn asset(content_type: &'static str, text: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "max-age=3600"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        ],
        text,
    )
        .into_response()
}

async fn index(State(s): Shared) -> Response {
    s.hit();
    asset("text/html; charset=utf-8", INDEX_HTML)
}

async fn uplot_js(State(s): Shared) -> Response {
    s.hit();
    asset("text/javascript; charset=utf-8", UPLOT_JS)
}

async fn uplot_css(State(s): Shared) -> Response {
    s.hit();
    asset("text/css; charset=utf-8", UPLOT_CSS)
}

async fn metrics_text(State(s): Shared) -> Response {
    s.hit();
    let text = s.cached(&s.metrics_cache, |live| {
        metrics::render(&metrics::MetricsInput {
            axis_names: &s.names,
            crane: s.crane.as_deref(),
            configured_delay_s: &s.configured_delay_s,
            live,
            stats: &s.stats,
            http_requests: s.requests.load(Ordering::Relaxed),
        })
    });
    body(metrics::CONTENT_TYPE, text)
}

async fn status(State(s): Shared) -> Response {
    s.hit();
    let text = s.cached(&s.status_cache, |live| {
        let connections = s.stats.snapshot().connections;
        api::status_json(
            &s.axes,
            s.crane.as_deref(),
            live,
            s.cycle_s,
            s.started_unix_s,
            connections,
        )
    });
    body(
        "application/json",
        commission::with_status(&s.commission, text),
    )
}

async fn live_history(State(s): Shared) -> Response {
    s.hit();
    let text = {
        let h = s.history.lock().unwrap_or_else(PoisonError::into_inner);
        api::history_json(&s.names, h.iter())
    };
    body("application/json", text)
}

async fn moves(State(s): Shared) -> Response {
    s.hit();
    let list = s.recent_moves();
    body(
        "application/json",
        api::moves_json(&s.names, list.iter().map(|m| m.as_ref()), s.started_unix_s),
    )
}

async fn move_csv(State(s): Shared, Path(file): Path<String>) -> Response {
    s.hit();
    match api::parse_move_file(&file).and_then(|id| s.find_move(id)) {
        Some(m) => body("text/csv; charset=utf-8", api::move_csv(&m)),
        None => not_found(),
    }
}

fn not_found() -> Response {
    (StatusCode::NOT_FOUND, "not found\n").into_response()
}

async fn fallback(State(s): Shared, method: Method) -> Response {
    s.hit();
    if method == Method::GET || method == Method::HEAD {
        not_found()
    } else {
        (
            StatusCode::METHOD_NOT_ALLOWED,
            [(header::ALLOW, "GET, HEAD")],
            "the console is read-only\n",
        )
            .into_response()
    }
}

#[cfg(test)]
mod tests;
