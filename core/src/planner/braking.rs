//! Braking distance table (paper Table 1): braking speed v_b → distance d_b.
//!
//! The drive's coasting after a brake command cannot be modelled well enough, so
//! the crane's measured table is interpolated instead. Input comes from the config,
//! so the constructor refuses anything that would make the interpolation
//! meaningless and names the offending entry.

/// A validated, ascending table of (v_b m/s, d_b m).
///
/// Between points the distance is interpolated linearly. Outside the table it is
/// extrapolated linearly from the nearest end segment and clamped at ≥ 0 (a
/// single-point table scales proportionally with v through the origin).
#[derive(Debug, Clone, PartialEq)]
pub struct BrakingTable {
    points: Vec<(f64, f64)>,
}

/// What is wrong with a braking table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BrakingTableError {
    #[error("braking table is empty")]
    Empty,
    #[error("braking table entry {index}: ({v_b_mps}, {d_b_m}) is not finite")]
    NonFinite {
        index: usize,
        v_b_mps: f64,
        d_b_m: f64,
    },
    #[error("braking table entry {index}: braking speed {v_b_mps} m/s must be > 0")]
    NonPositiveSpeed { index: usize, v_b_mps: f64 },
    #[error("braking table entry {index}: braking distance {d_b_m} m must be > 0")]
    NonPositiveDistance { index: usize, d_b_m: f64 },
    #[error(
        "braking table entry {index}: speed {v_b_mps} m/s is not above the previous {previous_mps} m/s (list entries by ascending speed)"
    )]
    NotAscending {
        index: usize,
        v_b_mps: f64,
        previous_mps: f64,
    },
}

impl BrakingTable {
    /// Validate a table given as ascending `(v_b_mps, d_b_m)` pairs.
    pub fn new(points: Vec<(f64, f64)>) -> Result<Self, BrakingTableError> {
        if points.is_empty() {
            return Err(BrakingTableError::Empty);
        }
        let mut previous: Option<f64> = None;
        for (index, &(v_b_mps, d_b_m)) in points.iter().enumerate() {
            if !v_b_mps.is_finite() || !d_b_m.is_finite() {
                return Err(BrakingTableError::NonFinite {
                    index,
                    v_b_mps,
                    d_b_m,
                });
            }
            if v_b_mps <= 0.0 {
                return Err(BrakingTableError::NonPositiveSpeed { index, v_b_mps });
            }
            if d_b_m <= 0.0 {
                return Err(BrakingTableError::NonPositiveDistance { index, d_b_m });
            }
            if let Some(previous_mps) = previous {
                if v_b_mps <= previous_mps {
                    return Err(BrakingTableError::NotAscending {
                        index,
                        v_b_mps,
                        previous_mps,
                    });
                }
            }
            previous = Some(v_b_mps);
        }
        Ok(Self { points })
    }

    /// The table as given (ascending speed).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Braking distance from speed `v_b_mps` (its magnitude), m, ≥ 0.
    /// A non-finite speed gives the distance at the first point (never NaN).
    pub fn distance_m(&self, v_b_mps: f64) -> f64 {
        let v = if v_b_mps.is_finite() {
            v_b_mps.abs()
        } else {
            self.points.first().map_or(0.0, |p| p.0)
        };
        let d = match self.points.as_slice() {
            [] => 0.0,
            [(v0, d0)] => d0 * v / v0,
            pts => {
                // Segment containing v, or the end segment for extrapolation.
                let i = pts
                    .windows(2)
                    .position(|w| v <= w[1].0)
                    .unwrap_or(pts.len() - 2);
                let ((va, da), (vb, db)) = (pts[i], pts[i + 1]);
                da + (db - da) * (v - va) / (vb - va)
            }
        };
        d.max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> BrakingTable {
        BrakingTable::new(vec![
            (0.08, 0.017),
            (0.10, 0.020),
            (0.12, 0.024),
            (0.15, 0.030),
        ])
        .unwrap()
    }

    /// `t` gives `distance_m` at `speed_mps` (to 1e-12).
    fn brakes_in(t: &BrakingTable, speed_mps: f64, distance_m: f64) -> bool {
        (t.distance_m(speed_mps) - distance_m).abs() < 1e-12
    }

    #[test]
    fn interpolates_and_hits_points() {
        let t = paper();
        for (v, d) in [(0.10, 0.020), (0.15, 0.030), (0.11, 0.022), (-0.11, 0.022)] {
            assert!(brakes_in(&t, v, d), "at {v} m/s");
        }
    }

    #[test]
    fn extrapolates_from_end_segments_clamped() {
        let t = paper();
        // Below: slope 0.15 from (0.08, 0.017).
        assert!(brakes_in(&t, 0.06, 0.014));
        assert!(brakes_in(&t, 0.0, 0.005));
        // Above: slope 0.2 from (0.15, 0.030).
        assert!(brakes_in(&t, 0.20, 0.040));
        let steep = BrakingTable::new(vec![(0.1, 0.01), (0.2, 0.05)]).unwrap();
        assert_eq!(steep.distance_m(0.0), 0.0);
        assert!(t.distance_m(f64::NAN).is_finite());
    }

    #[test]
    fn single_point_is_proportional() {
        let t = BrakingTable::new(vec![(0.1, 0.02)]).unwrap();
        assert!(brakes_in(&t, 0.05, 0.01));
    }

    #[test]
    fn refuses_bad_tables_naming_the_entry() {
        assert_eq!(BrakingTable::new(vec![]), Err(BrakingTableError::Empty));
        assert!(matches!(
            BrakingTable::new(vec![(0.1, 0.02), (f64::NAN, 0.03)]),
            Err(BrakingTableError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            BrakingTable::new(vec![(0.0, 0.02)]),
            Err(BrakingTableError::NonPositiveSpeed { index: 0, .. })
        ));
        assert!(matches!(
            BrakingTable::new(vec![(0.1, 0.02), (0.2, -0.01)]),
            Err(BrakingTableError::NonPositiveDistance { index: 1, .. })
        ));
        let e = BrakingTable::new(vec![(0.12, 0.024), (0.10, 0.020)]).unwrap_err();
        assert!(matches!(
            e,
            BrakingTableError::NotAscending { index: 1, .. }
        ));
        assert!(e.to_string().contains("ascending"));
    }
}
