//! Keeping what the planner learned about the crane across restarts.
//!
//! The planner (`planner::learn`) identifies each axis's effective delay, speed
//! ratio and braking distances; this module persists them in one small JSON
//! file per daemon, `<learning.state_dir>/learned.json`:
//!
//! - [`store`] (pure): the versioned file format, the per-axis fingerprint of
//!   the configured values a state was learned against, and the decision what
//!   to restore (a changed braking table, its rope length or `dead_time_s`
//!   discards that axis's state).
//! - [`file`]: atomic write (temp file in the same directory, fsync, rename,
//!   fsync of the directory) and read.
//! - [`writer`]: the writer thread. The control thread never touches a file: it
//!   hands each new state over a bounded channel with a non-blocking
//!   `try_send`, and the writer coalesces and writes.
//! - [`startup`]: what the daemon does at start (lock, load, check, log).
//! - [`lock`]: one state directory, one daemon (an OS file lock with the PID).
//! - [`show`], [`reset`]: `crane-planner learned show | reset`.

pub mod file;
pub mod lock;
pub mod reset;
pub mod show;
pub mod startup;
pub mod store;
pub mod writer;

pub use store::{AxisRestore, Fingerprint, StateFile, StoreError, FILE_NAME};
pub use writer::{PersistRequest, StateWriter};

/// The learned state the learning tests store: a delay and a speed ratio learned
/// from `moves` moves, no braking table.
#[cfg(test)]
pub(crate) fn test_state(moves: u16) -> crane_core::planner::learn::LearnedState {
    crane_core::planner::learn::LearnedState {
        delay_s: Some(0.2),
        speed_ratio: Some(0.985),
        braking: None,
        moves,
    }
}
