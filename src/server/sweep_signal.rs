//! The sweeper's wake-up and stop signal, shared by the [`Registry`] (which
//! pokes it when a deadline moves earlier and stops it with the server) and
//! the sweeper thread (which sleeps on it). Its own module so that both
//! depend on it and not on each other.
//!
//! [`Registry`]: super::registry::Registry

use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;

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

#[cfg(test)]
mod tests {
    use std::sync::Arc;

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
