//! Unit tests of the speed-ratio and ramp-delay fits ([`super`]).

use super::*;

#[test]
fn fits_cruise_slope_and_accel_curvature() {
    let mut r = SpeedRatio::default();
    let acc = Segment::ramp(0.0, 0.0, 0.25, 4.0);
    for i in 0..=400 {
        let t = i as f64 * 0.01;
        let te = (t - 0.3f64).max(0.0);
        r.observe(RatioWindow::RampUp, t, acc, 0.1, 0.97 * 0.125 * te * te);
    }
    assert!((r.ratio() - 0.97).abs() < 1e-6, "{}", r.ratio());
    let cru = Segment::constant(4.0, 1.0);
    for i in 0..=300 {
        let t = 4.0 + i as f64 * 0.01;
        r.observe(RatioWindow::Cruise, t, cru, 0.1, 2.0 + 0.98 * (t - 4.0));
    }
    assert!((r.ratio() - 0.98).abs() < 1e-6, "{}", r.ratio());
    r.reset();
    assert!((r.ratio() - 0.98).abs() < 1e-6, "the prior stays");
    assert_eq!(SpeedRatio::default().ratio(), 1.0);
}

/// Stage 1 of the paper's move seen by a laser: ramp at 0.25 m/s² over 4 s, a drive
/// of delay `d` and ratio `k`; `laser(i, t, x)` turns the true position into the
/// reading (noise, glitches, staleness) or `None` (missing).
fn stage1(d: f64, k: f64, mut laser: impl FnMut(usize, f64, f64) -> Option<f64>) -> SpeedRatio {
    let mut r = SpeedRatio::default();
    let acc = Segment::ramp(0.0, 0.0, 0.25, 4.0);
    for i in 0..=400 {
        let t = i as f64 * 0.01;
        let te = (t - d).max(0.0);
        if let Some(x) = laser(i, t, k * 0.125 * te * te) {
            r.observe(RatioWindow::RampUp, t, acc, 0.1, x);
        }
    }
    r
}

/// Deterministic noise in [−1, 1].
fn noise(i: usize) -> f64 {
    ((i as u64).wrapping_mul(2654435761) % 2001) as f64 / 1000.0 - 1.0
}

#[test]
fn stage1_delay_is_the_parabola_vertex_under_noise() {
    let r = stage1(0.2, 0.985, |_, _, x| Some(x));
    assert!((r.stage1_delay_s().unwrap() - 0.2).abs() < 1e-6);
    assert!((r.ratio() - 0.985).abs() < 1e-6);
    // ±0.9 mm uniform noise (σ ≈ 0.5 mm), quantised to 0.1 mm.
    let r = stage1(0.2, 0.985, |i, _, x| {
        Some(((x + 9e-4 * noise(i)) / 1e-4).round() * 1e-4)
    });
    let d = r.stage1_delay_s().unwrap();
    assert!((d - 0.2).abs() < 0.005, "{d}");
}

#[test]
fn stage1_survives_stale_values_and_rejects_glitches() {
    // Every 7th value is the previous one again (a PLC link's age jitter).
    let mut prev = 0.0;
    let r = stage1(0.25, 1.0, |i, _, x| {
        let out = if i % 7 == 0 { prev } else { x };
        prev = out;
        Some(out)
    });
    assert!((r.stage1_delay_s().unwrap() - 0.25).abs() < 0.005);
    // A few 0.2 m glitches are skipped as outliers.
    let r = stage1(0.25, 1.0, |i, _, x| {
        Some(if i % 50 == 0 { x + 0.2 } else { x })
    });
    assert!((r.stage1_delay_s().unwrap() - 0.25).abs() < 1e-3);
    // A laser that jumps for good breaks the fit: no delay from this move.
    let r = stage1(0.25, 1.0, |i, _, x| Some(if i > 250 { x + 0.5 } else { x }));
    assert_eq!(r.stage1_delay_s(), None);
    // Noise far beyond a laser's: refused, not guessed.
    let r = stage1(0.25, 1.0, |i, _, x| Some(x + 0.03 * noise(i)));
    assert_eq!(r.stage1_delay_s(), None);
}

/// Stage 3 of the paper's move: the reference ramps down from 1 m/s at
/// 0.25 m/s² to v_min = 0.1 over 3.6 s from t = 10 s; a drive of delay `d` and
/// ratio `k` (cruising at k·1 m/s before); `laser(i, t, x)` as in [`stage1`].
fn stage3(d: f64, k: f64, mut laser: impl FnMut(usize, f64, f64) -> Option<f64>) -> SpeedRatio {
    let mut r = SpeedRatio::default();
    let t2 = 10.0;
    let dec = Segment::ramp(t2, 1.0, -0.25, 3.6);
    for i in 0..=360 {
        let t = t2 + i as f64 * 0.01;
        let te = (t - t2 - d).max(0.0);
        // 6 m travelled before the ramp, then the delayed ramp.
        let x = 6.0 + k * ((t - t2) - 0.125 * te * te);
        if let Some(x) = laser(i, t, x) {
            r.observe(RatioWindow::RampDown, t, dec, 0.1, x);
        }
    }
    r
}

#[test]
fn stage3_delay_is_the_zero_of_the_fitted_speed_line() {
    let r = stage3(0.2, 0.985, |_, _, x| Some(x));
    let d = r.stage3_delay_s().unwrap();
    assert!((d - 0.2).abs() < 1e-6, "{d}");
    assert_eq!(r.stage1_delay_s(), None, "stage 3 does not feed stage 1");
    // Laser noise and quantisation, as for stage 1.
    let r = stage3(0.2, 0.985, |i, _, x| {
        Some(((x + 9e-4 * noise(i)) / 1e-4).round() * 1e-4)
    });
    let d = r.stage3_delay_s().unwrap();
    assert!((d - 0.2).abs() < 0.005, "{d}");
    // Stale values (a PLC link) and glitches are tolerated.
    let mut prev = 0.0;
    let r = stage3(0.25, 1.0, |i, _, x| {
        let out = if i % 7 == 0 { prev } else { x };
        prev = out;
        Some(if i % 50 == 3 { out + 0.2 } else { out })
    });
    assert!((r.stage3_delay_s().unwrap() - 0.25).abs() < 0.005);
    // No laser, far too much noise, a jump for good: nothing.
    assert_eq!(stage3(0.2, 1.0, |_, _, _| None).stage3_delay_s(), None);
    assert_eq!(
        stage3(0.2, 1.0, |i, _, x| Some(x + 0.03 * noise(i))).stage3_delay_s(),
        None
    );
    assert_eq!(
        stage3(0.2, 1.0, |i, _, x| Some(if i > 250 { x + 0.5 } else { x })).stage3_delay_s(),
        None
    );
    // A stage 3 too short to fit (a shrunk profile: 1.1 → 0.1 m/s in 0.2 s).
    let mut r = SpeedRatio::default();
    let dec = Segment::ramp(0.0, 0.11, -0.05, 0.2);
    for i in 0..=20 {
        let t = i as f64 * 0.01;
        r.observe(RatioWindow::RampDown, t, dec, 0.1, 0.11 * t);
    }
    assert_eq!(r.stage3_delay_s(), None);
}

/// A drive at its ramp limit during stage 1: speed lost in the chatter band at the
/// start (here 12 mm/s) is not made up before the cruise, so stage 1 reads a delay
/// longer by lost/(k·a) — the delay of the acceleration, not of stage 3's ramp,
/// which the drive follows. The two fits tell them apart.
#[test]
fn a_saturated_stage1_reads_long_and_stage3_does_not() {
    let (d, k, lost) = (0.2, 1.0, 0.012);
    let r = stage1(d, k, |_, t, x| {
        let te = (t - d).max(0.0);
        Some(x - lost * (te - 0.2).max(0.0))
    });
    let d1 = r.stage1_delay_s().unwrap();
    assert!((d1 - (d + lost / (k * 0.25))).abs() < 0.002, "{d1}");
    let r = stage3(d, k, |_, _, x| Some(x));
    assert!((r.stage3_delay_s().unwrap() - d).abs() < 1e-6);
}

#[test]
fn stage1_without_enough_signal_gives_nothing() {
    // No laser at all.
    assert_eq!(stage1(0.2, 1.0, |_, _, _| None).stage1_delay_s(), None);
    assert_eq!(
        stage1(0.2, 1.0, |_, _, _| Some(f64::NAN)).stage1_delay_s(),
        None
    );
    // A short move: the ramp stays below v_min, nothing is fitted.
    let mut r = SpeedRatio::default();
    let acc = Segment::ramp(0.0, 0.0, 0.02, 4.0);
    for i in 0..=400 {
        let t = i as f64 * 0.01;
        r.observe(RatioWindow::RampUp, t, acc, 0.1, 0.01 * t * t);
    }
    assert_eq!(r.stage1_delay_s(), None);
    assert_eq!(r.fitted(), None);
    // Only the first quarter of the window seen (the laser lost after 1.9 s).
    let r = stage1(0.2, 1.0, |_, t, x| (t < 1.9).then_some(x));
    assert_eq!(r.stage1_delay_s(), None);
}

/// Stage 1 (delay 0.2 s, ratio 0.985) through a 10 ms PLC that stalls `stalls`
/// `(at_s, len_s)` (its cycle resumes at the stall's end, at a new phase), each value
/// landing 0.5 ms after its scan, read by a controller on a fixed 10 ms grid (phase
/// 3.7 ms). `stamped`: each value is timed by its first landing (the daemon's arrival
/// stamp); else by the cycle that first reads it (the age moves with every stall).
fn stage1_through_a_stalling_plc(stalls: &[(f64, f64)], stamped: bool) -> SpeedRatio {
    let (d, k, latency) = (0.2, 0.985, 0.0005);
    let x_at = |t: f64| k * 0.125 * (t - d).max(0.0).powi(2);
    let mut landings = Vec::new();
    let mut scan = 0.0;
    while scan <= 4.1 {
        landings.push((scan + latency, x_at(scan)));
        scan += 0.01;
        if let Some(&(at, len)) = stalls.iter().find(|s| scan > s.0 && scan - 0.01 <= s.0) {
            scan = at + len;
        }
    }
    let mut r = SpeedRatio::default();
    let acc = Segment::ramp(0.0, 0.0, 0.25, 4.0);
    let mut seen: Option<(f64, f64)> = None;
    for i in 0..=410 {
        let now = 0.0037 + 0.01 * i as f64;
        let newest = landings.iter().rev().find(|l| l.0 <= now);
        if let Some(&(at, x)) = newest {
            if seen.is_none_or(|s| s.1 != x) {
                seen = Some((if stamped { at } else { now }, x));
            }
        }
        if let Some((t, x)) = seen {
            r.observe(RatioWindow::RampUp, t, acc, 0.1, x);
        }
    }
    r
}

/// The age steps a stalling PLC gives the reading cycle's time do not reach a fit
/// that takes each value at its arrival: the delay is the drive's plus the PLC's
/// scan-to-arrival latency, one stall or six (crane-sim under load), where the
/// reading cycle's times move it by several milliseconds.
#[test]
fn arrival_stamps_take_the_age_steps_out_of_the_stage1_fit() {
    let one = [(2.1, 0.035)];
    let six: Vec<(f64, f64)> = (0..6)
        .map(|j| {
            (
                1.5 + 0.4137 * f64::from(j),
                [0.014, 0.035, 0.061][j as usize % 3],
            )
        })
        .collect();
    for stalls in [&one[..], &six[..]] {
        let want = 0.2 + 0.0005;
        let d = stage1_through_a_stalling_plc(stalls, true)
            .stage1_delay_s()
            .expect("a delay");
        assert!((d - want).abs() < 5e-4, "{} stall(s): {d}", stalls.len());
        let read = stage1_through_a_stalling_plc(stalls, false)
            .stage1_delay_s()
            .expect("a delay");
        eprintln!(
            "{} stall(s): stamped {d:.4} s, read {read:.4} s",
            stalls.len()
        );
    }
    // What the test guards: timed by the reading cycle, six stalls move the delay.
    let read = stage1_through_a_stalling_plc(&six, false)
        .stage1_delay_s()
        .expect("a delay");
    assert!((read - 0.2005).abs() > 0.008, "{read}");
}

#[test]
fn a_delay_fit_reports_its_quality_and_the_slope_ratio_checks_its_curvature() {
    // Noise-free: the delay exactly, a tiny standard error, the curvature's ratio.
    let clean = stage1(0.2, 0.985, |_, _, x| Some(x));
    let f = clean.stage1_delay_fit().expect("a fit");
    assert!((f.delay_s - 0.2).abs() < 1e-6 && f.se_s < 1e-4, "{f:?}");
    assert!(
        (f.ramp_ratio - 0.985).abs() < 1e-6 && f.span_s > 1.0,
        "{f:?}"
    );
    // Noisy (σ ≈ 0.5 mm): the same delay as before, with its standard error.
    let noisy = stage1(0.2, 0.985, |i, _, x| Some(x + 9e-4 * noise(i)));
    let f = noisy.stage1_delay_fit().expect("a fit");
    assert_eq!(Some(f.delay_s), noisy.stage1_delay_s());
    assert!(
        f.se_s > 1e-4 && f.se_s < 0.005 && f.residual_m > 1e-4,
        "{f:?}"
    );
    assert!((f.delay_s - 0.2).abs() < 3.0 * f.se_s + 1e-3, "{f:?}");
    // No slope ratio from stage 1 alone (its curvature is what it would check) ...
    assert_eq!(noisy.slope_ratio(), None);
    // ... a cruise gives one, and the next move keeps it as the prior.
    let mut r = noisy;
    let cru = Segment::constant(4.0, 1.0);
    for i in 0..=300 {
        let t = 4.0 + i as f64 * 0.01;
        r.observe(RatioWindow::Cruise, t, cru, 0.1, 2.0 + 0.98 * (t - 4.0));
    }
    assert!((r.slope_ratio().unwrap() - 0.98).abs() < 1e-6);
    r.reset();
    assert!((r.slope_ratio().unwrap() - 0.98).abs() < 1e-6);
}

/// What [`SpeedRatio::fitted`] keeps (each fit's ratio, solved at its first read
/// after a sample) is what its fits give at every step of a move's windows: ramp
/// up, cruise, ramp down, creep, a second ramp up; a glitch and a missing value
/// between. Read after every sample, and after every third.
#[test]
fn the_kept_ratios_are_what_the_fits_give_at_every_sample() {
    let line = |l: &SpeedLine, v: f64| {
        (l.fit.span_s() >= CRUISE_MIN_SPAN_S && v > 0.0)
            .then(|| l.fit.slope().map(|s| s / v))
            .flatten()
    };
    use RatioWindow::{Creep, Cruise, Other, RampDown, RampUp};
    for every in [1, 3] {
        let mut r = SpeedRatio::default();
        let windows = [
            (RampUp, Segment::ramp(0.0, 0.0, 0.25, 4.0), 0.97),
            (Cruise, Segment::constant(4.0, 1.0), 0.98),
            (RampDown, Segment::ramp(7.0, 1.0, -0.25, 3.6), 0.98),
            (Creep, Segment::constant(10.6, 0.1), 0.99),
            (RampUp, Segment::ramp(13.6, 0.1, 0.25, 2.0), 0.96),
            (Other, Segment::constant(15.6, 0.0), 1.0),
        ];
        let (mut x, mut t_last, mut n) = (0.0, 0.0, 0);
        for (window, seg, k) in windows {
            // A ramp to its end, a constant piece for 3 s.
            let end = if seg.accel_mps2 == 0.0 {
                seg.t0_s + 3.0
            } else {
                seg.t_end_s
            };
            let mut i = 0;
            while seg.t0_s + 0.01 * f64::from(i) < end {
                let t = seg.t0_s + 0.01 * f64::from(i);
                x += k * seg.speed_at(t - 0.2) * (t - t_last);
                t_last = t;
                let reading = match i {
                    57 => x + 0.2,
                    91 => f64::NAN,
                    _ => x,
                };
                r.observe(window, t, seg, 0.1, reading);
                n += 1;
                i += 1;
                if n % every != 0 {
                    continue;
                }
                let (cruise, creep) = (line(&r.cruise, 1.0), line(&r.creep, 0.1));
                assert_eq!((r.cruise.ratio(), r.creep.ratio()), (cruise, creep), "{t}");
                let live = cruise.or(creep).or_else(|| r.accel.ratio());
                let live = live.filter(|k| SpeedRatio::plausible(*k));
                assert_eq!(r.fitted(), live, "{window:?} {t}");
                assert_eq!(r.fitted(), live, "read again: {window:?} {t}");
            }
        }
        assert!((r.ratio() - 0.98).abs() < 1e-3, "{}", r.ratio());
    }
}
