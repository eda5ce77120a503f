//! Counters for the diagnostics registers, and a log rate limiter so a
//! misbehaving client can never turn into one log line per request.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Server counters, updated lock-free by the connection tasks. Counters only
/// grow (wrapping at `u64::MAX`), except `connections`.
#[derive(Debug, Default)]
pub struct ServerStats {
    /// Connections open now.
    pub connections: AtomicU64,
    /// Connections admitted since start.
    pub connections_accepted: AtomicU64,
    /// Response frames written (normal and exception).
    pub requests_answered: AtomicU64,
    /// Of those, exception responses (from the guard or the register bank).
    pub exceptions_sent: AtomicU64,
    /// Frames the guard did not forward: invalid PDUs (answered with an
    /// exception) and garbage headers (connection closed).
    pub frames_rejected: AtomicU64,
    /// Connections closed to make room for a new one.
    pub connections_displaced: AtomicU64,
    /// Connections refused at accept (peer not in `clients`, or a reader
    /// while every slot is a writer's).
    pub connections_refused: AtomicU64,
    /// `accept()` errors that restarted the listener.
    pub accept_errors: AtomicU64,
    /// Responses by function code and exception code (for the console).
    pub responses: ResponseCounters,
    /// Requests answered 01 because the role or address does not allow them.
    pub denied: DeniedCounters,
    /// TLS handshakes that failed (refused certificate, protocol, timeout).
    pub tls_handshakes_failed: AtomicU64,
    /// Of those, handshakes not finished within `handshake_timeout_ms`.
    pub tls_handshake_timeouts: AtomicU64,
}

/// Denied requests by role label and function code
/// (`crane_modbus_denied_total{role,function}`). A short lock per denial; the
/// role labels are the configured roles plus `none`, `other` and `plain`, so
/// the table stays small.
#[derive(Debug, Default)]
pub struct DeniedCounters(Mutex<Vec<(String, u8, u64)>>);

impl DeniedCounters {
    pub fn record(&self, role: &str, function: u8) {
        let mut v = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(e) = v.iter_mut().find(|e| e.0 == role && e.1 == function) {
            e.2 = e.2.wrapping_add(1);
        } else {
            v.push((role.to_string(), function, 1));
        }
    }

    /// `(role, function code, requests denied)`.
    pub fn all(&self) -> Vec<(String, u8, u64)> {
        self.0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }
}

/// Modbus exception codes counted one by one; larger codes share the last slot.
pub const EXCEPTION_CODES: usize = 16;

/// Response frames by function code (without the exception bit) and, for
/// exception responses, by exception code. Lock-free.
#[derive(Debug)]
pub struct ResponseCounters {
    by_function: [AtomicU64; 128],
    exceptions: [AtomicU64; EXCEPTION_CODES],
}

impl Default for ResponseCounters {
    fn default() -> Self {
        Self {
            by_function: std::array::from_fn(|_| AtomicU64::new(0)),
            exceptions: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }
}

impl ResponseCounters {
    /// Count one response PDU (function byte first).
    pub fn record(&self, pdu: &[u8]) {
        let Some(&function) = pdu.first() else {
            return;
        };
        bump(&self.by_function[usize::from(function & 0x7f)]);
        if function & 0x80 != 0 {
            let code = pdu.get(1).map_or(0, |&c| usize::from(c));
            bump(&self.exceptions[code.min(EXCEPTION_CODES - 1)]);
        }
    }

    /// `(function code, responses)` for every function answered at least once.
    pub fn by_function(&self) -> Vec<(u8, u64)> {
        nonzero(&self.by_function)
    }

    /// `(exception code, responses)` for every exception sent at least once.
    pub fn exceptions(&self) -> Vec<(u8, u64)> {
        nonzero(&self.exceptions)
    }
}

fn nonzero(counters: &[AtomicU64]) -> Vec<(u8, u64)> {
    counters
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let n = c.load(Ordering::Relaxed);
            (n > 0).then(|| (u8::try_from(i).unwrap_or(u8::MAX), n))
        })
        .collect()
}

/// A plain copy of [`ServerStats`] at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatsSnapshot {
    pub connections: u64,
    pub connections_accepted: u64,
    pub requests_answered: u64,
    pub exceptions_sent: u64,
    pub frames_rejected: u64,
    pub connections_displaced: u64,
    pub connections_refused: u64,
    pub accept_errors: u64,
}

impl ServerStats {
    #[must_use]
    pub fn snapshot(&self) -> StatsSnapshot {
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        StatsSnapshot {
            connections: get(&self.connections),
            connections_accepted: get(&self.connections_accepted),
            requests_answered: get(&self.requests_answered),
            exceptions_sent: get(&self.exceptions_sent),
            frames_rejected: get(&self.frames_rejected),
            connections_displaced: get(&self.connections_displaced),
            connections_refused: get(&self.connections_refused),
            accept_errors: get(&self.accept_errors),
        }
    }
}

pub(crate) fn bump(counter: &AtomicU64) {
    counter.fetch_add(1, Ordering::Relaxed);
}

/// Lets one event through per `interval`; reports how many were swallowed
/// since the last one let through.
#[derive(Debug)]
pub(crate) struct RateLimit {
    interval: Duration,
    last: Mutex<Option<Instant>>,
    suppressed: AtomicU64,
}

impl RateLimit {
    pub(crate) const fn new(interval: Duration) -> Self {
        Self {
            interval,
            last: Mutex::new(None),
            suppressed: AtomicU64::new(0),
        }
    }

    /// `Some(suppressed)` if this event should be logged.
    pub(crate) fn allow(&self) -> Option<u64> {
        let now = Instant::now();
        let mut last = self
            .last
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        match *last {
            Some(t) if now.saturating_duration_since(t) < self.interval => {
                self.suppressed.fetch_add(1, Ordering::Relaxed);
                None
            }
            _ => {
                *last = Some(now);
                Some(self.suppressed.swap(0, Ordering::Relaxed))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limit_lets_one_through_per_interval_and_counts_the_rest() {
        let rl = RateLimit::new(Duration::from_secs(3600));
        assert_eq!(rl.allow(), Some(0));
        assert_eq!(rl.allow(), None);
        assert_eq!(rl.allow(), None);
        let rl0 = RateLimit::new(Duration::ZERO);
        assert_eq!(rl0.allow(), Some(0));
        assert_eq!(rl0.allow(), Some(0));
    }

    #[test]
    fn snapshot_copies_counters() {
        let s = ServerStats::default();
        bump(&s.requests_answered);
        bump(&s.requests_answered);
        bump(&s.connections_refused);
        let snap = s.snapshot();
        assert_eq!(snap.requests_answered, 2);
        assert_eq!(snap.connections_refused, 1);
        assert_eq!(snap.exceptions_sent, 0);
    }

    #[test]
    fn responses_are_counted_by_function_and_exception() {
        let s = ServerStats::default();
        s.responses.record(&[0x03, 4, 0, 1, 0, 2]);
        s.responses.record(&[0x03, 2, 0, 1]);
        s.responses.record(&[0x90, 0x02]);
        s.responses.record(&[0x81, 0xff]);
        s.responses.record(&[]);
        assert_eq!(
            s.responses.by_function(),
            vec![(0x01, 1), (0x03, 2), (0x10, 1)]
        );
        assert_eq!(
            s.responses.exceptions(),
            vec![(0x02, 1), ((EXCEPTION_CODES - 1) as u8, 1)]
        );
    }
}
