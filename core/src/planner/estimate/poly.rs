//! Polynomial fits of position against time: the moments of x against powers of
//! (t − t_ref), a straight line (a speed) and a parabola (a ramp: its curvature is
//! an acceleration, its vertex a delay), both solved by [`super::lsq`].

use super::lsq::SpdFactor;

/// Least-squares sums of x against powers of (t − t_ref), with `t_ref` near the middle
/// of the fitted span (time-centred, for conditioning).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Fit {
    t_ref: Option<f64>,
    /// The first sample's x: subtracted from every x (conditioning far from the start).
    x_ref: Option<f64>,
    n: f64,
    /// Σuᵏ, k = 0..4 (the normal matrices are Hankel matrices of these).
    st: [f64; 5],
    sx: [f64; 3],
    sxx: f64,
    t_min: f64,
    t_max: f64,
}

/// A solved parabola x = c0 + c1·u + c2·u², u = t − t_ref, with its covariance
/// ([`Self::cov`], computed when asked: the ratio from the curvature, asked several
/// times a cycle, needs only the coefficients).
#[derive(Debug, Clone, Copy)]
pub struct Parabola {
    pub t_ref: f64,
    pub c: [f64; 3],
    /// The factor of XᵀX and the residual variance σ̂², for the covariance.
    factor: SpdFactor<3>,
    var: f64,
    /// Residual standard deviation, m.
    pub sigma_m: f64,
}

impl Fit {
    /// Start the sums at `t_ref` (the middle of the expected span); without it the
    /// first sample's time is used.
    pub fn centred(t_ref: f64) -> Self {
        Self {
            t_ref: Some(t_ref),
            ..Self::default()
        }
    }

    pub fn add(&mut self, t: f64, x: f64) {
        let t_ref = *self.t_ref.get_or_insert(t);
        let u = t - t_ref;
        let x = x - *self.x_ref.get_or_insert(x);
        if self.n == 0.0 {
            self.t_min = t;
        }
        self.t_max = t;
        self.n += 1.0;
        self.sxx += x * x;
        let mut p = 1.0;
        for k in 0..5 {
            self.st[k] += p;
            if k < 3 {
                self.sx[k] += p * x;
            }
            p *= u;
        }
    }

    /// First to last sample time, s (0 without samples).
    pub fn span_s(&self) -> f64 {
        if self.n > 0.0 {
            self.t_max - self.t_min
        } else {
            0.0
        }
    }

    /// Samples added.
    pub fn samples(&self) -> f64 {
        self.n
    }

    /// The span of evenly spaced samples with the same spread in time, √12·σ_t, s:
    /// unlike [`Self::span_s`], a few stray samples at either end do not stretch it.
    pub fn spread_span_s(&self) -> f64 {
        let [n, s1, s2, ..] = self.st;
        let var = n * s2 - s1 * s1;
        if n > 0.0 && var > 0.0 {
            (12.0 * var).sqrt() / n
        } else {
            0.0
        }
    }

    /// The normal matrix of a polynomial of N coefficients (N ≤ 3).
    fn normal<const N: usize>(&self) -> [[f64; N]; N] {
        std::array::from_fn(|i| std::array::from_fn(|j| self.st[i + j]))
    }

    /// Slope of the straight-line fit.
    pub fn slope(&self) -> Option<f64> {
        let factor = SpdFactor::<2>::factor(&self.normal())?;
        factor.solve(&[self.sx[0], self.sx[1]]).map(|c| c[1])
    }

    /// The straight-line fit's position and slope at `t`: (m, m/s).
    pub fn line_at(&self, t: f64) -> Option<(f64, f64)> {
        let factor = SpdFactor::<2>::factor(&self.normal())?;
        let c = factor.solve(&[self.sx[0], self.sx[1]])?;
        let u = t - self.t_ref?;
        Some((self.x_ref? + c[0] + c[1] * u, c[1]))
    }

    /// The least-squares parabola's second derivative `x''` (twice its curvature
    /// coefficient), with its standard error and the residual standard deviation:
    /// (m/s², m/s², m). `None` when the samples cannot determine a parabola.
    pub fn second_derivative(&self) -> Option<(f64, f64, f64)> {
        let p = self.parabola()?;
        Some((2.0 * p.c[2], 2.0 * p.cov()[2][2].max(0.0).sqrt(), p.sigma_m))
    }

    /// The least-squares parabola, `None` when the samples cannot determine one
    /// (fewer than 4, or refused by the solve's singularity rule).
    pub fn parabola(&self) -> Option<Parabola> {
        if self.n < 4.0 {
            return None;
        }
        let factor = SpdFactor::<3>::factor(&self.normal())?;
        let c = factor.solve(&self.sx)?;
        let explained: f64 = c.iter().zip(self.sx).map(|(a, b)| a * b).sum();
        let rss = (self.sxx - explained).max(0.0);
        let var = rss / (self.n - 3.0);
        Some(Parabola {
            t_ref: self.t_ref.unwrap_or(0.0),
            c,
            factor,
            var,
            sigma_m: var.sqrt(),
        })
    }
}

impl Parabola {
    /// σ̂²·(XᵀX)⁻¹.
    pub fn cov(&self) -> [[f64; 3]; 3] {
        let var = self.var;
        self.factor.inverse().map(|row| row.map(|v| v * var))
    }

    /// The vertex and its standard error, in the fit's time, s.
    pub fn vertex(&self) -> Option<(f64, f64)> {
        let [_, b, a] = self.c;
        if a == 0.0 {
            return None;
        }
        let u_v = -b / (2.0 * a);
        // Gradient of u_v with respect to (c1, c2), then its standard error.
        let (g1, g2) = (-1.0 / (2.0 * a), b / (2.0 * a * a));
        let cov = self.cov();
        let var = g1 * g1 * cov[1][1] + g2 * g2 * cov[2][2] + 2.0 * g1 * g2 * cov[1][2];
        let t = self.t_ref + u_v;
        (var.is_finite() && var >= 0.0 && t.is_finite()).then(|| (t, var.sqrt()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_parabola_of_exact_samples() {
        let mut f = Fit::centred(2.0);
        for i in 0..=100 {
            let t = 1.0 + 0.02 * f64::from(i);
            f.add(t, 0.3 + 0.25 * (t - 1.7).powi(2));
        }
        let p = f.parabola().unwrap();
        let (t_v, se) = p.vertex().unwrap();
        assert!((t_v - 1.7).abs() < 1e-9 && se < 1e-6, "{t_v} {se}");
        let (x2, se2, sigma) = f.second_derivative().unwrap();
        assert!((x2 - 0.5).abs() < 1e-9 && se2 < 1e-6 && sigma < 1e-6);
        assert!((f.span_s() - 2.0).abs() < 1e-12);
        // √12·σ_t of 101 evenly spaced samples over 2 s: 2 s · √(102/100).
        assert!((f.spread_span_s() - 2.0 * (1.02f64).sqrt()).abs() < 1e-9);

        let mut line = Fit::default();
        for i in 0..50 {
            let t = 10.0 + 0.01 * f64::from(i);
            line.add(t, 5.0 + 0.98 * t);
        }
        assert!((line.slope().unwrap() - 0.98).abs() < 1e-9);
        let (x, v) = line.line_at(12.0).unwrap();
        assert!((x - (5.0 + 0.98 * 12.0)).abs() < 1e-9 && (v - 0.98).abs() < 1e-9);
        assert_eq!(Fit::default().line_at(1.0), None);
    }

    #[test]
    fn too_few_or_degenerate_samples_give_nothing() {
        let mut f = Fit::default();
        assert_eq!(f.slope(), None);
        for _ in 0..10 {
            f.add(1.0, 2.0);
        }
        // All at one time: no slope, no parabola.
        assert_eq!(f.slope(), None);
        assert!(f.parabola().is_none());
        let mut three = Fit::default();
        for i in 0..3 {
            three.add(f64::from(i), f64::from(i * i));
        }
        assert!(
            three.parabola().is_none(),
            "three samples leave no residual"
        );
    }
}
