use super::*;
use crate::planner::G_MPS2;

/// The swing left after the dip from phasor `p` (exact steps), with the trolley
/// seeing the reference at profile `s` at `s − s_now + lead` after the sample.
fn residual_rad(dip: &Dip, x: &DipInputs) -> f64 {
    let w = x.omega_radps;
    let (mut th, mut rate) = (x.phasor_rad.re, x.phasor_rad.im * w);
    let h = 1e-4;
    let mut t = 0.0;
    while t < x.lead_s + dip.end_s() - x.s_now + 0.5 {
        let s = x.s_now + (t - x.lead_s) + 0.5 * h;
        let acc = -x.ratio * dip.accel(s);
        let centre = -acc / G_MPS2;
        let (sn, c) = (w * h).sin_cos();
        let phi = th - centre;
        (th, rate) = (centre + phi * c + rate / w * sn, -phi * w * sn + rate * c);
        t += h;
    }
    th.hypot(rate / w)
}

fn inputs(p: Complex64, rope_m: f64, until_s: f64) -> DipInputs {
    let omega = (G_MPS2 / rope_m).sqrt();
    DipInputs {
        phasor_rad: p,
        omega_radps: omega,
        rope_length_m: rope_m,
        ratio: 0.985,
        v_cruise_mps: 1.0,
        rate_mps2: omega / std::f64::consts::TAU,
        s_now: 3.0,
        lead_s: 0.23,
        until_s,
    }
}

#[test]
fn the_dip_cancels_every_phase_with_time_to_spare() {
    for rope_m in [1.0, 4.0] {
        let amp = 0.4f64.to_radians();
        for j in 0..16 {
            let p = Complex64::from_polar(amp, j as f64 * std::f64::consts::TAU / 16.0);
            let x = inputs(p, rope_m, 3.0 + 20.0);
            let dip = plan_dip(x).expect("time enough");
            assert!(dip.from_s >= x.s_now && dip.end_s() <= x.until_s, "{dip:?}");
            assert!(dip.dv_mps > 0.0 && dip.dv_mps < 0.05, "{dip:?}");
            let left = residual_rad(&dip, &x);
            assert!(
                left < 0.03 * amp,
                "rope {rope_m} phase {j}: {left} of {amp}"
            );
        }
    }
}

#[test]
fn a_short_cruise_takes_a_narrower_dip_or_none() {
    let p = Complex64::from_polar(0.3f64.to_radians(), 1.0);
    let wide = plan_dip(inputs(p, 1.0, 30.0)).unwrap();
    let mut shorter = 0;
    for until in [3.6, 4.0, 4.4] {
        if let Some(d) = plan_dip(inputs(p, 1.0, until)) {
            assert!(d.end_s() <= until && d.width_s <= wide.width_s);
            assert!(residual_rad(&d, &inputs(p, 1.0, until)) < 0.03 * p.norm());
            shorter += 1;
        }
    }
    assert!(shorter >= 1);
    assert_eq!(plan_dip(inputs(p, 1.0, 3.1)), None);
}

#[test]
fn the_dip_is_a_lowering_at_the_planned_rate() {
    let x = inputs(Complex64::new(0.004, -0.002), 1.0, 30.0);
    let dip = plan_dip(x).unwrap();
    let mut area = 0.0;
    let h = 1e-4;
    let mut s = dip.from_s - 0.1;
    while s < dip.end_s() + 0.1 {
        let v = dip.speed(s);
        assert!((0.0..=dip.dv_mps + 1e-12).contains(&v));
        assert!(dip.accel(s).abs() <= x.rate_mps2 + 1e-12);
        area += v * h;
        s += h;
    }
    let exact = dip.area(dip.end_s() + 0.1) - dip.area(dip.from_s - 0.1);
    assert!((area - exact).abs() < 1e-6, "{area} {exact}");
    assert!((exact - dip.dv_mps * dip.width_s).abs() < 1e-9);
}

#[test]
fn unusable_inputs_or_a_swing_too_large_give_no_dip() {
    let p = Complex64::new(0.002, 0.0);
    for bad in [
        DipInputs {
            ratio: 0.0,
            ..inputs(p, 1.0, 30.0)
        },
        DipInputs {
            lead_s: f64::NAN,
            ..inputs(p, 1.0, 30.0)
        },
        DipInputs {
            phasor_rad: Complex64::new(f64::INFINITY, 0.0),
            ..inputs(p, 1.0, 30.0)
        },
        inputs(Complex64::new(0.2, 0.0), 1.0, 30.0),
    ] {
        assert_eq!(plan_dip(bad), None);
    }
}
