//! The paper's Table 2 as docs/RESULTS.md gives it (online five-stage planning
//! against offline time-based planning and PID, travels 4, 6 and 8 m at a 4 m
//! rope, 20 seeds, the default plant), on stdout. `crane-sim compare` prints
//! the same comparison with its own settings.
//!
//! `cargo run --release -p crane-sim --example table2`

use crane_sim::compare::compare;
use crane_sim::plant::PlantParams;

fn main() -> std::process::ExitCode {
    match compare(&[4.0, 6.0, 8.0], 4.0, 20, &PlantParams::default()) {
        Ok(r) => {
            println!("{r}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("compare: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
