//! Short and creep-only `paper` moves from rest on a commissioned planner with nothing
//! measured yet (issue 9): they brake over a whole period, where the speed ratio matters
//! most, and have no creep (the short profile) or one too short for the 1.5 s creep fit.
//! Before the brake decision used the creep's own slope, creep-only moves stopped
//! 1.4–4.4 mm short on the default crane (2 % slip); `laser_dropout`'s 0.54 m recovery
//! move once missed its 5 mm bar in CI. Before it used stage 1's curvature, short moves
//! stopped up to 7.9 mm short (3 % slip).

use crane_core::planner::{MotionProfile, Planner};
use crane_sim::plant::PlantParams;

use crane_testkit::closed_loop::{commission, one_move};

/// The final errors of first moves 2.46 m → 2.46 + d at each (rope, d) and seeds 1–4
/// on the default plant with `slip`, each by a planner freshly commissioned on it.
fn first_moves(slip: f64, moves: &[(f64, f64)]) -> Vec<f64> {
    let pp = PlantParams {
        load_slip_fraction: slip,
        ..PlantParams::default()
    };
    let (params, _) = commission(&pp, MotionProfile::Paper);
    let mut errors = Vec::new();
    for &(rope, d) in moves {
        for seed in 1..=4 {
            let mut planner = Planner::new(params.clone());
            let r = one_move(&mut planner, &pp, 2.46, 2.46 + d, rope, seed);
            assert!(r.arrived, "slip {slip} rope {rope} d {d} seed {seed}");
            errors.push(r.final_error_m);
        }
    }
    errors
}

/// Every error within `worst_m`, their mean within 1.5 mm.
fn assert_on_target(slip: f64, errors: &[f64], worst_m: f64) {
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let worst = errors.iter().fold(0.0f64, |w, e| w.max(e.abs()));
    eprintln!(
        "slip {slip}: mean {:+.2} mm, worst {:.2} mm",
        1e3 * mean,
        1e3 * worst
    );
    assert!(
        worst <= worst_m,
        "slip {slip}: worst {worst} m in {errors:?}"
    );
    assert!(
        mean.abs() <= 0.0015,
        "slip {slip}: mean {mean} m in {errors:?}"
    );
}

/// Every first creep-only move stops within 3.5 mm, and they are not short on average
/// (the unmeasured slip made them so): simulated time, fixed seeds.
#[test]
fn first_creep_only_moves_on_a_slipping_drive_stop_on_target() {
    for slip in [0.02, 0.03] {
        let errors = first_moves(slip, &[(4.0, 0.54), (4.0, 0.6), (4.0, 0.65)]);
        assert_on_target(slip, &errors, 0.0035);
    }
}

/// The short profile's first moves (peak below v_min, braked at the peak) and the
/// creep-only moves whose creep is too short for the creep slope (0.45 m at rope 4 m):
/// 0.3 / 0.45 m at ropes 1, 4 and 8 m, slip 0–3 %. They brake with stage 1's own
/// curvature ratio (`estimate/ramp_ratio.rs`); with k = 1 they stopped up to 7.9 mm
/// short at 3 % slip (mean +3.2 mm), and 3.4 mm at 1 %.
#[test]
fn first_short_moves_on_a_slipping_drive_stop_on_target() {
    let moves: Vec<(f64, f64)> = [1.0, 4.0, 8.0]
        .into_iter()
        .flat_map(|rope| [(rope, 0.3), (rope, 0.45)])
        .collect();
    for slip in [0.0, 0.01, 0.02, 0.03] {
        assert_on_target(slip, &first_moves(slip, &moves), 0.003);
    }
}
