use super::*;
use crate::planner::G_MPS2;
use proptest::prelude::*;

/// The reference of the split move's acceleration at profile time `s`: `a_lim` for
/// one period, less the dip.
fn reference(p: &StartPlan, a_lim: f64, period: f64, s: f64) -> f64 {
    let s = s - p.delay_s;
    (a_lim * s.clamp(0.0, period)) - p.dip.speed(s)
}

/// Residual swing amplitude (rad) after the split move from `theta0`, `rate0` on a
/// linear pendulum whose trolley follows the reference `lead_s` late at `ratio`;
/// with the reference's largest speed and |rate|.
fn run(p: &StartPlan, x: &StartInputs, theta0: f64, rate0: f64) -> (f64, f64, f64) {
    let w = x.omega_radps;
    let l = G_MPS2 / (w * w);
    let period = TAU / w;
    let mut m = crate::planner::sway::SwayModel::swinging(theta0, rate0);
    let h = 1e-4;
    let end = p.delay_s + p.dip.end_s().max(period) + x.lead_s + 0.5;
    let (mut vmax, mut amax): (f64, f64) = (0.0, 0.0);
    let mut t = 0.0;
    while t < end {
        let r0 = reference(p, x.a_lim_mps2, period, t - x.lead_s);
        let r1 = reference(p, x.a_lim_mps2, period, t + h - x.lead_s);
        vmax = vmax.max(r1);
        amax = amax.max(((r1 - r0) / h).abs());
        m.step(x.ratio * (r1 - r0) / h, h, l);
        t += h;
    }
    (m.amplitude_rad(l), vmax, amax)
}

#[test]
fn a_two_degree_swing_at_rope_4_m_is_cancelled() {
    let w = (G_MPS2 / 4.0).sqrt();
    let period = TAU / w;
    let a_lim = 1.0 / period;
    for k in 0..12 {
        let phase = TAU * f64::from(k) / 12.0;
        let theta0 = 2f64.to_radians() * phase.cos();
        let rate0 = -2f64.to_radians() * w * phase.sin();
        let x = StartInputs {
            phasor_rad: Complex64::new(theta0, rate0 / w),
            omega_radps: w,
            ratio: 0.985,
            a_lim_mps2: a_lim,
            lead_s: 0.205,
        };
        let p = plan_start(x).expect("a split fits 2°");
        let (residual, vmax, amax) = run(&p, &x, theta0, rate0);
        assert!(
            residual < 0.01f64.to_radians(),
            "phase {phase}: {}°",
            residual.to_degrees()
        );
        assert!(
            vmax <= 1.0 + 1e-9 && amax <= a_lim * (1.0 + 1e-6),
            "{vmax} {amax}"
        );
        // Cheap: at most a period of waiting plus a metre of lost reference.
        assert!(p.delay_s < period && p.lost_m < 1.0, "{p:?}");
    }
}

#[test]
fn small_swings_and_bad_inputs_give_no_split() {
    let x = StartInputs {
        phasor_rad: Complex64::new(0.0001, 0.0),
        omega_radps: 1.5,
        ratio: 1.0,
        a_lim_mps2: 0.25,
        lead_s: 0.2,
    };
    assert_eq!(plan_start(x), None);
    let big = StartInputs {
        phasor_rad: Complex64::new(0.2, 0.0),
        ..x
    };
    assert_eq!(plan_start(big), None, "beyond 4·a_lim/g");
    for bad in [
        StartInputs {
            omega_radps: 0.0,
            phasor_rad: Complex64::new(0.03, 0.0),
            ..x
        },
        StartInputs {
            ratio: f64::NAN,
            phasor_rad: Complex64::new(0.03, 0.0),
            ..x
        },
        StartInputs {
            phasor_rad: Complex64::new(f64::NAN, 0.0),
            ..x
        },
    ] {
        assert_eq!(plan_start(bad), None);
    }
}

proptest! {
    #![proptest_config(crate::test_support::proptest_config(48, 0x22_57a7))]

    /// Any swing up to 3° (within reach of the ramp), any phase, rope and drive: the
    /// split leaves less than 0.02°, within v_max and a_lim.
    #[test]
    fn the_split_cancels_any_reachable_swing(
        rope_m in 1.0f64..10.0,
        amp_deg in 0.1f64..3.0,
        phase in 0.0f64..TAU,
        ratio in 0.95f64..1.02,
        lead_s in 0.0f64..0.5,
    ) {
        let w = (G_MPS2 / rope_m).sqrt();
        let period = TAU / w;
        let a_lim = 1.0 / period;
        let theta0 = amp_deg.to_radians() * phase.cos();
        let rate0 = -amp_deg.to_radians() * w * phase.sin();
        let x = StartInputs {
            phasor_rad: Complex64::new(theta0, rate0 / w),
            omega_radps: w,
            ratio,
            a_lim_mps2: a_lim,
            lead_s,
        };
        let reach = 4.0 * ratio * a_lim / G_MPS2;
        prop_assume!(amp_deg.to_radians() < 0.95 * reach);
        let p = plan_start(x);
        prop_assert!(p.is_some());
        let p = p.unwrap();
        let (residual, vmax, amax) = run(&p, &x, theta0, rate0);
        prop_assert!(residual < 0.02f64.to_radians(), "{}° {p:?}", residual.to_degrees());
        prop_assert!(vmax <= 1.0 + 1e-9 && amax <= a_lim * (1.0 + 1e-6));
    }
}
