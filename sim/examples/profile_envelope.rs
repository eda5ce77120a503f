//! The motion-profile envelope table of docs/RESULTS.md: `paper` against
//! `direct` against the zero-sway time bound over the default envelope of
//! distances, ropes and drives (v_max 1 m/s, v_min 0.1 m/s, the default
//! plant), on stdout.
//!
//! `cargo run --release -p crane-sim --example profile_envelope`; `SEEDS=N`
//! runs each case over N seeds (default 5).

use crane_sim::compare_profiles::{compare_profiles, default_envelope, ProfileTable};
use crane_sim::plant::PlantParams;

fn main() -> std::process::ExitCode {
    let seeds = match std::env::var("SEEDS") {
        Err(_) => 5,
        Ok(s) => match s.trim().parse() {
            Ok(n) => n,
            Err(e) => {
                eprintln!("SEEDS: a whole number, got {s:?} ({e})");
                return std::process::ExitCode::FAILURE;
            }
        },
    };
    match compare_profiles(
        &default_envelope(),
        seeds,
        &PlantParams::default(),
        1.0,
        0.1,
    ) {
        Ok(rows) => {
            println!("{}", ProfileTable(&rows));
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("compare profiles: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
