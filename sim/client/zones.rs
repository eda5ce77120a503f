//! The simulated load against the daemon's protected zones, every PLC
//! cycle: the load is the plant's true trolley position plus the rope's
//! horizontal offset `l·sin θ`, per axis; a zone is grown by its clearance
//! (the daemon's planning margin for the sway is not added: the check is on
//! the load itself).

use crane_core::zones::Zone;

use crate::report::ZoneReport;

pub(super) struct ZoneWatch {
    zones: Vec<Zone>,
    /// (distance m, zone label, t s) of the closest approach.
    closest: Option<(f64, String, f64)>,
    entered: Option<String>,
}

impl ZoneWatch {
    pub(super) fn new(zones: Vec<Zone>) -> Self {
        Self {
            zones,
            closest: None,
            entered: None,
        }
    }

    /// One PLC cycle: `load_m` per axis (config order) at scenario time `t_s`.
    pub(super) fn observe(&mut self, t_s: f64, load_m: &[f64]) {
        for z in &self.zones {
            let d = distance_m(z, load_m);
            if self.closest.as_ref().is_none_or(|c| d < c.0) {
                self.closest = Some((d, z.label(), t_s));
            }
            if self.entered.is_none() && z.contains(load_m, 0.0) {
                let at: Vec<String> = load_m.iter().map(|x| format!("{x:.3}")).collect();
                self.entered = Some(format!(
                    "zones: the load entered zone {} at {t_s:.2} s, at ({}) m",
                    z.label(),
                    at.join(", ")
                ));
            }
        }
    }

    pub(super) fn report(&self) -> Option<ZoneReport> {
        let (closest_m, closest_zone, closest_t_s) = self.closest.clone()?;
        Some(ZoneReport {
            closest_m,
            closest_zone,
            closest_t_s,
            entered: self.entered.clone(),
        })
    }
}

/// Euclidean distance from `at` to the zone grown by its clearance, m
/// (0 inside; axes the zone does not constrain count as inside).
fn distance_m(z: &Zone, at: &[f64]) -> f64 {
    let mut sq = 0.0;
    for (i, &x) in at.iter().enumerate() {
        if let Some((lo, hi)) = z.grown_range(i, 0.0) {
            let out = (lo - x).max(x - hi).max(0.0);
            sq += out * out;
        }
    }
    sq.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_approach_and_entry_are_recorded() {
        let z = Zone {
            id: None,
            name: "press".into(),
            ranges_m: vec![Some((10.0, 14.0)), Some((3.0, 6.0))],
            clearance_m: 0.2,
        };
        let mut w = ZoneWatch::new(vec![z]);
        w.observe(0.0, &[5.0, 1.0]);
        w.observe(1.0, &[15.2, 4.0]);
        let r = w.report().unwrap();
        assert!(
            (r.closest_m - 1.0).abs() < 1e-9 && r.closest_t_s == 1.0,
            "{r:?}"
        );
        assert!(r.entered.is_none());
        w.observe(2.0, &[14.1, 4.0]);
        let r = w.report().unwrap();
        assert_eq!(r.closest_m, 0.0);
        assert!(r
            .entered
            .unwrap()
            .contains("entered zone \"press\" at 2.00 s"));
        assert!(ZoneWatch::new(vec![]).report().is_none());
    }
}
