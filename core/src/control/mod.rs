//! The control cycle: per-axis command handshake, supervision, fault latching
//! and planner, run every `control.cycle_ms`.
//!
//! [`cycle`], [`axis`], [`supervision`] and [`watchdog`] are pure and carry the
//! tests; [`task`] is the thin loop that moves data between the register image
//! and the cycle on a dedicated thread.

pub mod axis;
pub mod cycle;
pub mod fault;
pub mod jitter;
pub mod realtime;
pub mod supervision;
pub mod task;
pub mod watchdog;

pub use cycle::ControlCycle;
pub use fault::{Fault, FaultCode};

#[cfg(test)]
mod learn_tests;
#[cfg(test)]
mod tests;
