//! Issue 21's by-the-book envelope harness on a handful of its cases, one seed: every
//! row complete and sane (both profiles arrived, figures finite). The accuracy goals
//! (5 mm, 0.3°) are not asserted — `direct` does not meet them yet on a crane
//! configured by the book —; the table is printed instead (`--nocapture`), and the
//! whole envelope is `cargo run --release -p crane-sim --example profile_envelope`.

use crane_sim::compare_profiles::{
    by_the_book_envelope, compare_profiles, EnvelopeTable, Moves, ProfileCase, ProfileFigures,
    Setup,
};
use crane_sim::plant::PlantParams;

/// The configured delay error of a by-the-book case, s.
fn error_s(c: &ProfileCase) -> f64 {
    match c.setup {
        Setup::ByTheBook { dead_time_error_s } => dead_time_error_s,
        Setup::Commissioned => f64::NAN,
    }
}

/// Which case of the envelope a test case is.
type Pick = fn(&ProfileCase) -> bool;

/// The cases run: the chain and the hardest single moves of the envelope, each found
/// in it (so a change of the envelope that drops one fails here).
fn chosen_cases() -> Vec<ProfileCase> {
    let envelope = by_the_book_envelope();
    let picks: [(&str, Pick); 5] = [
        ("the chain", |c| matches!(c.moves, Moves::Chain { .. })),
        ("slow drive configured 0.05 s long, 8 m", |c| {
            c.dead_time_s == 0.10 && c.lag_s == 0.15 && error_s(c) > 0.0 && c.distance_m == 8.0
        }),
        ("short rope, longest delay configured short", |c| {
            c.rope_length_m == 1.0 && c.dead_time_s == 0.25 && c.lag_s == 0.15 && error_s(c) < 0.0
        }),
        ("short move on the longest rope", |c| {
            c.distance_m == 0.2 && c.rope_length_m == 12.0
        }),
        ("long move on the longest rope, longest delay", |c| {
            c.distance_m == 25.0 && c.rope_length_m == 12.0 && c.dead_time_s == 0.25
        }),
    ];
    picks
        .iter()
        .map(|(what, pick)| {
            *envelope
                .iter()
                .find(|c| pick(c))
                .unwrap_or_else(|| panic!("the envelope has no case: {what}"))
        })
        .collect()
}

#[track_caller]
fn assert_sane(p: &ProfileFigures, profile: &str, case: &ProfileCase) {
    let what = format!("{profile} on {case:?}: {p:?}");
    assert_eq!((p.runs, p.arrived), (1, 1), "{what}");
    assert!(
        p.mean_time_s.is_finite() && p.mean_time_s > 0.0 && p.max_time_s >= p.mean_time_s,
        "{what}"
    );
    assert!(p.max_time_s < 200.0, "{what}");
    for v in [p.max_abs_error_m, p.max_residual_deg, p.max_sway_deg] {
        assert!(v.is_finite() && v >= 0.0, "{what}");
    }
    // Sane, not accurate: a move that stopped half a metre off is a broken harness.
    assert!(p.max_abs_error_m < 0.5, "{what}");
}

#[test]
fn by_the_book_rows_are_complete_and_sane() {
    let cases = chosen_cases();
    let rows = compare_profiles(&cases, 1, &PlantParams::default(), 1.0, 0.1).expect("compare");
    println!("{}", EnvelopeTable(&rows));
    assert_eq!(rows.len(), cases.len());
    for (row, case) in rows.iter().zip(&cases) {
        assert_eq!(&row.case, case);
        assert!(row.bound_s.is_finite() && row.bound_s > 0.0, "{row:?}");
        assert_sane(&row.paper, "paper", case);
        assert_sane(&row.direct, "direct", case);
    }
}
