//! The control thread: the thin loop that runs the pure control cycle
//! ([`crane_core::control`]) every `control.cycle_ms` on a dedicated OS thread,
//! moving data between the register image and the cycle.
//!
//! - [`task`]: the loop (fixed time grid, lateness, learned-state persistence,
//!   the console hook).
//! - [`realtime`]: optional real-time scheduling (SCHED_FIFO, CPU pinning).
//! - [`jitter`]: wake-up lateness as an allocation-free histogram.

pub mod jitter;
pub mod realtime;
pub mod task;
