//! # crane-sim (library)
//!
//! The simulated crane and the in-process runs built on it: what the
//! `crane-sim` binary, the benches and the closed-loop tests share. Pure and
//! seeded like the core it drives ([`crane_core`]): no sockets, no clocks.
//!
//! # Layout
//! - [`plant`]: simulated crane axis (drive, pendulum, laser) and commissioning.
//! - [`runner`]: closed-loop runs of a controller against the plant in simulated time.
//! - [`compare`]: the paper's Table 2, online vs offline vs PID.
//! - [`compare_profiles`]: `paper` vs `direct` vs the zero-sway time bound.
//! - [`ramp_step`]: a reference step as a PLC reading it sees it.
//!
//! The binary (`sim/main.rs` and the files beside it) is the simulated PLC: a
//! Modbus/TCP client playing scenarios against a real daemon, the `compare`
//! and `commission` commands, and the plots (plotters with an embedded DejaVu
//! font — the reason the plant and plots are not in the daemon: its dependency
//! tree has no plotting or font crates).

pub mod compare;
pub mod compare_profiles;
pub mod plant;
pub mod ramp_step;
pub mod runner;
