//! Destinations and protected zones (`[[destinations]]`, `[[zones]]`): named
//! targets the PLC selects by number (command 6), and boxes the load must keep
//! clear of. Pure geometry and planning; the control cycle applies it
//! (`crate::control::route`).
//!
//! A zone constrains one or more axes with a `[min, max]` range each (a box in
//! the plane of the bridge and the trolley, or a band across the crane when it
//! constrains one axis); on an axis it does not constrain it spans everything.
//! The load is "in" a zone when, on every constrained axis, its position lies
//! strictly inside the range grown by the zone's `clearance_m` and by the sway
//! offset bound of the moment ([`sway_offset_bound_m`]): touching the grown
//! edge is allowed.
//!
//! A zone is a planning aid, not a safety function: the daemon keeps its own
//! plans out of it, the PLC's safety (limit switches, a safety PLC) still
//! guards the real crane (docs/ZONES.md).

pub mod listing;
mod sequence;

pub use sequence::{plan, AxisPath, Gate, NoClearPath, Plan, Start};

use crate::planner::G_MPS2;

/// Sway offset bound over the ideal peak `2·a·l/g` of a pendulum whose
/// suspension accelerates at `a` from rest (the planner's acceleration and
/// deceleration phases): ×1.25 for what the model leaves out (drive dead time
/// and lag, a residual sway the move starts with).
pub const SWAY_BOUND_FACTOR: f64 = 2.5;

/// The largest horizontal offset of the load from the trolley while an axis
/// accelerates or decelerates at `accel_mps2` on a `rope_length_m` rope, m:
/// [`SWAY_BOUND_FACTOR`]`·a·l/g` (`l·sin θ ≤ l·θ`, θ ≤ 2a/g for a step of
/// acceleration from rest, small angles).
pub fn sway_offset_bound_m(accel_mps2: f64, rope_length_m: f64) -> f64 {
    let b = SWAY_BOUND_FACTOR * accel_mps2.abs() * rope_length_m.abs() / G_MPS2;
    if b.is_finite() {
        b
    } else {
        0.0
    }
}

/// A validated `[[destinations]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Destination {
    /// 1..=65535 (0 is "none": the register's value before the PLC writes one).
    pub id: u16,
    pub name: String,
    /// Per axis in config order: the coordinate, m, or `None` when the
    /// destination does not define this axis (command 6 on it: result 10).
    pub coordinates_m: Vec<Option<f64>>,
}

/// A validated `[[zones]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    /// Optional number (shown with the name); unique when given.
    pub id: Option<u16>,
    pub name: String,
    /// Per axis in config order: `(min, max)`, m, min < max; `None`: the zone
    /// spans the whole axis.
    pub ranges_m: Vec<Option<(f64, f64)>>,
    /// How far the load keeps off the ranges, m (≥ 0).
    pub clearance_m: f64,
}

impl Zone {
    /// Whether a load anywhere in `extent` (per axis `(lo, hi)`, m, in config
    /// order) may be inside the zone grown by its clearance and `margin_m`.
    /// Axes missing from `extent` are taken as anywhere.
    pub fn meets(&self, extent: &[(f64, f64)], margin_m: f64) -> bool {
        self.ranges_m.iter().enumerate().all(|(i, r)| match r {
            None => true,
            Some((lo, hi)) => {
                let grow = self.clearance_m + margin_m;
                match extent.get(i) {
                    Some(&(a, b)) => a.min(b) < hi + grow && a.max(b) > lo - grow,
                    None => true,
                }
            }
        })
    }

    /// Whether the point `at` (per axis, m) is inside the zone grown by its
    /// clearance and `margin_m`.
    pub fn contains(&self, at: &[f64], margin_m: f64) -> bool {
        let extent: Vec<(f64, f64)> = at.iter().map(|&x| (x, x)).collect();
        self.meets(&extent, margin_m)
    }

    /// The grown range on axis `i`, if the zone constrains it.
    pub fn grown_range(&self, i: usize, margin_m: f64) -> Option<(f64, f64)> {
        let grow = self.clearance_m + margin_m;
        self.ranges_m
            .get(i)
            .copied()
            .flatten()
            .map(|(lo, hi)| (lo - grow, hi + grow))
    }

    /// `name` or `name (id N)`, for messages.
    pub fn label(&self) -> String {
        match self.id {
            Some(id) => format!("{:?} (id {id})", self.name),
            None => format!("{:?}", self.name),
        }
    }
}

/// The first zone that meets `extent` grown by `margin_m`, if any.
pub fn first_met<'z>(zones: &'z [Zone], extent: &[(f64, f64)], margin_m: f64) -> Option<&'z Zone> {
    zones.iter().find(|z| z.meets(extent, margin_m))
}

#[cfg(test)]
mod tests;
