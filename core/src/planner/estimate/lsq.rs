//! Least squares: the moments of a linear model and the one small symmetric
//! positive-definite solve every fit in the core and in crane-sim goes through.
//!
//! Every estimator here fits a model that is linear in its few parameters
//! (`x = θ·φ`, N ≤ 3): it keeps the normal equations' moments `Σφφᵀ`, `Σφ·x`
//! (O(1) per sample, no allocation) and solves `(Σφφᵀ)·θ = Σφ·x` once when it needs
//! θ. The normal matrix is symmetric positive (semi)definite by construction, so
//! one factorisation serves all of them, [`SpdFactor`]: Cholesky (no pivoting, no
//! determinant), except for N = 2, whose inverse it takes in closed form,
//! `[[a, b], [b, c]]⁻¹ = [[c, −b], [−b, a]]/(ac − b²)`. The cruise's and the creep's
//! line fits solve a 2×2 every cycle (the direct profile's travel fit too, while its
//! lag term is not determined), and the closed form does it in a third fewer
//! instructions than the factorisation's square roots, divisions and per-pivot
//! checks (the planner step's count: docs/RESULTS.md). The 3×3 fits (the travel fit
//! with its lag term, a parabola, the braking model) stay with Cholesky: the braking
//! model's ridged rank-1 normal matrices are too ill-conditioned for the adjugate.
//! Either way the inverse is the parameters' covariance up to the residual variance.
//!
//! **The singularity rule** ([`PIVOT_FLOOR`]): pivot `i` (the part of regressor
//! `i`'s moment that the earlier regressors do not explain, `mᵢᵢ·(1 − R²ᵢ)`) must be
//! finite and above `PIVOT_FLOOR·mᵢᵢ`. Relative, so it does not depend on units or
//! on the number of samples; it refuses samples that cannot tell the regressors
//! apart (all at one time, a constant regressor beside the intercept) and any
//! non-finite moment. The 2×2 closed form applies it to the same pivots, `a` and
//! `(ac − b²)/a`, as `a > 0 ∧ ac − b² > PIVOT_FLOOR·ac`: the same test, without the
//! division (a NaN or infinite moment fails it too; only products beyond f64's range,
//! ~1e308, which no fit's moments come near, are refused where the factorisation
//! might not refuse them).

/// Least pivot of a usable factorisation, relative to its diagonal entry
/// (`1 − R²` of a regressor against the earlier ones).
pub const PIVOT_FLOOR: f64 = 1e-12;

/// An N×N symmetric positive-definite matrix factorised for solving (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpdFactor<const N: usize> {
    /// N = 2: `m⁻¹` (the closed form); else the Cholesky factor `L` (lower
    /// triangular, `m = L·Lᵀ`). Told apart by N, not by a tag, so the 2×2 solve
    /// is the closed form's products alone.
    w: [[f64; N]; N],
    /// The smallest pivot relative to its diagonal entry (`min 1 − R²ᵢ`).
    min_relative_pivot: f64,
}

impl<const N: usize> SpdFactor<N> {
    /// Factor `m` (only its lower triangle is read); `None` when a pivot breaks the
    /// singularity rule (module docs).
    pub fn factor(m: &[[f64; N]; N]) -> Option<Self> {
        if N == 2 {
            return Self::closed_form_2(m);
        }
        let (l, min_relative_pivot) = cholesky(m)?;
        Some(Self {
            w: l,
            min_relative_pivot,
        })
    }

    /// N = 2: the inverse from the adjugate (module docs).
    fn closed_form_2(m: &[[f64; N]; N]) -> Option<Self> {
        let (a, b, c) = (m[0][0], m[1][0], m[1][1]);
        let det = a * c - b * b;
        if !(a > 0.0 && det > PIVOT_FLOOR * a * c) {
            return None;
        }
        let k = 1.0 / det;
        let mut w = [[0.0; N]; N];
        w[0][0] = c * k;
        w[1][0] = -b * k;
        w[0][1] = w[1][0];
        w[1][1] = a * k;
        Some(Self {
            w,
            // The pivots relative to their diagonal: 1 and det/(a·c).
            min_relative_pivot: (det / (a * c)).min(1.0),
        })
    }

    /// The smallest `1 − R²` of a regressor against the earlier ones: how well the
    /// samples tell the regressors apart (1 for orthogonal ones).
    pub fn min_relative_pivot(&self) -> f64 {
        self.min_relative_pivot
    }

    /// Solve `m·x = r`; `None` for a non-finite result.
    pub fn solve(&self, r: &[f64; N]) -> Option<[f64; N]> {
        let x = if N == 2 {
            std::array::from_fn(|i| self.w[i].iter().zip(r).map(|(a, b)| a * b).sum())
        } else {
            substitute(&self.w, r)
        };
        x.iter().all(|v| v.is_finite()).then_some(x)
    }

    /// `m⁻¹` (symmetric): the parameters' covariance per unit residual variance.
    pub fn inverse(&self) -> [[f64; N]; N] {
        if N == 2 {
            return self.w;
        }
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

/// The Cholesky factor `L` of `m` (lower triangular, `m = L·Lᵀ`) and its smallest
/// relative pivot; `None` under the singularity rule.
fn cholesky<const N: usize>(m: &[[f64; N]; N]) -> Option<([[f64; N]; N], f64)> {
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
    Some((l, min_relative_pivot))
}

/// `x` with `L·Lᵀ·x = r`: `L·y = r`, then `Lᵀ·x = y`.
fn substitute<const N: usize>(l: &[[f64; N]; N], r: &[f64; N]) -> [f64; N] {
    let mut y = [0.0f64; N];
    for i in 0..N {
        y[i] = (r[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0f64; N];
    for i in (0..N).rev() {
        x[i] = (y[i] - (i + 1..N).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    x
}

/// Solve `m·x = r` for a symmetric positive-definite `m`; `None` when the
/// singularity rule refuses it (module docs) or the result is not finite.
pub fn solve_spd<const N: usize>(m: &[[f64; N]; N], r: &[f64; N]) -> Option<[f64; N]> {
    SpdFactor::factor(m)?.solve(r)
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
    pub fn factor(&self) -> Option<SpdFactor<N>> {
        SpdFactor::factor(&self.normal)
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
        let inv = SpdFactor::factor(&m).unwrap().inverse();
        assert_inverse(&m, &inv);
        let m2 = [[4.0, 2.0], [2.0, 5.0]];
        assert_inverse(&m2, &SpdFactor::factor(&m2).unwrap().inverse());
        let got = solve_spd(&m2, &[4.0 * 0.3 - 2.4, 0.6 - 6.0]).unwrap();
        assert!((got[0] - 0.3).abs() < 1e-12 && (got[1] + 1.2).abs() < 1e-12);
    }

    /// `m·inv` is the identity.
    fn assert_inverse<const N: usize>(m: &[[f64; N]; N], inv: &[[f64; N]; N]) {
        for (i, row) in m.iter().enumerate() {
            for j in 0..N {
                let p: f64 = row.iter().zip(inv).map(|(a, inv_k)| a * inv_k[j]).sum();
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
        let rank2 = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 6.0, 10.0]];
        assert_eq!(solve_spd(&rank2, &[1.0; 3]), None);
        // A non-finite right-hand side: no result.
        assert_eq!(solve_spd(&[[2.0]], &[f64::NAN]), None);
        assert_eq!(
            solve_spd(&[[2.0, 0.0], [0.0, 1.0]], &[1.0, f64::INFINITY]),
            None
        );
        // Well conditioned but badly scaled: the rule is relative.
        let x = solve_spd(&[[1e-20, 0.0], [0.0, 1e20]], &[1e-20, 1e20]).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12);
    }

    /// xorshift64*: deterministic numbers in [−1, 1) for the tests.
    fn numbers(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed >> 12;
            seed ^= seed << 25;
            seed ^= seed >> 27;
            (seed.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// `VᵀV` of the rows `v` (a normal matrix: a sample a row).
    fn gram<const N: usize>(v: &[[f64; N]]) -> [[f64; N]; N] {
        std::array::from_fn(|i| std::array::from_fn(|j| v.iter().map(|s| s[i] * s[j]).sum()))
    }

    #[test]
    fn the_2x2_closed_form_agrees_with_the_factorisation() {
        for seed in 1..500 {
            let mut x = numbers(seed);
            // Up to 6 samples of two regressors of scales 10^±3.
            let scale = [10f64.powf(3.0 * x()), 10f64.powf(3.0 * x())];
            let n = 2 + (seed % 5) as usize;
            let rows: Vec<[f64; 2]> = (0..n).map(|_| [scale[0] * x(), scale[1] * x()]).collect();
            let m = gram(&rows);
            let (closed, chol) = (SpdFactor::factor(&m), cholesky(&m));
            let (Some(closed), Some((l, q))) = (closed, chol) else {
                panic!("{m:?}: {closed:?} against {chol:?}");
            };
            let p = closed.min_relative_pivot();
            assert!(
                (p - q).abs() <= 1e-9 && p > 0.0 && p <= 1.0,
                "{m:?}: {p} against {q}"
            );
            let r = [x(), x()];
            let (a, b) = (closed.solve(&r).unwrap(), substitute(&l, &r));
            for i in 0..2 {
                assert!(
                    (a[i] - b[i]).abs() <= 1e-8 * b[i].abs().max(1e-300),
                    "{a:?} {b:?}"
                );
            }
        }
    }

    #[test]
    fn the_2x2_closed_form_keeps_the_singularity_rule() {
        // Samples (1, 1) and (1, 1 + δ): 1 − R² of the second regressor ≈ δ²/4,
        // 2.5e-11 (kept) and 2.5e-15 (refused) either way.
        for (d, kept) in [(1e-5, true), (1e-7, false)] {
            let m = gram(&[[1.0, 1.0], [1.0, 1.0 + d]]);
            assert_eq!(SpdFactor::factor(&m).is_some(), kept, "δ {d}");
            assert_eq!(cholesky(&m).is_some(), kept, "δ {d}");
        }
        let inf = f64::INFINITY;
        for m in [
            [[inf, 0.0], [0.0, 1.0]],
            [[1.0, 0.0], [0.0, inf]],
            [[1.0, inf], [inf, 1.0]],
            [[1.0, 0.0], [0.0, f64::NAN]],
            [[f64::NAN, 0.0], [0.0, 1.0]],
            [[1.0, 0.0], [0.0, 0.0]],
            [[1.0, 0.0], [0.0, -1.0]],
            [[-1.0, 0.0], [0.0, -1.0]],
        ] {
            assert_eq!(SpdFactor::factor(&m), None, "{m:?}");
            assert_eq!(cholesky(&m), None, "{m:?}");
        }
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
