//! The PLC heartbeat watchdog (fault 1).
//!
//! The PLC changes `plc.heartbeat` every cycle. The watchdog arms on the first
//! change seen after start-up (registers start at 0, so a daemon that boots
//! before the PLC does not fault at once) and then reports the PLC lost when the
//! value has not changed for `timeout_s`. It re-arms by itself when the value
//! changes again; the axis faults stay latched until a reset.

#[derive(Debug, Clone)]
pub struct HeartbeatWatchdog {
    timeout_s: f64,
    last_value: Option<u16>,
    last_change_s: Option<f64>,
}

/// What the watchdog says about the PLC this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlcLink {
    /// No heartbeat change seen since start-up.
    NotYetSeen,
    Alive,
    /// The heartbeat was alive and then stopped changing.
    Lost,
}

impl HeartbeatWatchdog {
    pub fn new(timeout_s: f64) -> Self {
        Self {
            timeout_s,
            last_value: None,
            last_change_s: None,
        }
    }

    /// Feed this cycle's heartbeat register value at monotonic time `now_s`.
    pub fn observe(&mut self, now_s: f64, value: u16) -> PlcLink {
        match self.last_value {
            None => self.last_value = Some(value),
            Some(v) if v != value => {
                self.last_value = Some(value);
                self.last_change_s = Some(now_s);
            }
            Some(_) => {}
        }
        self.link(now_s)
    }

    /// The link state at `now_s` without a new observation.
    pub fn link(&self, now_s: f64) -> PlcLink {
        match self.last_change_s {
            None => PlcLink::NotYetSeen,
            Some(t) if now_s - t > self.timeout_s => PlcLink::Lost,
            Some(_) => PlcLink::Alive,
        }
    }

    /// Seconds since the last heartbeat change (NaN before the first).
    pub fn silence_s(&self, now_s: f64) -> f64 {
        self.last_change_s.map_or(f64::NAN, |t| now_s - t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_armed_before_first_change() {
        let mut w = HeartbeatWatchdog::new(0.5);
        assert_eq!(w.observe(0.0, 0), PlcLink::NotYetSeen);
        assert_eq!(w.observe(10.0, 0), PlcLink::NotYetSeen);
    }

    #[test]
    fn lost_after_timeout_then_alive_again() {
        let mut w = HeartbeatWatchdog::new(0.5);
        w.observe(0.0, 0);
        assert_eq!(w.observe(0.01, 1), PlcLink::Alive);
        assert_eq!(w.observe(0.50, 1), PlcLink::Alive);
        assert_eq!(w.observe(0.52, 1), PlcLink::Lost);
        assert_eq!(w.observe(0.60, 2), PlcLink::Alive);
    }

    #[test]
    fn wraparound_counts_as_change() {
        let mut w = HeartbeatWatchdog::new(0.5);
        w.observe(0.0, u16::MAX);
        assert_eq!(w.observe(0.01, 0), PlcLink::Alive);
    }
}
