//! The first 0.3 / 0.45 m move on every crane of the closed-loop envelope (dead
//! time 0.10–0.25 s configured ±0.05 s wrong, lag 0–0.1 s, slip 0–3 %) at ropes
//! 1–12 m, one seed, each by a planner freshly commissioned on it: every move's
//! line, then the worst and mean error and how many exceed 3 and 5 mm, on
//! stderr (docs/RESULTS.md gives the figures). sim/tests/short_moves.rs checks
//! short moves on the default crane.
//!
//! `cargo run --release -p crane-sim --example short_moves_table`

use crane_core::planner::{MotionProfile, Planner};
use crane_testkit::closed_loop::{drive, one_move, table_params};

fn main() {
    let mut errors = Vec::new();
    for dead in [0.10, 0.175, 0.25] {
        for offset in [-0.05, 0.05] {
            for lag in [0.0, 0.05, 0.1] {
                for slip in [0.0, 0.015, 0.03] {
                    let pp = drive(dead, lag, slip, 7);
                    let configured = (dead + offset).max(0.0);
                    let params = table_params(&pp, configured, MotionProfile::Paper);
                    for rope in [1.0, 2.0, 4.0, 8.0, 12.0] {
                        for d in [0.3, 0.45] {
                            let mut planner = Planner::new(params.clone());
                            let r = one_move(&mut planner, &pp, 1.0, 1.0 + d, rope, 11);
                            errors.push(r.final_error_m);
                        }
                    }
                }
            }
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let worst = errors.iter().fold(0.0f64, |w, e| w.max(e.abs()));
    let over = |mm: f64| errors.iter().filter(|e| e.abs() > 1e-3 * mm).count();
    eprintln!(
        "{} first moves: worst {:.2} mm, mean {:+.2} mm, over 3 mm {}, over 5 mm {}",
        errors.len(),
        1e3 * worst,
        1e3 * mean,
        over(3.0),
        over(5.0)
    );
}
