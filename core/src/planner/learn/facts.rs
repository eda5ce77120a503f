//! The learned braking model as the shell persists it: facts about the model
//! `d_b = k·v²/(2a) + v·(τ_b + γ_b·a) + s_b`, not the fit's sums.
//!
//! A Gaussian belief about the coast coefficients θ = (τ_b, γ_b, s_b) in information
//! form: what the brakes measured so far say about θ on their own (`measured`,
//! with its `information` matrix, the inverse of its covariance per unit measurement
//! variance, forgetting included), beside the coefficients the planner uses
//! (`coast_delay_s` …: that belief with the priors and the configured table's
//! pseudo-measurement, [`BrakingFit`]). Directions in θ no brake varied in carry no
//! information; their measured coefficient is 0 (a ridge of [`RIDGE`] × the trace).
//! The regressors (v, v·a, 1) are the model's own, so the belief stays valid whatever
//! solver the fit uses: a change of the estimator is not a change of the file.

use serde::{Deserialize, Serialize};

use crate::planner::estimate::lsq::solve_spd;
use crate::planner::estimate::{BrakingFit, TableCoast};

/// The relative ridge that makes the information matrix invertible for the measured
/// coefficients (and back): `information + RIDGE·trace·I`.
pub const RIDGE: f64 = 1e-9;

/// What the brakes alone say about (τ_b, γ_b, s_b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasuredCoast {
    /// (τ_b s, γ_b s per m/s², s_b m) that best fit the measured coasts.
    pub coefficients: [f64; 3],
    /// Σw·φφᵀ over the brakes (w = 1/σ², forgetting included), φ = (v, v·a, 1).
    pub information: [[f64; 3]; 3],
}

/// The learned braking model, persisted (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedBraking {
    /// Coast time at a slow ramp τ_b, s.
    pub coast_delay_s: f64,
    /// Growth of the coast time with the ramp rate γ_b, s per m/s².
    pub coast_delay_s_per_mps2: f64,
    /// Constant part s_b (brake slide), m.
    pub slide_m: f64,
    /// Brakes measured since the last reset.
    pub measurements: u32,
    /// What those brakes say on their own, with its uncertainty.
    pub measured: MeasuredCoast,
    /// The drive delay the coast time was regularised towards, s.
    pub prior_delay_s: f64,
    /// The configured table's coast at v_min the fit included (a restore against
    /// another table or v_min is refused).
    pub table_coast: TableCoast,
}

fn ridged(information: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let trace: f64 = (0..3).map(|i| information[i][i]).sum();
    let mut m = *information;
    for (i, row) in m.iter_mut().enumerate() {
        row[i] += RIDGE * trace.max(f64::MIN_POSITIVE);
    }
    m
}

impl LearnedBraking {
    /// The facts of a fit; `None` when its sums do not give a belief (not finite, or
    /// not positive semi-definite).
    pub fn of(fit: &BrakingFit) -> Option<Self> {
        let coefficients = solve_spd(&ridged(&fit.normal), &fit.rhs)?;
        Some(Self {
            coast_delay_s: fit.delay_s,
            coast_delay_s_per_mps2: fit.ramp_delay_s_per_mps2,
            slide_m: fit.slide_m,
            measurements: fit.measurements,
            measured: MeasuredCoast {
                coefficients,
                information: fit.normal,
            },
            prior_delay_s: fit.prior_delay_s,
            table_coast: fit.table_coast,
        })
    }

    /// The fit these facts describe (its sums rebuilt from the belief).
    pub fn to_fit(&self) -> BrakingFit {
        let m = ridged(&self.measured.information);
        let th = self.measured.coefficients;
        let rhs = [0, 1, 2].map(|i| (0..3).map(|j| m[i][j] * th[j]).sum::<f64>());
        BrakingFit {
            delay_s: self.coast_delay_s,
            ramp_delay_s_per_mps2: self.coast_delay_s_per_mps2,
            slide_m: self.slide_m,
            prior_delay_s: self.prior_delay_s,
            table_coast: self.table_coast,
            normal: self.measured.information,
            rhs,
            measurements: self.measurements,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::estimate::BrakeMeasurement;

    const TABLE: TableCoast = TableCoast {
        v_mps: 0.1,
        a_mps2: 0.25,
        coast_m: 0.02,
    };

    /// A fit taught `brakes` (v_b, a, distance) one after the other.
    fn taught(brakes: &[(f64, f64, f64)]) -> BrakingFit {
        let mut fit: Option<BrakingFit> = None;
        for &(v_b_mps, a_mps2, distance_m) in brakes {
            let m = BrakeMeasurement {
                v_b_mps,
                a_mps2,
                ratio: 0.985,
                distance_m,
            };
            fit = Some(BrakingFit::learn(fit.as_ref(), m, 0.2, TABLE).expect("plausible"));
        }
        fit.expect("taught")
    }

    fn assert_same_fit(a: &BrakingFit, b: &BrakingFit) {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
        for i in 0..3 {
            assert!(close(a.rhs[i], b.rhs[i]), "rhs {:?} vs {:?}", a.rhs, b.rhs);
        }
        assert_eq!((a.normal, a.measurements), (b.normal, b.measurements));
        let coefficients = |f: &BrakingFit| [f.delay_s, f.ramp_delay_s_per_mps2, f.slide_m];
        for (x, y) in coefficients(a).into_iter().zip(coefficients(b)) {
            assert!(close(x, y), "{x} vs {y}");
        }
    }

    /// One brake (a rank-1 information matrix), brakes at one speed and ramp, and
    /// brakes at several: the facts give back the same fit, which re-solves to the
    /// same coefficients and learns the next brake the same way.
    #[test]
    fn facts_round_trip_a_fit_of_any_rank() {
        let cases: [&[(f64, f64, f64)]; 3] = [
            &[(0.1, 0.25, 0.041)],
            &[(0.1, 0.25, 0.041), (0.1, 0.25, 0.0405), (0.1, 0.25, 0.0412)],
            &[(0.1, 0.25, 0.041), (0.06, 0.03, 0.071), (0.1, 0.5, 0.032)],
        ];
        for brakes in cases {
            let fit = taught(brakes);
            let facts = LearnedBraking::of(&fit).expect("a belief");
            let back = facts.to_fit();
            assert_same_fit(&fit, &back);
            assert!(back.consistent(), "{brakes:?}");
            let again = back.resolved().expect("plausible");
            assert!((again.delay_s - fit.delay_s).abs() < 1e-9);
            let next = BrakeMeasurement {
                v_b_mps: 0.08,
                a_mps2: 0.1,
                ratio: 0.985,
                distance_m: 0.05,
            };
            let (a, b) = (
                BrakingFit::learn(Some(&fit), next, 0.2, TABLE).unwrap(),
                BrakingFit::learn(Some(&back), next, 0.2, TABLE).unwrap(),
            );
            assert_same_fit(&a, &b);
            // The measured coefficients of a full-rank belief are the brakes' own fit.
            if brakes.len() == 3 && brakes[1].0 != brakes[0].0 {
                let c = facts.measured.coefficients;
                let coast = |v: f64, a: f64| v * (c[0] + c[1] * a) + c[2];
                for &(v, a, d) in brakes {
                    let measured = d - 0.985 * v * v / (2.0 * a);
                    assert!((coast(v, a) - measured).abs() < 1e-6, "{v} {a}");
                }
            }
        }
    }

    /// The file form is the facts' field names, not the fit's sums.
    #[test]
    fn facts_serialise_as_coefficients_and_their_information() {
        let facts = LearnedBraking::of(&taught(&[(0.1, 0.25, 0.041)])).unwrap();
        let doc = toml::Value::try_from(facts).unwrap();
        for key in [
            "coast_delay_s",
            "coast_delay_s_per_mps2",
            "slide_m",
            "measured",
        ] {
            assert!(doc.get(key).is_some(), "{key} in {doc}");
        }
        assert!(doc.get("rhs").is_none() && doc.get("normal").is_none());
        assert!(doc["measured"].get("information").is_some());
    }
}
