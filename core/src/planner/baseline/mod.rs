//! Baselines the paper compares against, behind the same [`super::SpeedController`]
//! trait so the runner and the benches can drive them like the online planner.

pub mod offline;
pub mod pid;

pub use offline::OfflinePlanner;
pub use pid::{PidController, PidGains};
