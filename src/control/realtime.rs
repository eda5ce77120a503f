//! Real-time scheduling of the control thread: `control.realtime_priority`
//! (SCHED_FIFO, via the `thread-priority` crate) and `control.cpu` (pinning,
//! via rustix's safe `sched_setaffinity`). Both are off by default.
//!
//! Called once on the control thread before its first cycle. What the system
//! refuses (no CAP_SYS_NICE / RLIMIT_RTPRIO, a CPU that does not exist or is
//! outside the unit's `CPUAffinity`) is one warning and the thread runs on
//! as before: the crane is served either way, only with less margin.
//!
//! SCHED_FIFO with a 10 ms cycle that computes for tens of µs cannot starve
//! the machine; the kernel's RT throttling (95 % per second by default) is a
//! further bound.

use crane_core::config::ControlConfig;

/// What the control thread got.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Granted {
    /// SCHED_FIFO priority in force, if asked for and granted.
    pub fifo_priority: Option<u8>,
    /// CPU the thread is pinned to, if asked for and granted.
    pub cpu: Option<usize>,
}

/// Ask for one setting: `$asked` (an `Option`) applied by `$set`; granted, it is
/// logged (`$granted`, with the value as field `$field`) and returned; refused, a
/// warning (`$refused`, with the error) and `None`.
macro_rules! ask {
    ($asked:expr, $field:ident, $set:expr, $granted:literal, $refused:literal) => {
        $asked.and_then(|$field| match $set($field) {
            Ok(()) => {
                tracing::info!($field, $granted);
                Some($field)
            }
            Err(error) => {
                tracing::warn!($field, %error, $refused);
                None
            }
        })
    };
}

/// Apply `control.cpu` and `control.realtime_priority` to the calling thread.
pub fn apply(cfg: &ControlConfig) -> Granted {
    // Pinned first, then the scheduler (the fields are evaluated in this order).
    Granted {
        cpu: ask!(
            cfg.cpu,
            cpu,
            pin_to,
            "control thread pinned",
            "control.cpu: could not pin the control thread; it runs on any CPU"
        ),
        fifo_priority: ask!(
            cfg.realtime_priority,
            priority,
            fifo,
            "control thread runs SCHED_FIFO",
            "control.realtime_priority: SCHED_FIFO refused (needs CAP_SYS_NICE or \
             LimitRTPRIO); the control thread keeps the normal scheduler"
        ),
    }
}

#[cfg(target_os = "linux")]
fn pin_to(cpu: usize) -> Result<(), String> {
    use rustix::thread::{sched_setaffinity, CpuSet};
    if cpu >= CpuSet::MAX_CPU {
        return Err(format!("CPU {cpu} is beyond {}", CpuSet::MAX_CPU));
    }
    let mut set = CpuSet::new();
    set.set(cpu);
    sched_setaffinity(None, &set).map_err(|e| e.to_string())
}

#[cfg(not(target_os = "linux"))]
fn pin_to(_cpu: usize) -> Result<(), String> {
    Err("CPU pinning is only supported on Linux".into())
}

#[cfg(unix)]
fn fifo(priority: u8) -> Result<(), String> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
        ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    let value = ThreadPriorityValue::try_from(priority)?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| e.to_string())
}

#[cfg(not(unix))]
fn fifo(_priority: u8) -> Result<(), String> {
    Err("SCHED_FIFO is only supported on Unix".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn cfg(realtime_priority: Option<u8>, cpu: Option<usize>) -> ControlConfig {
        ControlConfig {
            cycle: Duration::from_millis(10),
            heartbeat_timeout: Duration::from_millis(500),
            shutdown_timeout: Duration::from_secs(1),
            realtime_priority,
            cpu,
        }
    }

    #[test]
    fn off_by_default_asks_for_nothing() {
        assert_eq!(apply(&cfg(None, None)), Granted::default());
    }

    /// Impossible requests end in a warning, never a panic, and nothing granted.
    #[test]
    fn refusals_are_survived() {
        let got = std::thread::spawn(|| apply(&cfg(None, Some(1_000_000))))
            .join()
            .unwrap();
        assert_eq!(got.cpu, None);
    }

    /// On a thread of its own (the scheduling change must not leak into the
    /// test harness): whatever the machine allows, the call returns.
    #[test]
    fn fifo_is_granted_or_refused_cleanly() {
        let got = std::thread::spawn(|| apply(&cfg(Some(10), Some(0))))
            .join()
            .unwrap();
        assert!(got.fifo_priority.is_none() || got.fifo_priority == Some(10));
        assert!(got.cpu.is_none() || got.cpu == Some(0));
    }
}
