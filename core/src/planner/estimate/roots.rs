//! Root finding over a monotonic model (the largest speed whose predicted distance
//! still fits): bisection, because the models are monotonic but not smooth (the
//! profile switches shape at v_min) and a fixed step count bounds the cycle's work.

/// Largest `v ∈ [lo, hi]` with `f(v) ≤ target` by `steps` bisection steps (f increasing).
pub fn bisect(lo: f64, hi: f64, target: f64, steps: u32, f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if f(mid) <= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_largest_argument_within_the_target() {
        let v = bisect(0.0, 2.0, 0.25, 60, |v| v * v);
        assert!((v - 0.5).abs() < 1e-12, "{v}");
        // Never above the target, even when the whole range is.
        assert_eq!(bisect(1.0, 2.0, 0.0, 60, |v| v), 1.0);
        assert!((bisect(0.0, 1.0, 5.0, 60, |v| v) - 1.0).abs() < 1e-12);
    }
}
