//! The motion-profile envelope tables of docs/RESULTS.md: `paper` against
//! `direct` against the zero-sway time bound (v_max 1 m/s, v_min 0.1 m/s, the
//! default plant), on stdout.
//!
//! `cargo run --release -p crane-sim --example profile_envelope` prints issue 21's
//! envelope: each crane as a new user configures it (`dead_time_s` the drive's
//! dead time, up to 0.05 s wrong, and the braking table measured keeping it),
//! the first move after start, plus a chain of four moves
//! ([`by_the_book_envelope`]), with a summary line per profile.
//! `ENVELOPE=commissioned` prints issue 10's envelope instead: each planner
//! commissioned on its plant, the measured move after a 6 m warm-up
//! ([`default_envelope`], the table docs/RESULTS.md shows). `SEEDS=N` runs each
//! case over N seeds (default 3).

use std::process::ExitCode;

use crane_sim::compare_profiles::{
    by_the_book_envelope, compare_profiles, default_envelope, EnvelopeTable, ProfileTable,
};
use crane_sim::plant::PlantParams;

/// Which envelope `ENVELOPE` asks for.
enum Envelope {
    ByTheBook,
    Commissioned,
}

fn from_env() -> Result<(Envelope, u64), String> {
    let seeds = match std::env::var("SEEDS") {
        Err(_) => 3,
        Ok(s) => s
            .trim()
            .parse()
            .map_err(|e| format!("SEEDS: a whole number, got {s:?} ({e})"))?,
    };
    let envelope = match std::env::var("ENVELOPE").as_deref() {
        Err(_) | Ok("by-the-book") => Envelope::ByTheBook,
        Ok("commissioned") => Envelope::Commissioned,
        Ok(other) => {
            return Err(format!(
                "ENVELOPE: `by-the-book` (default) or `commissioned`, got {other:?}"
            ))
        }
    };
    Ok((envelope, seeds))
}

fn main() -> ExitCode {
    let (envelope, seeds) = match from_env() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let cases = match envelope {
        Envelope::ByTheBook => by_the_book_envelope(),
        Envelope::Commissioned => default_envelope(),
    };
    let rows = match compare_profiles(&cases, seeds, &PlantParams::default(), 1.0, 0.1) {
        Ok(rows) => rows,
        Err(e) => {
            eprintln!("compare profiles: {e}");
            return ExitCode::FAILURE;
        }
    };
    match envelope {
        Envelope::ByTheBook => {
            println!(
                "Both profiles as a new user's crane is configured: dead_time_s = the drive's dead time + the error shown, the braking table measured keeping it (at rope 4 m, through the 10 ms PLC link); the first move after start, learning on; {seeds} seeds per case. Times from the command to standstill (a chain: its slowest move), errors on the true position, sway 2 s after arrival (a chain: 1 s after, as the next move starts).\n"
            );
            print!("{}", EnvelopeTable(&rows));
        }
        Envelope::Commissioned => println!("{}", ProfileTable(&rows)),
    }
    ExitCode::SUCCESS
}
