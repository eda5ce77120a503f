//! Unit tests of the delay weighting ([`super`]).

use super::*;

/// What the learner keeps of the delay fits: their summary and the delay in use.
#[derive(Debug, Clone, Copy, Default)]
struct Taught {
    delay_fits: Option<DelayFits>,
    delay_s: Option<f64>,
}

impl Taught {
    /// One move's fits, as the learner folds them in.
    fn teach_delay(&mut self, config_s: f64, fits: &[Option<(f64, f64)>]) -> bool {
        let summary = DelayFits::after_move(self.delay_fits, fits);
        if let Some(s) = summary {
            self.delay_fits = Some(s);
            self.delay_s = Some(delay_in_use_s(config_s, s));
        }
        summary.is_some()
    }
}

/// A fit of `delay_s` with standard error `se_s` whose curvature reads `ramp_ratio`.
fn fit(delay_s: f64, se_s: f64, ramp_ratio: f64) -> DelayFit {
    DelayFit {
        delay_s,
        se_s,
        residual_m: 5e-4,
        ramp_ratio,
        span_s: 1.3,
    }
}

/// One lesson of one stage-3 fit.
fn taught(config_s: f64, fits_s: &[f64], se_s: f64) -> Taught {
    let mut l = Taught::default();
    for &d in fits_s {
        let var = fit_variance_s2(&fit(d, se_s, 1.0), Ramp::Stage3, Some(1.0));
        assert!(l.teach_delay(config_s, &[Some((d, var)), None]));
    }
    l
}

#[test]
fn a_fit_that_agrees_with_the_config_keeps_it() {
    // 0.20 s configured; fits of 2 ms standard error 2–6 ms away.
    for off_s in [-0.006, -0.002, 0.002, 0.004, 0.006] {
        let l = taught(0.20, &[0.20 + off_s], 0.002);
        let moved = l.delay_s.unwrap() - 0.20;
        assert!(
            moved.abs() <= 0.45 * off_s.abs(),
            "{off_s}: moved {moved} (of the fit's {off_s})"
        );
    }
    // Moves of a right config at rope 1 m: three stage-3 fits 8 ms long (the
    // envelope's crane dead 0.175 lag 0.05, configured right) still leave it within
    // 4 ms of the config.
    let l = taught(0.225, &[0.2334, 0.2334, 0.2307], 0.002);
    let d = l.delay_s.unwrap();
    assert!((d - 0.225).abs() <= 0.004, "{d}");
}

#[test]
fn a_confident_fit_that_disagrees_wins_within_one_move() {
    // The case: 0.15 s configured, the drive shows 0.21 s.
    for (config_s, fit_s) in [(0.15, 0.21), (0.30, 0.255), (0.10, 0.125)] {
        let l = taught(config_s, &[fit_s], 0.002);
        let d = l.delay_s.unwrap();
        assert!((d - fit_s).abs() <= 0.001, "{config_s} → {fit_s}: {d}");
    }
    // A first move's own stage-1 fit (no slope-measured ratio to check its
    // curvature yet) wins against a config 60 ms short too.
    let f = fit(0.21, 0.002, 1.0);
    let one = DelayFits::fold(None, f.delay_s, fit_variance_s2(&f, Ramp::Stage1, None));
    let d = delay_in_use_s(0.15, one);
    assert!((d - 0.21).abs() <= 0.003, "{d}");
    // ... while 10 ms from a right config it keeps most of the config.
    let f = fit(0.31, 0.002, 1.0);
    let one = DelayFits::fold(None, f.delay_s, fit_variance_s2(&f, Ramp::Stage1, None));
    let d = delay_in_use_s(0.30, one);
    assert!((d - 0.30).abs() <= 0.004, "{d}");
}

#[test]
fn one_outlying_fit_moves_the_learned_delay_by_a_bounded_fraction() {
    // Five moves of 2 ms fits around 0.20 s (configured 0.15: learned), then one
    // fit 60 ms long.
    let mut l = taught(0.15, &[0.201, 0.199, 0.2, 0.202, 0.198], 0.002);
    let before = l.delay_s.unwrap();
    let mean_before = l.delay_fits.unwrap().mean_s;
    assert!((before - 0.2).abs() < 0.002, "{before}");
    let var = fit_variance_s2(&fit(0.26, 0.002, 1.0), Ramp::Stage3, Some(1.0));
    l.teach_delay(0.15, &[Some((0.26, var)), None]);
    let moved = l.delay_fits.unwrap().mean_s - mean_before;
    // The module docs' bound: K·2.5·√S ≈ 2.5 ms, 5 % of the outlier's 60 ms.
    assert!(moved > 0.0 && moved <= 0.05 * 0.06, "moved {moved}");
    assert!(l.delay_s.unwrap() - before <= 0.003);
    // A second fit of the first lesson is bounded the same way relative to the first.
    let var3 = fit_variance_s2(&fit(0.20, 0.002, 1.0), Ramp::Stage3, Some(1.0));
    let s = DelayFits::fold(None, 0.20, var3).with_fit(0.30, var3);
    assert!(s.mean_s - 0.20 <= 0.5 * 2.5 * (2.0 * var3).sqrt() + 1e-12);
}

#[test]
fn a_curved_stage_1_counts_for_less() {
    let se = 0.002;
    // Curvature as the slope ratio says: its standard error only.
    let plain = fit_variance_s2(&fit(0.2, se, 0.985), Ramp::Stage1, Some(0.985));
    assert!((plain - se * se).abs() < 1e-12);
    // 0.3 % above it (the drive's own ramp at its limit): 15 ms more.
    let limited = fit_variance_s2(&fit(0.2, se, 0.985 * 1.003), Ramp::Stage1, Some(0.985));
    assert!((limited.sqrt() - (se * se + 0.015 * 0.015).sqrt()).abs() < 1e-4);
    // Below it: no more (the bias at the limit is a long reading).
    let below = fit_variance_s2(&fit(0.2, se, 0.98), Ramp::Stage1, Some(0.985));
    assert_eq!(below, plain);
    // Nothing to check against yet.
    let unchecked = fit_variance_s2(&fit(0.2, se, 1.003), Ramp::Stage1, None);
    assert!((unchecked - (se * se + 0.01 * 0.01)).abs() < 1e-12);
    // Stage 3 is never inflated.
    let s3 = fit_variance_s2(&fit(0.2, se, 1.1), Ramp::Stage3, Some(0.9));
    assert_eq!(s3, se * se);
    // A lesson with a curved stage 1 (40 ms long) and a right stage 3 follows stage 3.
    let mut l = Taught::default();
    l.teach_delay(0.25, &[Some((0.255, plain)), Some((0.295, limited))]);
    let d = l.delay_fits.unwrap().mean_s;
    assert!((d - 0.255).abs() < 0.002, "{d}");
}

#[test]
fn the_delay_in_use_moves_smoothly_with_the_fits() {
    // No threshold: between two summaries 0.1 ms apart the in-use delay moves at most
    // 0.3 ms (the posterior's steepest slope is 2.3, where the weight shifts from the
    // config to the fits), and it stays between the config and the summary.
    for var in [1e-6, 4e-6, 1e-4] {
        let mut last = delay_in_use_s(
            0.2,
            DelayFits {
                mean_s: 0.1,
                var_s2: var,
            },
        );
        for i in 1..=2000 {
            let m = 0.1 + 1e-4 * f64::from(i);
            let d = delay_in_use_s(
                0.2,
                DelayFits {
                    mean_s: m,
                    var_s2: var,
                },
            );
            assert!(d.is_finite());
            assert!((d - last).abs() <= 3e-4, "{var} {m}: {last} → {d}");
            assert!(d >= m.min(0.2) - 1e-12 && d <= m.max(0.2) + 1e-12);
            last = d;
        }
    }
    // Far outside every prior: the summary, no overflow.
    let d = delay_in_use_s(
        0.1,
        DelayFits {
            mean_s: 1.0,
            var_s2: 1e-8,
        },
    );
    assert!((d - 1.0).abs() < 0.01, "{d}");
}

#[test]
fn a_restored_delay_carries_the_weight_of_its_moves() {
    let one = DelayFits::restored(0.2, 1);
    let many = DelayFits::restored(0.2, 40);
    assert!(many.var_s2 < one.var_s2);
    assert_eq!(many, DelayFits::restored(0.2, RESTORED_MOVES_MAX));
    // A restored delay 50 ms from the config is used (the config was wrong).
    assert!((delay_in_use_s(0.15, one) - 0.2).abs() < 0.001);
    // The drift between moves lets later lessons move it.
    assert!(one.next_move().var_s2 > one.var_s2);
}
