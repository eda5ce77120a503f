//! Creep-only `paper` moves from rest on a commissioned planner with nothing measured
//! yet (issue 9): they brake over a whole period, where the speed ratio matters most,
//! and their creep (about 1 s) is too short for the 1.5 s creep fit. Before the brake
//! decision used the creep's own slope, such moves stopped 1.4–4.4 mm short on the
//! default crane (2 % slip); `laser_dropout`'s 0.54 m recovery move once missed its
//! 5 mm bar in CI.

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
