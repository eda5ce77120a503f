//! The commissioning delay test's fits, shared by the daemon's guided commissioning
//! and crane-sim's in-process commissioning of the simulated plant (one copy, here
//! in the core; the solves are [`super::lsq`]'s).
//!
//! The drive delay test (docs/PLC.md, "Commissioning", step 4): cruise steadily at
//! `v1`, then ramp the reference up at `a`. The laser's deviation from the
//! extrapolated cruise line is, once the lag has settled, a parabola
//! `c (t − t0 − D)² + K` whose vertex is the delay `D` (dead time plus the lag time
//! constant plus, as the daemon sees it, the reference hold and the laser's
//! latency; slip and the constant `K` do not move the vertex).

use super::lsq::solve_spd;

/// Least-squares line y = c0 + c1 t; a constant for fewer than two points.
pub fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    if points.len() < 2 {
        return (points.first().map_or(0.0, |p| p.1), 0.0);
    }
    let (st, sy) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, my) = (st / n, sy / n);
    let (sxx, sxy) = points.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt).powi(2), a.1 + (p.0 - mt) * (p.1 - my))
    });
    let c1 = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - c1 * mt, c1)
}

/// Least-squares parabola y = q0 + q1 t + q2 t² (normal equations, centred for
/// conditioning); zeros when the points cannot determine one.
pub fn fit_parabola(points: &[(f64, f64)]) -> (f64, f64, f64) {
    if points.len() < 3 {
        return (0.0, 0.0, 0.0);
    }
    let n = points.len() as f64;
    let mt = points.iter().map(|p| p.0).sum::<f64>() / n;
    // Moments of u = t − mt.
    let mut s = [0.0f64; 5];
    let mut r = [0.0f64; 3];
    for &(t, y) in points {
        let u = t - mt;
        let mut up = 1.0;
        for (i, si) in s.iter_mut().enumerate() {
            *si += up;
            if i < 3 {
                r[i] += up * y;
            }
            up *= u;
        }
    }
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let Some([b0, b1, b2]) = solve_spd(&m, &r) else {
        return (0.0, 0.0, 0.0);
    };
    // y = b0 + b1 u + b2 u², u = t − mt.
    (b0 - b1 * mt + b2 * mt * mt, b1 - 2.0 * b2 * mt, b2)
}

/// Share of the last deviation below which points are left out of the vertex fit:
/// near the vertex the deviation is buried in the lag's transient and the noise.
pub const DEVIATION_FLOOR: f64 = 0.15;

/// The delay of one cruise-then-ramp test, s: `cruise` are `(t, x)` laser samples of
/// the steady cruise before the ramp, `ramp` those from the ramp start on, `t`
/// relative to the ramp start (the instant the reference line leaves `v1`), `x` along
/// the direction of travel (positive). `ramp_end_s` is when the reference stopped
/// rising: later samples are not used. `None` when the samples cannot give a vertex
/// (too few, a deviation that does not grow, a parabola that opens downwards).
pub fn ramp_delay_s(cruise: &[(f64, f64)], ramp: &[(f64, f64)], ramp_end_s: f64) -> Option<f64> {
    if cruise.len() < 10 {
        return None;
    }
    let (c0, c1) = fit_line(cruise);
    let dev: Vec<(f64, f64)> = ramp
        .iter()
        .filter(|p| p.0 <= ramp_end_s)
        .map(|&(t, x)| (t, x - (c0 + c1 * t)))
        .collect();
    let peak = dev.last()?.1;
    deviation_vertex_s(&dev, peak, ramp_end_s)
}

/// The vertex of the laser's deviation from the cruise line, s: `dev` are `(t, e)`
/// (`t` from the ramp start, `e` the deviation), fitted where `e` exceeds
/// [`DEVIATION_FLOOR`] × `peak_m` (the deviation at the end of the test) up to
/// `fit_until_s`. `None` when the samples cannot give a vertex (a peak that is not
/// positive, fewer than 10 samples, a parabola that opens downwards).
pub fn deviation_vertex_s(dev: &[(f64, f64)], peak_m: f64, fit_until_s: f64) -> Option<f64> {
    if !(peak_m.is_finite() && peak_m > 0.0) {
        return None;
    }
    let fit: Vec<(f64, f64)> = dev
        .iter()
        .copied()
        .filter(|&(t, e)| e > DEVIATION_FLOOR * peak_m && t <= fit_until_s)
        .collect();
    if fit.len() < 10 {
        return None;
    }
    let (_, q1, q2) = fit_parabola(&fit);
    let d = -q1 / (2.0 * q2);
    (q2 > 0.0 && d.is_finite()).then_some(d)
}

/// Mean and spread (max − min) of `values`; `None` when empty.
pub fn mean_spread(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some((mean, hi - lo))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_fit_recovers_vertex() {
        let pts: Vec<(f64, f64)> = (0..200)
            .map(|i| {
                let t = 0.5 + i as f64 * 0.005;
                (t, 0.12 * (t - 0.27).powi(2) + 0.002)
            })
            .collect();
        let (_, q1, q2) = fit_parabola(&pts);
        assert!((-q1 / (2.0 * q2) - 0.27).abs() < 1e-9);
    }

    #[test]
    fn ramp_delay_of_an_ideal_delayed_ramp() {
        // x(t) = v1 t + a/2 (t − D)² for t > D, D = 0.2 s.
        let (v1, a, d) = (0.1, 0.25, 0.2);
        let cruise: Vec<(f64, f64)> = (0..100)
            .map(|i| -1.0 + i as f64 * 0.01)
            .map(|t| (t, v1 * t))
            .collect();
        let ramp: Vec<(f64, f64)> = (0..120)
            .map(|i| i as f64 * 0.01)
            .map(|t| (t, v1 * t + 0.5 * a * (t - d).max(0.0).powi(2)))
            .collect();
        let got = ramp_delay_s(&cruise, &ramp, 1.2).expect("a vertex");
        assert!((got - d).abs() < 0.01, "{got}");
        // A ramp that never shows up gives no delay.
        let flat: Vec<(f64, f64)> = ramp.iter().map(|&(t, _)| (t, v1 * t)).collect();
        assert_eq!(ramp_delay_s(&cruise, &flat, 1.2), None);
        assert_eq!(ramp_delay_s(&cruise[..5], &ramp, 1.2), None);
    }

    #[test]
    fn mean_and_spread() {
        assert_eq!(mean_spread(&[]), None);
        assert_eq!(mean_spread(&[1.0, 3.0]), Some((2.0, 2.0)));
    }
}
