//! Idle and frame timeouts, checked off the request path: one OS thread per
//! [`serve`](super::serve) wakes at the earliest connection deadline, and
//! signals each connection whose deadline has passed through its `kill`
//! notify (with its `timed_out` flag set). The guard then decides against its
//! own clock (a deadline it moved since is not a timeout) and closes with the
//! reason (idle or frame timeout).
//!
//! Why a thread: a timer per connection on the Modbus runtime costs every
//! request a timer poll and every wait a finite `epoll_wait`; without it the
//! daemon used 5–10 % less CPU per request at 4 and 16 connections (a
//! measurement kept only in docs/history/RESULTS-notebook.md, "Session 5").
//! Publishing a deadline is one atomic swap; the sweeper is
//! woken early only when a deadline moves earlier (a new connection, a
//! frame's first bytes), which answering a request does not do. If `serve`
//! is dropped without stopping it, the thread ends within a second of the
//! registry's last user.

use std::sync::{Arc, Condvar, Mutex, PoisonError, Weak};
use std::time::Duration;

use super::registry::Registry;

/// Longest sleep of the sweeper between two sweeps (it also wakes when poked).
const MAX_SLEEP: Duration = Duration::from_secs(1);

/// Wakes the sweeper early or stops it (shared by the registry and the thread).
#[derive(Debug, Default)]
pub(crate) struct SweepSignal {
    state: Mutex<Signal>,
    wake: Condvar,
}

#[derive(Debug, Default)]
struct Signal {
    poked: bool,
    stopped: bool,
}

impl SweepSignal {
    fn lock(&self) -> std::sync::MutexGuard<'_, Signal> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// A deadline moved earlier: sweep again now.
    pub(crate) fn poke(&self) {
        self.lock().poked = true;
        self.wake.notify_one();
    }

    /// End the sweeper thread (the server stopped).
    pub(crate) fn stop(&self) {
        self.lock().stopped = true;
        self.wake.notify_one();
    }

    /// Sleep up to `limit` or until poked; `false` once stopped.
    pub(super) fn sleep(&self, limit: Duration) -> bool {
        let mut s = self.lock();
        if !s.poked && !s.stopped {
            s = self
                .wake
                .wait_timeout_while(s, limit, |s| !s.poked && !s.stopped)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
        s.poked = false;
        !s.stopped
    }
}

/// Start the sweeper of `registry`; it ends when the registry is stopped
/// ([`Registry::stop_sweeper`]) or dropped.
pub(crate) fn spawn(registry: &Arc<Registry>) -> std::io::Result<()> {
    let signal = registry.sweep_signal();
    let registry: Weak<Registry> = Arc::downgrade(registry);
    std::thread::Builder::new()
        .name("modbus-timeouts".into())
        .spawn(move || loop {
            let Some(reg) = registry.upgrade() else {
                return;
            };
            let next = reg.sweep();
            drop(reg);
            if !signal.sleep(next.map_or(MAX_SLEEP, |d| d.min(MAX_SLEEP))) {
                return;
            }
        })
        .map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deadline published while the sweeper is between two sleeps is not lost:
    /// the poke is kept until the next sleep, which then returns at once (a lost
    /// wake-up would block here for the hour).
    #[test]
    fn a_poke_before_the_sleep_is_not_lost_and_stop_ends_it() {
        let s = SweepSignal::default();
        s.poke();
        assert!(s.sleep(Duration::from_secs(3600)), "poked: sweep again");
        s.poke();
        s.stop();
        assert!(!s.sleep(Duration::from_secs(3600)), "stopped wins");
        assert!(!s.sleep(Duration::from_secs(3600)), "and stays stopped");
    }

    /// A poke from another thread ends a sleep already under way.
    #[test]
    fn a_poke_wakes_a_sleeping_sweeper() {
        let s = Arc::new(SweepSignal::default());
        let sleeper = {
            let s = Arc::clone(&s);
            std::thread::spawn(move || s.sleep(Duration::from_secs(3600)))
        };
        // Poke until the sleeper returns: a poke that lands before it sleeps is
        // kept (above), one that lands during the sleep wakes it.
        while !sleeper.is_finished() {
            s.poke();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(sleeper.join().unwrap());
    }
}
