//! The table of open connections: last activity and timeout deadline per
//! connection, and a way to close one (displacement, timeout) or all
//! (shutdown, listener restart). One short std lock, never held across an
//! await, taken only to admit, close, unregister or sweep: recording activity
//! or a deadline is one atomic operation each.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use tokio::sync::Notify;

use super::access::{admission, Admission, Slot};
use super::stats::ServerStats;
use super::sweep_signal::SweepSignal;

#[derive(Debug)]
struct Entry {
    id: u64,
    peer: SocketAddr,
    writer: bool,
    kill: Arc<Notify>,
    state: Arc<LinkState>,
}

/// What a connection's task and the registry share without the lock.
#[derive(Debug)]
struct LinkState {
    /// Milliseconds since the registry's epoch of the last answered request.
    last_active_ms: AtomicU64,
    /// Set before `kill` fires when the whole server closes its connections
    /// (shutdown or listener restart), not this one being displaced.
    server_gone: AtomicBool,
    /// Milliseconds since the epoch (rounded up) by which the connection must
    /// see its next byte; `u64::MAX` = none published (or already signalled).
    deadline_ms: AtomicU64,
    /// Set by the sweeper before `kill` fires for a deadline that passed.
    timed_out: AtomicBool,
}

#[derive(Debug, Default)]
struct Inner {
    next_id: u64,
    conns: Vec<Entry>,
}

/// `server.max_connections` and `server.reserved_for_writers`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    pub max: usize,
    pub reserved_for_writers: usize,
}

#[derive(Debug)]
pub(crate) struct Registry {
    epoch: Instant,
    inner: Mutex<Inner>,
    stats: Arc<ServerStats>,
    sweep: Arc<SweepSignal>,
}

/// A registered connection; dropping it unregisters it.
#[derive(Debug)]
pub(crate) struct Connection {
    id: u64,
    /// Notified when this connection must close (displaced, or shutdown).
    pub(crate) kill: Arc<Notify>,
    state: Arc<LinkState>,
    registry: Arc<Registry>,
}

impl Registry {
    pub(crate) fn new(stats: Arc<ServerStats>) -> Self {
        Self {
            epoch: Instant::now(),
            inner: Mutex::new(Inner::default()),
            stats,
            sweep: Arc::default(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn now_ms(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    /// Register a new connection by the rule of [`admission`]: returns it and
    /// the peer of the connection it displaced (unregistered and signalled),
    /// or `None` if the newcomer must be closed (a reader, every slot a
    /// writer's).
    pub(crate) fn admit(
        self: &Arc<Self>,
        peer: SocketAddr,
        writer: bool,
        limits: Limits,
    ) -> Option<(Connection, Option<SocketAddr>)> {
        let now = self.now_ms();
        let kill = Arc::new(Notify::new());
        let mut inner = self.lock();
        let open: Vec<Slot> = inner
            .conns
            .iter()
            .map(|e| Slot {
                id: e.id,
                last_active: e.state.last_active_ms.load(Ordering::Relaxed),
                writer: e.writer,
            })
            .collect();
        let displaced = match admission(&open, writer, limits.max, limits.reserved_for_writers) {
            Admission::Refuse => return None,
            Admission::Admit => None,
            Admission::Displace(victim) => {
                inner.conns.iter().position(|e| e.id == victim).map(|pos| {
                    let entry = inner.conns.swap_remove(pos);
                    entry.kill.notify_one();
                    entry.peer
                })
            }
        };
        let id = inner.next_id;
        inner.next_id = inner.next_id.wrapping_add(1);
        let state = Arc::new(LinkState {
            last_active_ms: AtomicU64::new(now),
            server_gone: AtomicBool::new(false),
            deadline_ms: AtomicU64::new(u64::MAX),
            timed_out: AtomicBool::new(false),
        });
        inner.conns.push(Entry {
            id,
            peer,
            writer,
            kill: Arc::clone(&kill),
            state: Arc::clone(&state),
        });
        drop(inner);
        super::stats::bump(&self.stats.connections);
        let conn = Connection {
            id,
            kill,
            state,
            registry: Arc::clone(self),
        };
        Some((conn, displaced))
    }

    /// Signal every connection to close (shutdown, listener restart).
    pub(crate) fn close_all(&self) {
        for e in &self.lock().conns {
            e.state.server_gone.store(true, Ordering::Relaxed);
            e.kill.notify_one();
        }
    }

    pub(crate) fn sweep_signal(&self) -> Arc<SweepSignal> {
        Arc::clone(&self.sweep)
    }

    /// End the timeout sweeper ([`super::sweeper`]).
    pub(crate) fn stop_sweeper(&self) {
        self.sweep.stop();
    }

    /// Signal every connection whose deadline has passed (`timed_out`, then
    /// `kill`; its deadline is cleared so it is signalled once); the time to
    /// the earliest deadline still ahead, if any.
    pub(crate) fn sweep(&self) -> Option<Duration> {
        let now = self.now_ms();
        let mut next: Option<u64> = None;
        for e in &self.lock().conns {
            let d = e.state.deadline_ms.load(Ordering::Acquire);
            if d == u64::MAX {
                continue;
            }
            if d > now {
                next = Some(next.map_or(d, |n| n.min(d)));
                continue;
            }
            // Only if the guard did not move it meanwhile (it then is ahead).
            let cleared = e.state.deadline_ms.compare_exchange(
                d,
                u64::MAX,
                Ordering::AcqRel,
                Ordering::Acquire,
            );
            match cleared {
                Ok(_) => {
                    e.state.timed_out.store(true, Ordering::Release);
                    e.kill.notify_one();
                }
                Err(moved) if moved != u64::MAX => {
                    next = Some(next.map_or(moved, |n| n.min(moved)));
                }
                Err(_) => {}
            }
        }
        next.map(|d| Duration::from_millis(d.saturating_sub(now)))
    }

    /// Wait (polling, shutdown only) until no connection is open, at most `limit`.
    pub(crate) async fn wait_empty(&self, limit: Duration) {
        let start = Instant::now();
        while self
            .stats
            .connections
            .load(std::sync::atomic::Ordering::Relaxed)
            > 0
            && start.elapsed() < limit
        {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

impl Connection {
    /// Record activity (a request answered) for displacement order.
    #[cfg(test)]
    pub(crate) fn touch(&self) {
        self.touch_at(Instant::now());
    }

    /// As [`touch`](Self::touch) with a clock reading the caller already took.
    pub(crate) fn touch_at(&self, now: Instant) {
        let ms = now
            .saturating_duration_since(self.registry.epoch)
            .as_millis();
        let ms = u64::try_from(ms).unwrap_or(u64::MAX);
        self.state.last_active_ms.store(ms, Ordering::Relaxed);
    }

    /// Publish the time by which the next byte must come (the sweeper
    /// signals `kill` once it passed); wakes the sweeper only when the
    /// deadline moved earlier, which answering a request never does.
    pub(crate) fn publish_deadline(&self, deadline: Instant) {
        let after = deadline.saturating_duration_since(self.registry.epoch);
        // Rounded up: a deadline the sweeper sees as passed has passed.
        let ms = u64::try_from(after.as_millis())
            .unwrap_or(u64::MAX - 1)
            .saturating_add(u64::from(after.subsec_nanos() % 1_000_000 != 0))
            .min(u64::MAX - 1);
        let old = self.state.deadline_ms.swap(ms, Ordering::AcqRel);
        if ms < old {
            self.registry.sweep.poke();
        }
    }

    /// Whether `kill` fired for a passed deadline (and clear that).
    pub(crate) fn take_timed_out(&self) -> bool {
        self.state.timed_out.swap(false, Ordering::AcqRel)
    }

    /// Whether `kill` fired because the server closes every connection
    /// (shutdown or listener restart) rather than to displace this one.
    pub(crate) fn server_gone(&self) -> bool {
        self.state.server_gone.load(Ordering::Relaxed)
    }
}

impl Drop for Connection {
    fn drop(&mut self) {
        let mut inner = self.registry.lock();
        if let Some(pos) = inner.conns.iter().position(|e| e.id == self.id) {
            inner.conns.swap_remove(pos);
        }
        drop(inner);
        self.registry
            .stats
            .connections
            .fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    fn registry() -> (Arc<ServerStats>, Arc<Registry>) {
        let stats = Arc::new(ServerStats::default());
        let reg = Arc::new(Registry::new(Arc::clone(&stats)));
        (stats, reg)
    }

    const TWO: Limits = Limits {
        max: 2,
        reserved_for_writers: 1,
    };

    #[tokio::test]
    async fn displaces_least_recently_active_and_counts_open_connections() {
        let (stats, reg) = registry();
        let (a, d) = reg.admit(addr(1), true, TWO).unwrap();
        assert_eq!(d, None);
        let (b, d) = reg.admit(addr(2), true, TWO).unwrap();
        assert_eq!(d, None);
        tokio::time::sleep(Duration::from_millis(5)).await;
        a.touch(); // b is now the least recently active
        let (_c, d) = reg.admit(addr(3), true, TWO).unwrap();
        assert_eq!(d, Some(addr(2)));
        // b was signalled: its notified() completes at once
        tokio::time::timeout(Duration::from_secs(1), b.kill.notified())
            .await
            .unwrap();
        assert_eq!(stats.snapshot().connections, 3);
        drop(b);
        assert_eq!(stats.snapshot().connections, 2);
        drop(a);
        reg.close_all();
    }

    #[tokio::test]
    async fn sweep_signals_a_passed_deadline_once_and_reports_the_next() {
        let (_, reg) = registry();
        let (late, _) = reg.admit(addr(1), true, TWO).unwrap();
        let (early, _) = reg.admit(addr(2), true, TWO).unwrap();
        assert_eq!(reg.sweep(), None, "nothing published");
        late.publish_deadline(Instant::now() + Duration::from_secs(30));
        early.publish_deadline(Instant::now());
        tokio::time::sleep(Duration::from_millis(2)).await;
        let next = reg.sweep().expect("the late deadline is still ahead");
        assert!(next > Duration::from_secs(29) && next <= Duration::from_secs(30));
        assert!(early.take_timed_out(), "the passed deadline was flagged");
        assert!(!early.take_timed_out(), "the flag is taken once");
        tokio::time::timeout(Duration::from_secs(1), early.kill.notified())
            .await
            .expect("and kill was signalled");
        assert!(!late.take_timed_out());
        reg.sweep();
        assert!(
            !early.take_timed_out(),
            "signalled once, not at every sweep"
        );
    }

    /// The first deadline and one that moves earlier wake the sweeper (a lost
    /// wake-up would block in `sleep` for the hour).
    #[tokio::test]
    async fn a_deadline_that_moves_earlier_wakes_the_sweeper() {
        let (_, reg) = registry();
        let (c, _) = reg.admit(addr(1), true, TWO).unwrap();
        let signal = reg.sweep_signal();
        c.publish_deadline(Instant::now() + Duration::from_secs(30));
        assert!(signal.sleep(Duration::from_secs(3600)));
        c.publish_deadline(Instant::now() + Duration::from_secs(1));
        assert!(signal.sleep(Duration::from_secs(3600)));
    }

    #[tokio::test]
    async fn a_deadline_moved_on_is_not_a_timeout() {
        let (_, reg) = registry();
        let (c, _) = reg.admit(addr(1), true, TWO).unwrap();
        c.publish_deadline(Instant::now());
        c.publish_deadline(Instant::now() + Duration::from_secs(5));
        tokio::time::sleep(Duration::from_millis(2)).await;
        assert!(reg.sweep().is_some());
        assert!(!c.take_timed_out());
    }

    #[tokio::test]
    async fn a_reader_displaces_only_readers_and_is_refused_among_writers() {
        let (stats, reg) = registry();
        let (_plc, _) = reg.admit(addr(1), true, TWO).unwrap();
        let (r1, d) = reg.admit(addr(2), false, TWO).unwrap();
        assert_eq!(d, None);
        let (r2, d) = reg.admit(addr(3), false, TWO).unwrap();
        assert_eq!(d, Some(addr(2)), "the reader gives way, not the PLC");
        let (_w2, d) = reg.admit(addr(4), true, TWO).unwrap();
        assert_eq!(d, Some(addr(3)), "a writer displaces the reader");
        assert!(
            reg.admit(addr(5), false, TWO).is_none(),
            "only writers open"
        );
        drop((r1, r2)); // their tasks end once displaced
        assert_eq!(stats.snapshot().connections, 2);
    }
}
