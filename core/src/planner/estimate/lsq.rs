//! Least squares: the moments of a linear model and the one small symmetric
//! positive-definite solve every fit in the core and in crane-sim goes through.
//!
//! Every estimator here fits a model that is linear in its few parameters
//! (`x = θ·φ`, N ≤ 3): it keeps the normal equations' moments `Σφφᵀ`, `Σφ·x`
//! (O(1) per sample, no allocation) and solves `(Σφφᵀ)·θ = Σφ·x` once when it needs
//! θ. The normal matrix is symmetric positive (semi)definite by construction, so
//! one Cholesky factorisation serves all of them: no pivoting, no determinant, and
//! its inverse is the parameters' covariance up to the residual variance.
//!
//! **The singularity rule** ([`PIVOT_FLOOR`]): pivot `i` (the part of regressor
//! `i`'s moment that the earlier regressors do not explain, `mᵢᵢ·(1 − R²ᵢ)`) must be
//! finite and above `PIVOT_FLOOR·mᵢᵢ`. Relative, so it does not depend on units or
//! on the number of samples; it refuses samples that cannot tell the regressors
//! apart (all at one time, a constant regressor beside the intercept) and any
//! non-finite moment.

/// Least pivot of a usable factorisation, relative to its diagonal entry
/// (`1 − R²` of a regressor against the earlier ones).
pub const PIVOT_FLOOR: f64 = 1e-12;

/// The Cholesky factor `L` (lower triangular, `m = L·Lᵀ`) of an N×N SPD matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cholesky<const N: usize> {
    l: [[f64; N]; N],
    /// The smallest pivot relative to its diagonal entry (`min 1 − R²ᵢ`).
    min_relative_pivot: f64,
}

impl<const N: usize> Cholesky<N> {
    /// Factor `m` (only its lower triangle is read); `None` when a pivot breaks the
    /// singularity rule (module docs).
    pub fn factor(m: &[[f64; N]; N]) -> Option<Self> {
        let mut l = [[0.0f64; N]; N];
        let mut min_relative_pivot = f64::INFINITY;
        for i in 0..N {
            for j in 0..=i {
                let dot: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let d = m[i][i] - dot;
                    if !(d.is_finite() && d > PIVOT_FLOOR * m[i][i] && d > 0.0) {
                        return None;
                    }
                    min_relative_pivot = min_relative_pivot.min(d / m[i][i]);
                    l[i][i] = d.sqrt();
                } else {
                    l[i][j] = (m[i][j] - dot) / l[j][j];
                }
            }
        }
        Some(Self {
            l,
            min_relative_pivot,
        })
    }

    /// The smallest `1 − R²` of a regressor against the earlier ones: how well the
    /// samples tell the regressors apart (1 for orthogonal ones).
    pub fn min_relative_pivot(&self) -> f64 {
        self.min_relative_pivot
    }

    /// Solve `m·x = r`; `None` for a non-finite result.
    pub fn solve(&self, r: &[f64; N]) -> Option<[f64; N]> {
        let l = &self.l;
        // L·y = r, then Lᵀ·x = y.
        let mut y = [0.0f64; N];
        for i in 0..N {
            y[i] = (r[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
        }
        let mut x = [0.0f64; N];
        for i in (0..N).rev() {
            x[i] = (y[i] - (i + 1..N).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }

    /// `m⁻¹` (symmetric): the parameters' covariance per unit residual variance.
    pub fn inverse(&self) -> [[f64; N]; N] {
        let mut inv = [[0.0f64; N]; N];
        for j in 0..N {
            let mut e = [0.0f64; N];
            e[j] = 1.0;
            let col = self.solve(&e).unwrap_or([f64::NAN; N]);
            for i in 0..N {
                inv[i][j] = col[i];
            }
        }
        inv
    }
}

/// Solve `m·x = r` for a symmetric positive-definite `m`; `None` when the
/// singularity rule refuses it (module docs) or the result is not finite.
pub fn solve_spd<const N: usize>(m: &[[f64; N]; N], r: &[f64; N]) -> Option<[f64; N]> {
    Cholesky::factor(m)?.solve(r)
}

/// The normal equations' moments of `x = θ·φ` over the samples added so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments<const N: usize> {
    /// Σφφᵀ.
    pub normal: [[f64; N]; N],
    /// Σφ·x.
    pub rhs: [f64; N],
    /// Samples added.
    pub n: f64,
}

impl<const N: usize> Default for Moments<N> {
    fn default() -> Self {
        Self {
            normal: [[0.0; N]; N],
            rhs: [0.0; N],
            n: 0.0,
        }
    }
}

impl<const N: usize> Moments<N> {
    /// Add one sample `x` at regressors `phi`.
    pub fn add(&mut self, phi: [f64; N], x: f64) {
        for i in 0..N {
            for j in 0..N {
                self.normal[i][j] += phi[i] * phi[j];
            }
            self.rhs[i] += phi[i] * x;
        }
        self.n += 1.0;
    }

    /// The factorised normal matrix; `None` under the singularity rule.
    pub fn factor(&self) -> Option<Cholesky<N>> {
        Cholesky::factor(&self.normal)
    }

    /// The least-squares θ; `None` under the singularity rule.
    pub fn solve(&self) -> Option<[f64; N]> {
        self.factor()?.solve(&self.rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_spd_system_and_inverts_it() {
        let m = [[4.0, 2.0, 0.6], [2.0, 5.0, 1.0], [0.6, 1.0, 3.0]];
        let x = [0.3, -1.2, 2.5];
        let r: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| m[i][j] * x[j]).sum());
        let got = solve_spd(&m, &r).unwrap();
        for i in 0..3 {
            assert!((got[i] - x[i]).abs() < 1e-12, "{got:?}");
        }
        let inv = Cholesky::factor(&m).unwrap().inverse();
        for (i, row) in m.iter().enumerate() {
            for j in 0..3 {
                let p: f64 = row.iter().zip(&inv).map(|(a, inv_k)| a * inv_k[j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-12, "{i}{j}: {p}");
            }
        }
    }

    #[test]
    fn refuses_singular_indefinite_and_non_finite_matrices() {
        // Rank 1: two regressors the samples cannot tell apart.
        assert_eq!(solve_spd(&[[1.0, 2.0], [2.0, 4.0]], &[1.0, 2.0]), None);
        // Nearly so: 1 − R² = 1e-14 < PIVOT_FLOOR.
        let e = 1e-14;
        assert_eq!(solve_spd(&[[1.0, 1.0], [1.0, 1.0 + e]], &[1.0, 1.0]), None);
        // Indefinite, zero, NaN, infinite.
        assert_eq!(solve_spd(&[[1.0, 2.0], [2.0, 1.0]], &[1.0, 1.0]), None);
        assert_eq!(solve_spd(&[[0.0]], &[1.0]), None);
        assert_eq!(solve_spd(&[[f64::NAN]], &[1.0]), None);
        assert_eq!(solve_spd(&[[f64::INFINITY]], &[1.0]), None);
        // A non-finite right-hand side: no result.
        assert_eq!(solve_spd(&[[2.0]], &[f64::NAN]), None);
        // Well conditioned but badly scaled: the rule is relative.
        let x = solve_spd(&[[1e-20, 0.0], [0.0, 1e20]], &[1e-20, 1e20]).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn moments_fit_a_line_and_report_collinearity() {
        let mut m = Moments::<2>::default();
        for i in 0..10 {
            let t = f64::from(i);
            m.add([1.0, t], 3.0 - 0.5 * t);
        }
        let [c0, c1] = m.solve().unwrap();
        assert!((c0 - 3.0).abs() < 1e-12 && (c1 + 0.5).abs() < 1e-12);
        assert!(m.factor().unwrap().min_relative_pivot() < 1.0);
        // Every sample at one time: the slope is not determined.
        let mut one = Moments::<2>::default();
        for _ in 0..10 {
            one.add([1.0, 2.0], 1.0);
        }
        assert_eq!(one.solve(), None);
    }
}
