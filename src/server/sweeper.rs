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

use std::sync::{Arc, Weak};
use std::time::Duration;

use super::registry::Registry;

/// Longest sleep of the sweeper between two sweeps (it also wakes when poked).
const MAX_SLEEP: Duration = Duration::from_secs(1);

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
