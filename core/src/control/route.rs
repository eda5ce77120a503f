//! Destinations and protected zones in the control cycle: before the axes
//! step, the router resolves command 6 to its destination's coordinate and
//! plans every move taken this cycle (commands 1 and 6) around the zones
//! ([`crate::zones::plan`]); while a sequenced move runs it releases the
//! waiting axis once its leader has passed the gate. Pure.
//!
//! - The axes whose `command_seq` changes in one cycle with command 1 or 6
//!   are planned together (the PLC writes them in one request). An axis that
//!   is moving already is not re-planned (the axis refuses the command with 6)
//!   and counts with the rest of its move.
//! - Command 6 with an unknown id, or with a destination that has no
//!   coordinate for the axis: result 10 on that axis (not latched).
//! - No clear path (the target or the start inside a grown zone, a single axis
//!   across a zone, neither order clear): result 9 on every axis of the group,
//!   nothing moves (not latched).
//! - A waiting axis (stage 12) starts when the leader's laser has passed the
//!   gate; if the leader comes to rest short of it (a stop, a fault, a refused
//!   command) the waiting axis starts only when its whole path is clear from
//!   where the leader stands, else its move is dropped (stage 0).
//!
//! The zones are grown by the clearance and by [`sway_offset_bound_m`] at the
//! largest acceleration of the axes involved and the rope length of the moment.

use super::axis::{AxisController, AxisIn, Shared};
pub use super::routed::Route;
use crate::config::Config;
use crate::contract::{command, CommandResult};
use crate::planner::sway_period_s;
use crate::zones::{self, sway_offset_bound_m, AxisPath, Destination, Gate, Start, Zone};

/// What the router needs of one axis's config.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RouteAxis {
    v_max_mps: f64,
    /// The drive's acceleration if configured (`direct`), else the paper's
    /// `v_max / T` at the rope length of the moment.
    a_max_mps2: Option<f64>,
    dead_time_s: f64,
    limits_m: (f64, f64),
}

impl RouteAxis {
    fn accel_mps2(&self, rope_m: f64) -> f64 {
        self.a_max_mps2
            .unwrap_or(self.v_max_mps / sway_period_s(rope_m))
    }
    fn duration_s(&self, distance_m: f64, rope_m: f64) -> f64 {
        distance_m.abs() / self.v_max_mps
            + self.v_max_mps / self.accel_mps2(rope_m)
            + self.dead_time_s
    }
}

/// A held move: where it goes and what releases it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    gate: Gate,
    from_m: f64,
    to_m: f64,
}

#[derive(Debug, Clone)]
pub struct Router {
    destinations: Vec<Destination>,
    zones: Vec<Zone>,
    axes: Vec<RouteAxis>,
    held: Vec<Option<Held>>,
}

impl Router {
    pub fn new(cfg: &Config) -> Self {
        Self {
            destinations: cfg.destinations.clone(),
            zones: cfg.zones.clone(),
            axes: cfg
                .axes
                .iter()
                .map(|a| RouteAxis {
                    v_max_mps: a.planner.v_max_mps(),
                    a_max_mps2: a.planner.a_max_mps2(),
                    dead_time_s: a.planner.dead_time_s(),
                    limits_m: (a.position_min_m, a.position_max_m),
                })
                .collect(),
            held: vec![None; cfg.axes.len()],
        }
    }

    /// The zones (for the console and manual mode).
    pub fn zones(&self) -> &[Zone] {
        &self.zones
    }

    /// The zones' growth for the sway offset at `rope_m`, over `axes`, m.
    fn margin_m(&self, rope_m: f64, moving: impl Iterator<Item = usize>) -> f64 {
        moving
            .filter_map(|i| self.axes.get(i))
            .map(|a| sway_offset_bound_m(a.accel_mps2(rope_m), rope_m))
            .fold(0.0, f64::max)
    }

    /// Decide `inputs[i].route` for every axis taking a command 1 or 6 this
    /// cycle; release or drop the held moves. Called before the axes step.
    pub fn route(&mut self, shared: &Shared, axes: &mut [AxisController], inputs: &mut [AxisIn]) {
        self.release(shared, axes, inputs);
        self.manual_limits(shared.rope_length_m, axes, inputs);
        let rope_m = shared.rope_length_m;
        let mut group: Vec<(usize, f64)> = Vec::new();
        for (i, (axis, input)) in axes.iter().zip(inputs.iter_mut()).enumerate() {
            input.route = Route::AsWritten;
            if !axis.takes_command(shared, input) {
                continue;
            }
            let target_m = match input.command {
                command::MOVE => input.target_m,
                command::DESTINATION => match self.destination_target(input.destination, i) {
                    Some(t) => t,
                    None => {
                        input.route = Route::Refuse(CommandResult::UnknownDestination);
                        continue;
                    }
                },
                _ => continue,
            };
            let lim = self.axes[i].limits_m;
            let plannable = target_m.is_finite()
                && (lim.0..=lim.1).contains(&target_m)
                && input.position_m.is_finite()
                && !axis.is_moving();
            if !plannable {
                // The axis refuses it (limits, moving, position): as written,
                // with the resolved target.
                if input.command == command::DESTINATION {
                    input.route = Route::Go { target_m };
                }
                continue;
            }
            if self.zones.is_empty() {
                input.route = Route::Go { target_m };
            } else {
                group.push((i, target_m));
            }
        }
        if group.is_empty() {
            return;
        }
        let paths: Vec<AxisPath> = axes
            .iter()
            .zip(inputs.iter())
            .enumerate()
            .map(|(i, (axis, input))| {
                let from_m = input.position_m;
                let (to_m, commanded) = match group.iter().find(|(g, _)| *g == i) {
                    Some(&(_, t)) => (t, true),
                    // Fixed: the rest of a move under way, where a joystick
                    // would stop, or where it stands.
                    None => (
                        axis.path_end_m()
                            .or(axis.manual_stop_m(from_m))
                            .unwrap_or(from_m),
                        false,
                    ),
                };
                AxisPath {
                    from_m,
                    to_m,
                    commanded,
                    duration_s: self.axes[i].duration_s(to_m - from_m, rope_m),
                }
            })
            .collect();
        let moving = (0..paths.len()).filter(|&i| paths[i].from_m != paths[i].to_m);
        let margin_m = self.margin_m(rope_m, moving);
        match zones::plan(&self.zones, &paths, margin_m) {
            Ok(plan) => {
                for &(i, target_m) in &group {
                    inputs[i].route = match plan.starts[i] {
                        Start::Now => Route::Go { target_m },
                        Start::After(gate) => {
                            self.held[i] = Some(Held {
                                gate,
                                from_m: paths[i].from_m,
                                to_m: target_m,
                            });
                            Route::Hold { target_m }
                        }
                    };
                }
            }
            Err(_) => {
                for &(i, _) in &group {
                    inputs[i].route = Route::Refuse(CommandResult::NoClearPath);
                }
            }
        }
    }

    /// Manual mode's soft limits at the zones' edges: for every zone that
    /// constrains axis `i` while every other axis it constrains is in its span
    /// (where it is or, moving, may still go: the joystick's predicted stop,
    /// the rest of a positioning move), the joystick stops before the edge
    /// grown by clearance and the sway bound on the side it is on. Moving away
    /// is never limited. Allocates nothing (every control cycle).
    fn manual_limits(&self, rope_m: f64, axes: &mut [AxisController], inputs: &[AxisIn]) {
        if self.zones.is_empty() {
            return;
        }
        let extent = |axes: &[AxisController], j: usize| -> (f64, f64) {
            let p = inputs.get(j).map_or(f64::NAN, |x| x.position_m);
            let end = axes
                .get(j)
                .and_then(|a| a.manual_stop_m(p).or(a.path_end_m()))
                .unwrap_or(p);
            (p.min(end), p.max(end))
        };
        for i in 0..axes.len() {
            if axes[i].mode() != crate::contract::Mode::Manual {
                continue;
            }
            let p = inputs.get(i).map_or(f64::NAN, |x| x.position_m);
            let margin = self.margin_m(rope_m, std::iter::once(i));
            let mut limits: Option<(f64, f64)> = None;
            for z in &self.zones {
                let Some((lo, hi)) = z.grown_range(i, margin) else {
                    continue;
                };
                let others_in_span = (0..axes.len()).filter(|&j| j != i).all(|j| {
                    z.grown_range(j, margin).is_none_or(|(a, b)| {
                        let (x0, x1) = extent(axes, j);
                        x0 < b && x1 > a
                    })
                });
                if !others_in_span || !p.is_finite() {
                    continue;
                }
                let l = limits.get_or_insert((f64::NEG_INFINITY, f64::INFINITY));
                if p <= lo {
                    l.1 = l.1.min(lo);
                } else if p >= hi {
                    l.0 = l.0.max(hi);
                }
            }
            axes[i].set_zone_limits(limits);
        }
    }

    /// The coordinate of destination `id` on axis `i`, if both exist.
    fn destination_target(&self, id: u16, i: usize) -> Option<f64> {
        self.destinations
            .iter()
            .find(|d| d.id == id)
            .and_then(|d| d.coordinates_m.get(i).copied().flatten())
    }

    /// Start the held moves whose gate is passed; drop those whose leader
    /// came to rest with the path still blocked.
    fn release(&mut self, shared: &Shared, axes: &mut [AxisController], inputs: &[AxisIn]) {
        for i in 0..self.held.len() {
            let Some(h) = self.held[i] else { continue };
            let Some(axis) = axes.get(i) else { continue };
            if !axis.is_held() {
                // Cancelled (command 2, a fault): nothing left to release.
                self.held[i] = None;
                continue;
            }
            let leader = h.gate.leader;
            let Some(lead_at_m) = inputs.get(leader).map(|x| x.position_m) else {
                continue;
            };
            let lead_moving = axes.get(leader).is_some_and(AxisController::is_moving);
            let go = if h.gate.passed(lead_at_m) {
                true
            } else if lead_moving {
                continue;
            } else {
                // The leader stopped short: go only if the whole path is clear
                // with every other axis where it stands (or still goes).
                let mut extent: Vec<(f64, f64)> = axes
                    .iter()
                    .zip(inputs)
                    .map(|(a, x)| {
                        let end = a
                            .path_end_m()
                            .or(a.manual_stop_m(x.position_m))
                            .unwrap_or(x.position_m);
                        (x.position_m.min(end), x.position_m.max(end))
                    })
                    .collect();
                extent[i] = (h.from_m.min(h.to_m), h.from_m.max(h.to_m));
                let margin = self.margin_m(shared.rope_length_m, [i, leader].into_iter());
                zones::first_met(&self.zones, &extent, margin).is_none()
            };
            self.held[i] = None;
            if let Some(axis) = axes.get_mut(i) {
                if go {
                    axis.release_held(shared, &inputs[i]);
                } else {
                    axis.drop_held();
                }
            }
        }
    }
}

#[cfg(test)]
#[path = "route_tests.rs"]
mod tests;
