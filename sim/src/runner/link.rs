//! The optional PLC link of a closed-loop run: the laser as a PLC delivers it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crane_core::planner::LaserSample;

use crate::plant::Plant;

/// A PLC between the laser and the controller, as over Modbus: the PLC samples the
/// laser every `period_s` at its own phase and the value reaches the controller
/// `latency_s + U(0, jitter_s)` later, in order (a late value holds back the ones
/// behind it), so the controller sometimes sees a value twice or skips one. With
/// `reference_at_scan` the drive also gets the controller's reference only at the PLC's
/// scans (the PLC reads it in the same exchange, as over Modbus), held between them.
/// Each value the controller reads is stamped with the instant it landed (as the
/// daemon stamps a value with the arrival of its Modbus write); a value that lands
/// unchanged keeps the stamp of its first landing (the same sample rewritten).
/// With `stall` the PLC stops scanning (once, or `count` times `every_s` apart), as a
/// PLC (or crane-sim under load) whose cycle runs late: no laser value is taken and no
/// reference read meanwhile, and its cycle then resumes from the stall's end, at a new
/// phase against the controller's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlcLink {
    pub period_s: f64,
    /// PLC sampling phase after the move command, s.
    pub phase_s: f64,
    pub latency_s: f64,
    pub jitter_s: f64,
    pub seed: u64,
    /// The drive follows the reference the PLC read at its last scan (else the
    /// controller's reference directly).
    pub reference_at_scan: bool,
    pub stall: Option<PlcStall>,
}

/// Stalls of the PLC's cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlcStall {
    /// When the first starts, after the move command, s.
    pub at_s: f64,
    /// How long each lasts, s.
    pub len_s: f64,
    /// How many (0 or 1: one).
    pub count: u32,
    /// From one stall's start to the next's, s.
    pub every_s: f64,
}

/// The PLC link's samples in flight.
pub(super) struct LinkState {
    link: PlcLink,
    rng: ChaCha8Rng,
    next_sample_s: f64,
    in_flight: std::collections::VecDeque<(f64, f64)>,
    seen_m: f64,
    /// When `seen_m` first landed, s.
    seen_stamp_s: f64,
    /// The reference the PLC read at its last scan.
    held_ref_mps: f64,
    /// The next stall still to come: (start, end), s, and how many follow it.
    stall: Option<(f64, f64)>,
    stalls_left: u32,
    stall_every_s: f64,
}

impl LinkState {
    pub(super) fn new(link: PlcLink, t_start: f64, laser_m: f64) -> Self {
        Self {
            link,
            rng: ChaCha8Rng::seed_from_u64(link.seed),
            next_sample_s: t_start + link.phase_s,
            in_flight: Default::default(),
            seen_m: laser_m,
            seen_stamp_s: t_start,
            held_ref_mps: 0.0,
            stall: link
                .stall
                .map(|s| (t_start + s.at_s, t_start + s.at_s + s.len_s)),
            stalls_left: link.stall.map_or(0, |s| s.count.saturating_sub(1)),
            stall_every_s: link.stall.map_or(0.0, |s| s.every_s),
        }
    }
    /// Advance the plant by `dt_s`, sampling the laser at the PLC's instants.
    pub(super) fn step(&mut self, plant: &mut Plant, dt_s: f64, ref_mps: f64) {
        let end_s = plant.time_s() + dt_s;
        while end_s - plant.time_s() > 1e-12 {
            if let Some((from_s, to_s)) = self.stall {
                if self.next_sample_s >= from_s {
                    self.next_sample_s = self.next_sample_s.max(to_s);
                    self.stall = (self.stalls_left > 0)
                        .then_some((from_s + self.stall_every_s, to_s + self.stall_every_s));
                    self.stalls_left = self.stalls_left.saturating_sub(1);
                }
            }
            let h = (end_s - plant.time_s()).min((self.next_sample_s - plant.time_s()).max(0.0));
            let drive_ref = if self.link.reference_at_scan {
                self.held_ref_mps
            } else {
                ref_mps
            };
            if h > 1e-12 {
                plant.step(h, drive_ref);
            }
            if self.next_sample_s - plant.time_s() <= 1e-12 {
                self.held_ref_mps = ref_mps;
                let jitter = if self.link.jitter_s > 0.0 {
                    self.rng.random_range(0.0..self.link.jitter_s)
                } else {
                    0.0
                };
                let at = plant.time_s() + self.link.latency_s + jitter;
                self.in_flight.push_back((at, plant.laser_position_m()));
                self.next_sample_s += self.link.period_s;
            }
        }
    }
    /// The newest value delivered by `now_s`, stamped with its first landing.
    pub(super) fn seen_at(&mut self, now_s: f64) -> LaserSample {
        while let Some(&(at, x)) = self.in_flight.front() {
            if at > now_s {
                break;
            }
            if x != self.seen_m {
                self.seen_stamp_s = at;
            }
            self.seen_m = x;
            self.in_flight.pop_front();
        }
        LaserSample {
            position_m: self.seen_m,
            stamp_s: self.seen_stamp_s,
        }
    }
}
