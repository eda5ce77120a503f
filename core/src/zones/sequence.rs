//! Sequencing a positioning move around the protected zones.
//!
//! The strategy, chosen so that it holds whatever the axes' speeds turn out to
//! be (slip, dead time, a stop commanded half-way), not only for the planned
//! time profiles: each axis moves monotonically from where it is to its
//! target, so while it runs it stays inside that interval. A plan is a start
//! condition per axis:
//! - all at once, when the box spanned by every axis's start and target (the
//!   load may be anywhere in it) keeps clear of every grown zone;
//! - else, for two commanded axes, one *leads* and the other starts when the
//!   leader's position has passed a *gate*: the first point of its path from
//!   which the rest of it, combined with the whole of the other axis's path,
//!   keeps clear. Until then the other axis stands at its start; so the plan
//!   is clear if the leader's path at the other's start is clear, the gated
//!   box is clear, and (contained in it) the column at the leader's target.
//!   Both orders are tried; the one with the shorter estimated total time wins.
//!
//! Anything else (the target or the start inside a grown zone, one commanded
//! axis whose path crosses a zone, neither order clear, more than two axes
//! to sequence) is refused: nothing moves. Axes that are not commanded are
//! fixed: at their position, or over the rest of a move already running.

use super::{first_met, Zone};

/// One axis of a plan request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisPath {
    /// Where the axis is, m.
    pub from_m: f64,
    /// Where it goes, m (`from_m` for an axis that stays).
    pub to_m: f64,
    /// Commanded now (may be gated); `false`: its path is fixed and runs as it does.
    pub commanded: bool,
    /// Estimated time of its move, s (only to choose the faster order).
    pub duration_s: f64,
}

impl AxisPath {
    fn extent(&self) -> (f64, f64) {
        (self.from_m.min(self.to_m), self.from_m.max(self.to_m))
    }
    fn moves(&self) -> bool {
        self.from_m != self.to_m
    }
}

/// When an axis starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    Now,
    /// Once the leader has passed the gate.
    After(Gate),
}

/// "Axis `leader`'s position has reached `position_m` in its direction of travel."
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    pub leader: usize,
    pub position_m: f64,
    /// The leader travels towards larger positions.
    pub increasing: bool,
}

impl Gate {
    /// True once the leader at `position_m` has reached the gate.
    pub fn passed(&self, position_m: f64) -> bool {
        if self.increasing {
            position_m >= self.position_m
        } else {
            position_m <= self.position_m
        }
    }
}

/// A clear plan: per axis (request order) when it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub starts: Vec<Start>,
    /// Estimated time until the last axis arrives, s.
    pub estimated_s: f64,
}

/// No order keeps the load clear (result 9); `zone` is the one in the way.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no path keeps the load clear of zone {zone}")]
pub struct NoClearPath {
    pub zone: String,
}

/// Plan a move of `paths` (one per axis, config order) clear of `zones`
/// grown by `margin_m` (the sway offset bound) on top of their clearance.
pub fn plan(zones: &[Zone], paths: &[AxisPath], margin_m: f64) -> Result<Plan, NoClearPath> {
    let blocked = |z: &Zone| NoClearPath { zone: z.label() };
    let point = |f: fn(&AxisPath) -> f64| -> Vec<(f64, f64)> {
        paths.iter().map(|p| (f(p), f(p))).collect()
    };
    // The start counts with the clearance only: the load hangs still there.
    for (at, margin) in [(point(|p| p.to_m), margin_m), (point(|p| p.from_m), 0.0)] {
        if let Some(z) = first_met(zones, &at, margin) {
            return Err(blocked(z));
        }
    }
    let all: Vec<(f64, f64)> = paths.iter().map(AxisPath::extent).collect();
    let longest_s = paths
        .iter()
        .filter(|p| p.moves())
        .map(|p| p.duration_s)
        .fold(0.0, f64::max);
    let Some(in_the_way) = first_met(zones, &all, margin_m) else {
        return Ok(Plan {
            starts: vec![Start::Now; paths.len()],
            estimated_s: longest_s,
        });
    };
    let commanded: Vec<usize> = (0..paths.len())
        .filter(|&i| paths[i].commanded && paths[i].moves())
        .collect();
    let &[a, b] = commanded.as_slice() else {
        return Err(blocked(in_the_way));
    };
    [(a, b), (b, a)]
        .into_iter()
        .filter_map(|(lead, other)| gated(zones, paths, margin_m, lead, other))
        .min_by(|x, y| x.estimated_s.total_cmp(&y.estimated_s))
        .ok_or_else(|| blocked(in_the_way))
}

/// The plan where `other` waits for `lead` to pass its gate, if it is clear.
fn gated(
    zones: &[Zone],
    paths: &[AxisPath],
    margin_m: f64,
    lead: usize,
    other: usize,
) -> Option<Plan> {
    let (l, o) = (paths[lead], paths[other]);
    let all: Vec<(f64, f64)> = paths.iter().map(AxisPath::extent).collect();
    let with = |lead_extent: (f64, f64), other_extent: (f64, f64)| {
        let mut e = all.clone();
        e[lead] = lead_extent;
        e[other] = other_extent;
        e
    };
    // Phase 1: the leader's whole path, the other at its start.
    if first_met(zones, &with(l.extent(), (o.from_m, o.from_m)), margin_m).is_some() {
        return None;
    }
    let increasing = l.to_m > l.from_m;
    // The gate: past every zone the full box meets (each constrains the
    // leader's axis, or the column at its target would meet it too).
    let full = with(l.extent(), o.extent());
    let mut gate_m = l.from_m;
    for z in zones.iter().filter(|z| z.meets(&full, margin_m)) {
        let (lo, hi) = z.grown_range(lead, margin_m)?;
        gate_m = if increasing {
            gate_m.max(hi)
        } else {
            gate_m.min(lo)
        };
    }
    let rest = (gate_m.min(l.to_m), gate_m.max(l.to_m));
    let gated_box = with(rest, o.extent());
    if first_met(zones, &gated_box, margin_m).is_some() {
        return None;
    }
    let travelled = ((gate_m - l.from_m) / (l.to_m - l.from_m)).clamp(0.0, 1.0);
    let estimated_s = (l.duration_s).max(travelled * l.duration_s + o.duration_s);
    let mut starts = vec![Start::Now; paths.len()];
    starts[other] = Start::After(Gate {
        leader: lead,
        position_m: gate_m,
        increasing,
    });
    Some(Plan {
        starts,
        estimated_s,
    })
}

#[cfg(test)]
#[path = "sequence_tests.rs"]
mod tests;
