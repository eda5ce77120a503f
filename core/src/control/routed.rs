//! What the router ([`super::route`]) decided for one axis's command this
//! cycle: the axis ([`super::axis`]) executes it. A module of its own so the
//! router may know the axis and the axis only this decision.

use crate::contract::CommandResult;

/// What the router decided for an axis's command this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Route {
    /// Nothing to decide (no command 1/6 taken, or no zones and command 1):
    /// the command as written.
    #[default]
    AsWritten,
    /// Move to `target_m` now.
    Go { target_m: f64 },
    /// Accept a move to `target_m` and hold it until released (stage 12).
    Hold { target_m: f64 },
    /// Refuse with this result (9 or 10); nothing moves.
    Refuse(CommandResult),
}
