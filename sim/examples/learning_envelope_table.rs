//! The whole learning envelope grid of docs/RESULTS.md: every crane of the
//! envelope (dead time 0.10–0.25 s configured ±0.05 s wrong, lag 0–0.1 s, slip
//! 0–3 %) over ropes 1–12 m and moves 0.3–25 m, learning on against off, as a
//! markdown table on stderr with every move worse than today's and the totals.
//! sim/tests/closed_loop.rs checks a sample of the same grid.
//!
//! `cargo run --release -p crane-sim --example learning_envelope_table`;
//! `ENVELOPE_SEEDS=0,100,200,300,400` runs it once per seed base (default `0`,
//! the recorded table) and prints each one's table and totals.

use crane_testkit::envelope::{envelope, print_envelope};

fn main() -> std::process::ExitCode {
    let bases = std::env::var("ENVELOPE_SEEDS").unwrap_or_else(|_| "0".into());
    let mut seeds = Vec::new();
    for base in bases.split(',') {
        match base.trim().parse::<u64>() {
            Ok(b) => seeds.push(b),
            Err(e) => {
                eprintln!("ENVELOPE_SEEDS: comma-separated integers, got {base:?} ({e})");
                return std::process::ExitCode::FAILURE;
            }
        }
    }
    for base in seeds {
        eprintln!("seed base {base}:");
        let cases = envelope(1, &[1.0, 2.0, 4.0, 12.0], &[0.3, 2.0, 8.0, 25.0], base);
        print_envelope(&cases);
    }
    std::process::ExitCode::SUCCESS
}
