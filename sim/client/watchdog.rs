//! The PLC's watchdog on `controller.heartbeat`: unchanged for longer than
//! the daemon timeout means "daemon lost" (the drives are stopped).

use std::time::{Duration, Instant};

pub(super) struct DaemonWatch {
    timeout: Duration,
    /// The last `controller.heartbeat` read (none before the first read).
    heartbeat: Option<u16>,
    changed: Instant,
    /// Changes seen so far (the first read counts as one).
    changes: u32,
    lost: bool,
    ever_lost: bool,
}

impl DaemonWatch {
    pub(super) fn new(timeout: Duration, now: Instant) -> Self {
        Self {
            timeout,
            heartbeat: None,
            changed: now,
            changes: 0,
            lost: false,
            ever_lost: false,
        }
    }

    /// A `controller.heartbeat` just read.
    pub(super) fn observe(&mut self, heartbeat: u16, now: Instant) {
        if self.heartbeat != Some(heartbeat) {
            self.heartbeat = Some(heartbeat);
            self.changed = now;
            self.changes = self.changes.saturating_add(1);
        }
    }

    /// Whether the daemon is alive now; updates the lost state (armed once a
    /// heartbeat was read or the PLC synced) and returns the event to log
    /// when it changed.
    pub(super) fn check(&mut self, now: Instant, armed: bool) -> (bool, Option<String>) {
        let alive = self.heartbeat.is_some() && now.duration_since(self.changed) < self.timeout;
        let event = if !alive && !self.lost && (self.heartbeat.is_some() || armed) {
            self.lost = true;
            self.ever_lost = true;
            Some(format!(
                "daemon lost: controller.heartbeat unchanged for {} ms, drives stopped",
                self.timeout.as_millis()
            ))
        } else if alive && self.lost {
            self.lost = false;
            Some("daemon back: controller.heartbeat changing again".to_string())
        } else {
            None
        };
        (alive, event)
    }

    pub(super) fn lost(&self) -> bool {
        self.lost
    }

    pub(super) fn ever_lost(&self) -> bool {
        self.ever_lost
    }

    pub(super) fn changes(&self) -> u32 {
        self.changes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stale_heartbeat_is_lost_once_and_back_once() {
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        let mut w = DaemonWatch::new(ms(500), t0);
        assert_eq!(w.check(t0, false), (false, None), "not armed before a read");
        w.observe(7, t0);
        assert!(w.check(t0 + ms(100), true).0);
        w.observe(7, t0 + ms(400));
        let (alive, ev) = w.check(t0 + ms(600), true);
        assert!(!alive && ev.unwrap().starts_with("daemon lost"));
        assert_eq!(w.check(t0 + ms(700), true), (false, None), "reported once");
        w.observe(8, t0 + ms(800));
        let (alive, ev) = w.check(t0 + ms(800), true);
        assert!(alive && ev.unwrap().starts_with("daemon back"));
        assert!(w.ever_lost() && !w.lost());
        assert_eq!(w.changes(), 2);
    }
}
