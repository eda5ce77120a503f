//! A fixed workload for counting the planner step's instructions: three moves
//! (8 m, back to 0.5 m, 8 m) per profile in closed loop on the default plant, learning
//! on, so the step runs every stage and the lessons. Wall-clock benches on a shared
//! machine scatter by tens of percent between identical runs; an instruction count
//! does not, so two builds can be compared exactly:
//!
//! ```sh
//! cargo build --release -p crane-sim --example step_instructions
//! valgrind --tool=callgrind --toggle-collect='*step_sampled*' \
//!     target/release/examples/step_instructions
//! ```
//! (`Collected` is the planner step's instructions over the run; the figures are in
//! docs/RESULTS.md.)
use crane_core::planner::{MotionProfile, Planner};
use crane_sim::compare::commissioned_planner_params;
use crane_sim::plant::{Plant, PlantParams};
use crane_sim::runner::{run_move, RunOptions};

fn main() {
    let nominal = PlantParams::default();
    let (params, _) = commissioned_planner_params(&nominal, 4.0, 1.0, 0.1).expect("commission");
    for profile in [MotionProfile::Paper, MotionProfile::Direct] {
        let params = params.clone().with_profile(profile).expect("params");
        let mut planner = Planner::new(params);
        let mut plant = Plant::new(PlantParams::default()).expect("plant");
        let opts = RunOptions::default();
        let mut steps = 0.0;
        for target in [8.0, 0.5, 8.0] {
            let r = run_move(&mut planner, &mut plant, target, 4.0, &opts).expect("run");
            steps += (r.move_time_s + opts.settle_s) / 0.01;
            println!(
                "{profile:?} to {target}: error {:.4} m, {:.2} s",
                r.final_error_m, r.move_time_s
            );
        }
        println!("{profile:?}: about {steps:.0} planner steps");
    }
}
