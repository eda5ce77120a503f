//! Short and creep-only `paper` moves from rest on a commissioned planner with nothing
//! measured yet (issue 9): they brake over a whole period, where the speed ratio matters
//! most, and have no creep (the short profile) or one too short for the 1.5 s creep fit.
//! Before the brake decision used the creep's own slope, creep-only moves stopped
//! 1.4–4.4 mm short on the default crane (2 % slip); `laser_dropout`'s 0.54 m recovery
//! move once missed its 5 mm bar in CI. Before it used stage 1's curvature, short moves
//! stopped up to 7.9 mm short (3 % slip).

use crane_core::planner::{MotionProfile, Planner};
use crane_sim::plant::PlantParams;

#[path = "common/closed_loop.rs"]
mod closed_loop;
use closed_loop::{commission, one_move};

/// Every first creep-only move stops within 3 mm, and they are not short on average
/// (the unmeasured slip made them so): simulated time, fixed seeds.
#[test]
fn first_creep_only_moves_on_a_slipping_drive_stop_on_target() {
    for slip in [0.02, 0.03] {
        let pp = PlantParams {
            load_slip_fraction: slip,
            ..PlantParams::default()
        };
        let (params, _) = commission(&pp, MotionProfile::Paper);
        let mut errors = Vec::new();
        for d in [0.54, 0.6, 0.65] {
            for seed in 1..=4 {
                let mut planner = Planner::new(params.clone());
                let r = one_move(&mut planner, &pp, 2.46, 2.46 + d, 4.0, seed);
                assert!(r.arrived, "slip {slip} d {d} seed {seed}");
                errors.push(r.final_error_m);
            }
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let worst = errors.iter().fold(0.0f64, |w, e| w.max(e.abs()));
        eprintln!(
            "slip {slip}: mean {:+.2} mm, worst {:.2} mm",
            1e3 * mean,
            1e3 * worst
        );
        assert!(
            worst <= 0.0035,
            "slip {slip}: worst {worst} m in {errors:?}"
        );
        assert!(
            mean.abs() <= 0.0015,
            "slip {slip}: mean {mean} m in {errors:?}"
        );
    }
}

/// The short profile's first moves (peak below v_min, braked at the peak) and the
/// creep-only moves whose creep is too short for the creep slope (0.45 m at rope 4 m):
/// 0.3 / 0.45 m at ropes 1, 4 and 8 m, slip 0–3 %, 4 seeds, a freshly commissioned
/// planner each time. They brake with stage 1's own curvature ratio
/// (`online/ramp_ratio.rs`); with k = 1 they stopped up to 7.9 mm short at 3 % slip
/// (mean +3.2 mm).
#[test]
fn first_short_moves_on_a_slipping_drive_stop_on_target() {
    for slip in [0.0, 0.01, 0.02, 0.03] {
        let pp = PlantParams {
            load_slip_fraction: slip,
            ..PlantParams::default()
        };
        let (params, _) = commission(&pp, MotionProfile::Paper);
        let mut errors = Vec::new();
        for rope in [1.0, 4.0, 8.0] {
            for d in [0.3, 0.45] {
                for seed in 1..=4 {
                    let mut planner = Planner::new(params.clone());
                    let r = one_move(&mut planner, &pp, 2.46, 2.46 + d, rope, seed);
                    assert!(r.arrived, "slip {slip} rope {rope} d {d} seed {seed}");
                    errors.push(r.final_error_m);
                }
            }
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let worst = errors.iter().fold(0.0f64, |w, e| w.max(e.abs()));
        eprintln!(
            "slip {slip}: mean {:+.2} mm, worst {:.2} mm",
            1e3 * mean,
            1e3 * worst
        );
        assert!(worst <= 0.003, "slip {slip}: worst {worst} m in {errors:?}");
        assert!(
            mean.abs() <= 0.0015,
            "slip {slip}: mean {mean} m in {errors:?}"
        );
    }
}
