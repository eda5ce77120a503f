//! The control cycle: per-axis command handshake, supervision, fault latching
//! and planner, run every `control.cycle_ms`.
//!
//! [`cycle`], [`axis`], [`supervision`] and [`watchdog`] are pure and carry the
//! tests; the thin loop that moves data between the register image and the
//! cycle on a dedicated thread is the daemon's (`crane_planner::control::task`).

pub mod axis;
pub mod cycle;
pub mod fault;
pub mod motion;
pub mod route;
pub mod routed;
pub mod stopping;
pub mod supervision;
pub mod watchdog;

pub use cycle::ControlCycle;
pub use fault::{Fault, FaultCode};

#[cfg(test)]
mod commission_tests;
#[cfg(test)]
mod manual_tests;
#[cfg(test)]
mod sway_tests;
#[cfg(test)]
mod tests;
