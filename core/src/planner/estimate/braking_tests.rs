use super::*;

const A: f64 = 0.25;

/// The simulated plant's shape: coast k·v·τ, growing by `gamma`·v·a, plus a slide.
fn crane(v: f64, a: f64, tau: f64, gamma: f64, slide: f64, k: f64) -> f64 {
    k * (v * (tau + gamma * a) + v * v / (2.0 * a)) + slide
}

/// The paper's table at v_min: 0.020 m, essentially the ramp part alone.
fn paper_table_coast() -> TableCoast {
    TableCoast {
        v_mps: 0.1,
        a_mps2: A,
        coast_m: 0.020 - 0.01 / (2.0 * A),
    }
}

fn brake(v: f64, a: f64, k: f64, d: f64) -> BrakeMeasurement {
    BrakeMeasurement {
        v_b_mps: v,
        a_mps2: a,
        ratio: k,
        distance_m: d,
    }
}

fn learn(prev: Option<&BrakingFit>, v: f64, a: f64, k: f64, d: f64) -> Option<BrakingFit> {
    BrakingFit::learn(prev, brake(v, a, k, d), 0.2, paper_table_coast())
}

#[test]
fn two_measurements_outvote_a_table_half_the_real_distance() {
    let d = crane(0.1, A, 0.2, 0.0, 0.001, 0.98);
    let one = learn(None, 0.1, A, 0.98, d).unwrap();
    let two = learn(Some(&one), 0.1, A, 0.98, d).unwrap();
    let e1 = (one.distance_m(0.1, A, 0.98) - d).abs();
    let e2 = (two.distance_m(0.1, A, 0.98) - d).abs();
    assert!(e1 < 0.005 && e2 < 0.0025 && e2 < e1, "{e1} {e2}");
    // Another rope (another a): the ramp part is exchanged exactly, the coast kept
    // (one ramp only: the prior γ_b = 0 holds).
    let a2 = 0.1;
    let want = d - 0.98 * 0.01 / (2.0 * A) + 0.98 * 0.01 / (2.0 * a2);
    assert!((two.distance_m(0.1, a2, 0.98) - want).abs() < 0.0025);
    assert!(two.ramp_delay_s_per_mps2.abs() < 0.02, "{two:?}");
    assert!(two.consistent());
}

#[test]
fn a_right_table_stays_right_against_noisy_slow_brakes() {
    let right = crane(0.1, A, 0.2, 0.0, 0.001, 1.0);
    let table = TableCoast {
        v_mps: 0.1,
        a_mps2: A,
        coast_m: right - 0.01 / (2.0 * A),
    };
    // Creep-only moves' slow ramps, ±2 mm of noise (beyond the assumed 1.5 mm).
    let slow = 0.025;
    let mut fit = None;
    for n in [0.002, -0.002, 0.002, -0.002] {
        let d = crane(0.1, slow, 0.2, 0.0, 0.001, 1.0) + n;
        fit = BrakingFit::learn(fit.as_ref(), brake(0.1, slow, 1.0, d), 0.2, table);
    }
    let f = fit.unwrap();
    assert!((f.distance_m(0.1, A, 1.0) - right).abs() < 0.001, "{f:?}");
    assert!(
        f.ramp_delay_s_per_mps2.abs() < 0.01,
        "one ramp: γ_b stays at its prior {f:?}"
    );
}

/// The failure this model was made for: fast brakes at the drive's ramp limit
/// (rope 1 m, a = 0.5) coast 2.5 mm longer than slow ones; one slow brake among
/// them lets the model tell the two apart, and the prediction for a short move's
/// slow ramp stays right.
#[test]
fn fast_brakes_at_the_ramp_limit_do_not_lengthen_a_slow_brake() {
    let (tau, gamma, slide) = (0.2, 0.05, 0.0005);
    let table = TableCoast {
        v_mps: 0.1,
        a_mps2: A,
        coast_m: crane(0.1, A, tau, gamma, slide, 1.0) - 0.01 / (2.0 * A),
    };
    let mut fit = None;
    for (v, a) in [(0.08, 0.04), (0.1, 0.5), (0.1, 0.5), (0.1, 0.5)] {
        let d = crane(v, a, tau, gamma, slide, 1.0);
        fit = BrakingFit::learn(fit.as_ref(), brake(v, a, 1.0, d), 0.2, table);
    }
    let f = fit.unwrap();
    let slow = 0.035;
    let e = f.distance_m(0.1, slow, 1.0) - crane(0.1, slow, tau, gamma, slide, 1.0);
    assert!(e.abs() < 0.0007, "slow-ramp error {e} {f:?}");
    let e_fast = f.distance_m(0.1, 0.5, 1.0) - crane(0.1, 0.5, tau, gamma, slide, 1.0);
    assert!(e_fast.abs() < 0.0007, "fast-ramp error {e_fast}");
    assert!(f.consistent());
}

#[test]
fn noisy_measurements_average_and_other_speeds_refine_the_slope() {
    let (tau, gamma, slide) = (0.3, 0.04, 0.002);
    let mut fit = None;
    let noise = [
        0.0012, -0.0009, 0.0004, -0.0013, 0.0008, 0.0, -0.0004, 0.001,
    ];
    // A stray 8 mm outlier among them (a brake disturbed by a gust, say).
    let outlier = 3;
    for (i, n) in noise.iter().enumerate() {
        let (v, a) = [(0.1, 0.25), (0.05, 0.02), (0.1, 0.5), (0.07, 0.03)][i % 4];
        let extra = if i == outlier { 0.008 } else { 0.0 };
        let d = crane(v, a, tau, gamma, slide, 1.0) + n + extra;
        fit = learn(fit.as_ref(), v, a, 1.0, d);
        assert!(fit.is_some());
    }
    let f = fit.unwrap();
    for (v, a) in [(0.1, 0.25), (0.05, 0.03), (0.1, 0.035)] {
        let e = f.distance_m(v, a, 1.0) - crane(v, a, tau, gamma, slide, 1.0);
        // The priors and the outlier (8 mm, weighted 0.8⁴ by now) still pull a little.
        assert!(e.abs() < 3e-3, "at ({v}, {a}): {e} {f:?}");
    }
    assert_eq!(f.measurements, 8);
}

#[test]
fn one_speed_and_ramp_only_is_split_by_the_priors_and_predicts_its_own_point() {
    let d = crane(0.1, 0.035, 0.25, 0.0, 0.0, 1.0);
    let mut fit = None;
    for _ in 0..5 {
        fit = learn(fit.as_ref(), 0.1, 0.035, 1.0, d);
    }
    let f = fit.unwrap();
    // The paper's table (25 mm short here) still pulls by 1/38 of its error.
    assert!((f.distance_m(0.1, 0.035, 1.0) - d).abs() < 1e-3, "{f:?}");
    assert!(f.ramp_delay_s_per_mps2.abs() < 0.05, "{f:?}");
}

#[test]
fn implausible_and_non_finite_measurements_are_refused() {
    assert!(learn(None, 0.1, A, 1.0, 1.5).is_none());
    assert!(learn(None, 0.1, A, 1.0, f64::NAN).is_none());
    assert!(learn(None, 0.0, A, 1.0, 0.02).is_none());
    assert!(learn(None, 0.1, 0.0, 1.0, 0.02).is_none());
    assert!(learn(None, 0.1, A, f64::INFINITY, 0.02).is_none());
    let good = learn(None, 0.1, A, 1.0, 0.04).unwrap();
    assert!(good.consistent());
    let mut f = good;
    f.slide_m += 0.01;
    assert!(!f.consistent(), "edited parameters are detected");
    let mut f = good;
    f.ramp_delay_s_per_mps2 += 0.01;
    assert!(!f.consistent(), "edited ramp term is detected");
    let mut f = good;
    f.normal[0][1] *= 1.5;
    assert!(!f.consistent(), "an asymmetric normal matrix is refused");
    let mut f = good;
    f.normal[2][2] = f64::NAN;
    assert!(!f.plausible());
}

/// No signal: a fit that never had a measurement is not a state to restore.
#[test]
fn a_fit_without_measurements_is_refused() {
    let empty = BrakingFit::empty(0.2, paper_table_coast());
    assert!(!empty.consistent());
    // Nor one whose count says it had one but whose sums are empty.
    let claimed = BrakingFit {
        measurements: 1,
        ..empty
    };
    assert!(!claimed.consistent());
}

/// The envelope's worse 8 m moves at rope 1 m (issue 9, seed sets 0 and 100): a
/// crane's first two lessons are the short profile's slow brake and one brake at the
/// drive's ramp limit (a = 0.5) that ran short of its mean (single brakes there
/// scatter by 1.3–1.6 mm). Free, γ_b read that as a coast that shrinks with the ramp
/// (−0.042 and −0.021 s per m/s² there), and the next fast brake was predicted below
/// even that short measurement (18.6 mm against 19.8 mm measured, 23.2 mm on the
/// crane). Held at γ_b ≥ 0 the prediction stays between the measurement and the crane.
#[test]
fn one_short_fast_brake_beside_a_slow_one_does_not_read_as_a_shrinking_coast() {
    let (tau, gamma, k) = (0.105, 0.05, 0.97);
    let a_table = 0.249;
    let table = TableCoast {
        v_mps: 0.1,
        a_mps2: a_table,
        coast_m: crane(0.1, a_table, tau, gamma, 0.0, k) - 0.01 / (2.0 * a_table),
    };
    let slow = brake(0.07, 0.06, k, crane(0.07, 0.06, tau, gamma, 0.0, k));
    let one = BrakingFit::learn(None, slow, tau, table).unwrap();
    let fast_true = crane(0.1, 0.4985, tau, gamma, 0.0, k);
    let fast = brake(0.1, 0.4985, k, fast_true - 0.0025);
    let two = BrakingFit::learn(Some(&one), fast, tau, table).unwrap();
    let predicted = two.distance_m(0.1, 0.4985, k);
    assert!(two.ramp_delay_s_per_mps2 >= 0.0, "{two:?}");
    assert!(
        predicted >= fast.distance_m - 1e-4 && predicted <= fast_true,
        "predicted {predicted}, measured {}, crane {fast_true}: {two:?}",
        fast.distance_m
    );
    assert!(two.consistent());
    // The same sums as an older build saved them, solved with γ_b free (negative
    // here): still consistent, and brought under today's rule on restore.
    let old = two.solve_with(false).unwrap();
    assert!(old.ramp_delay_s_per_mps2 < 0.0, "{old:?}");
    assert!(old.consistent());
    let migrated = old.resolved().unwrap();
    assert_eq!(migrated.ramp_delay_s_per_mps2, two.ramp_delay_s_per_mps2);
    assert_eq!(migrated.delay_s, two.delay_s);
}
