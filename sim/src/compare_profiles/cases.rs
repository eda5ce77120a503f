//! The case sets: issue 10's commissioned envelope and headline moves, and issue 21's
//! by-the-book envelope.
//!
//! # How the by-the-book envelope was chosen
//!
//! Its dimensions are the move ([`DISTANCES_M`] × [`ROPES_M`]) and the drive: the
//! plant's dead time ([`DEAD_TIMES_S`]), how wrong `dead_time_s` is configured
//! ([`DEAD_TIME_ERRORS_S`]), the motor lag ([`LAGS_S`]) and the slip ([`SLIPS`]). The
//! full factorial is 7·5·3⁴ = 2835 moves per profile and seed; instead the set is built
//! from four blocks, 47 cases:
//! - **Geometry** (17), on issue 21's crane as a new user configures it (0.15 s dead
//!   time + 0.05 s lag, 1.5 % slip, `dead_time_s = 0.15`): every distance at rope 4 m,
//!   8 m at every rope, and the geometric corners — short moves on the shortest and the
//!   longest rope, 2 and 4 m at rope 1 m, 25 m at rope 12 m — plus 25 m at rope 6 m,
//!   one of issue 21's acceptance moves (the one rope outside [`ROPES_M`]).
//! - **Drives at 8 m, rope 4 m** (9) and **drives at 4 m, rope 1 m** (9): the four
//!   drive dimensions through the L9(3⁴) orthogonal array ([`L9`]), in which every
//!   level of every dimension appears three times and every pair of levels of any two
//!   dimensions exactly once — so an effect of one dimension, or of two together, shows
//!   without the 81 combinations. Once on the reference long move, once on the short
//!   rope where the delay matters most (the sway period, 2 s, is closest to the delay).
//! - **Corners** (11) the two arrays miss or hold only once: the slow drive (0.10 s +
//!   0.15 s lag) configured 0.05 s long (issue 21's +95 mm: `dead_time_s = 0.15`) at 8
//!   and 0.5 m and 0.05 s short at 8 m; issue 21's crane configured 0.05 s short and
//!   long at 8 m and at 0.5 m; short rope with the longest delay and lag (0.25 + 0.15 s)
//!   configured short and long at 2 and 0.5 m; the long move on the long rope (25 m at
//!   12 m) with the longest delay configured short and long.
//! - **The chain** (1): four moves 0.5 ↔ 8.5 m at rope 4 m on issue 21's crane, each
//!   started 1 s after the previous one arrived ([`chained_case`]).

use super::{Moves, ProfileCase, Setup};

/// Move lengths of the by-the-book envelope, m.
pub const DISTANCES_M: [f64; 7] = [0.2, 0.5, 1.0, 2.0, 4.0, 8.0, 25.0];
/// Rope lengths of the by-the-book envelope, m.
pub const ROPES_M: [f64; 5] = [1.0, 2.0, 4.0, 8.0, 12.0];
/// Plant dead times of the by-the-book envelope, s.
pub const DEAD_TIMES_S: [f64; 3] = [0.10, 0.15, 0.25];
/// Configured `dead_time_s` minus the plant's, s.
pub const DEAD_TIME_ERRORS_S: [f64; 3] = [-0.05, 0.0, 0.05];
/// Motor lags (first-order time constants) of the by-the-book envelope, s.
pub const LAGS_S: [f64; 3] = [0.0, 0.05, 0.15];
/// Load slip fractions of the by-the-book envelope.
pub const SLIPS: [f64; 3] = [0.0, 0.015, 0.03];

/// The L9(3⁴) orthogonal array: level indices of (dead time, configured error, lag,
/// slip); in any two columns every pair of levels appears exactly once.
pub const L9: [[usize; 4]; 9] = [
    [0, 0, 0, 0],
    [0, 1, 1, 1],
    [0, 2, 2, 2],
    [1, 0, 1, 2],
    [1, 1, 2, 0],
    [1, 2, 0, 1],
    [2, 0, 2, 1],
    [2, 1, 0, 2],
    [2, 2, 1, 0],
];

/// A drive as configured: the plant's dead time, lag and slip, and the error of the
/// configured `dead_time_s`.
#[derive(Debug, Clone, Copy)]
struct Drive {
    dead_time_s: f64,
    dead_time_error_s: f64,
    lag_s: f64,
    slip: f64,
}

/// Issue 21's crane with the config a new user writes (`dead_time_s = 0.15`).
const ISSUE_CRANE: Drive = Drive {
    dead_time_s: 0.15,
    dead_time_error_s: 0.0,
    lag_s: 0.05,
    slip: 0.015,
};

impl Drive {
    const fn new(dead_time_s: f64, dead_time_error_s: f64, lag_s: f64, slip: f64) -> Self {
        Self {
            dead_time_s,
            dead_time_error_s,
            lag_s,
            slip,
        }
    }

    /// The drive of one [`L9`] row.
    fn of_l9(row: [usize; 4]) -> Self {
        let [d, e, l, s] = row;
        Self::new(DEAD_TIMES_S[d], DEAD_TIME_ERRORS_S[e], LAGS_S[l], SLIPS[s])
    }

    /// One move of `distance_m` at `rope_length_m` on this drive, configured by the book.
    fn one_move(self, distance_m: f64, rope_length_m: f64) -> ProfileCase {
        ProfileCase {
            distance_m,
            rope_length_m,
            dead_time_s: self.dead_time_s,
            lag_s: self.lag_s,
            slip: self.slip,
            setup: Setup::ByTheBook {
                dead_time_error_s: self.dead_time_error_s,
            },
            moves: Moves::One,
        }
    }
}

/// The chained case: four moves 0.5 ↔ 8.5 m at rope 4 m on issue 21's crane configured
/// by the book, each started 1 s after the previous one arrived (the load still swinging).
pub fn chained_case() -> ProfileCase {
    ProfileCase {
        moves: Moves::Chain {
            count: 4,
            from_m: 0.5,
            gap_s: 1.0,
        },
        ..ISSUE_CRANE.one_move(8.0, 4.0)
    }
}

/// Issue 21's envelope: both profiles as a new user's crane is configured, the first
/// move after start (see the module doc for how the 47 cases were chosen).
pub fn by_the_book_envelope() -> Vec<ProfileCase> {
    let geometry = [
        (0.2, 4.0),
        (0.5, 4.0),
        (1.0, 4.0),
        (2.0, 4.0),
        (4.0, 4.0),
        (8.0, 4.0),
        (25.0, 4.0),
        (8.0, 1.0),
        (8.0, 2.0),
        (8.0, 8.0),
        (8.0, 12.0),
        (0.5, 1.0),
        (2.0, 1.0),
        (4.0, 1.0),
        (0.2, 12.0),
        (25.0, 12.0),
        (25.0, 6.0),
    ]
    .map(|(d, rope)| ISSUE_CRANE.one_move(d, rope));
    let drives = L9.map(Drive::of_l9);
    let slow = |err| Drive::new(0.10, err, 0.15, 0.015);
    let issue = |err| Drive {
        dead_time_error_s: err,
        ..ISSUE_CRANE
    };
    let corners = [
        slow(0.05).one_move(8.0, 4.0),
        slow(0.05).one_move(0.5, 4.0),
        slow(-0.05).one_move(8.0, 4.0),
        issue(-0.05).one_move(8.0, 4.0),
        issue(0.05).one_move(8.0, 4.0),
        issue(-0.05).one_move(0.5, 4.0),
        issue(0.05).one_move(0.5, 4.0),
        Drive::new(0.25, -0.05, 0.15, 0.03).one_move(2.0, 1.0),
        Drive::new(0.25, 0.05, 0.15, 0.0).one_move(0.5, 1.0),
        Drive::new(0.25, -0.05, 0.15, 0.03).one_move(25.0, 12.0),
        Drive::new(0.25, 0.05, 0.05, 0.015).one_move(25.0, 12.0),
    ];
    geometry
        .into_iter()
        .chain(drives.map(|d| d.one_move(8.0, 4.0)))
        .chain(drives.map(|d| d.one_move(4.0, 1.0)))
        .chain(corners)
        .chain([chained_case()])
        .collect()
}

/// Issue 10's envelope, commissioned: distances 0.2–25 m, ropes 1–12 m, dead time and
/// slip varied around issue 10's crane (0.15 s dead + 0.05 s lag, 1.5 % slip).
pub fn default_envelope() -> Vec<ProfileCase> {
    let c = |distance_m, rope_length_m, dead_time_s, slip| ProfileCase {
        distance_m,
        rope_length_m,
        dead_time_s,
        lag_s: 0.05,
        slip,
        setup: Setup::Commissioned,
        moves: Moves::One,
    };
    vec![
        c(0.2, 4.0, 0.15, 0.015),
        c(0.5, 4.0, 0.15, 0.015),
        c(1.0, 2.0, 0.15, 0.015),
        c(2.0, 1.0, 0.15, 0.015),
        c(4.0, 4.0, 0.15, 0.015),
        c(8.0, 4.0, 0.15, 0.015),
        c(8.0, 8.0, 0.15, 0.015),
        c(8.0, 12.0, 0.15, 0.015),
        c(25.0, 6.0, 0.15, 0.015),
        c(8.0, 4.0, 0.10, 0.03),
        c(8.0, 4.0, 0.25, 0.005),
        c(0.5, 4.0, 0.25, 0.03),
        c(0.2, 12.0, 0.10, 0.03),
        c(3.0, 1.0, 0.25, 0.015),
    ]
}

/// Issue 10's headline moves on its crane (0.15 s dead + 0.05 s lag, 1.5 % slip),
/// commissioned.
pub fn headline_cases() -> Vec<ProfileCase> {
    [(8.0, 4.0), (8.0, 8.0), (25.0, 6.0), (0.5, 4.0), (0.2, 4.0)]
        .map(|(distance_m, rope_length_m)| ProfileCase {
            setup: Setup::Commissioned,
            ..ISSUE_CRANE.one_move(distance_m, rope_length_m)
        })
        .to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_s(c: &ProfileCase) -> f64 {
        match c.setup {
            Setup::ByTheBook { dead_time_error_s } => dead_time_error_s,
            Setup::Commissioned => f64::NAN,
        }
    }

    #[test]
    fn l9_is_orthogonal() {
        for a in 0..4 {
            for b in a + 1..4 {
                let mut seen = [[0; 3]; 3];
                for row in L9 {
                    seen[row[a]][row[b]] += 1;
                }
                assert_eq!(seen, [[1; 3]; 3], "columns {a} and {b}");
            }
        }
    }

    #[test]
    fn by_the_book_envelope_covers_every_value_and_the_hard_corners() {
        let cases = by_the_book_envelope();
        assert!((30..=50).contains(&cases.len()), "{} cases", cases.len());
        assert!(cases
            .iter()
            .all(|c| matches!(c.setup, Setup::ByTheBook { .. })));
        let has = |values: &[f64], of: fn(&ProfileCase) -> f64| {
            for v in values {
                assert!(
                    cases.iter().any(|c| (of(c) - v).abs() < 1e-12),
                    "no case with {v}"
                );
            }
        };
        has(&DISTANCES_M, |c| c.distance_m);
        has(&ROPES_M, |c| c.rope_length_m);
        has(&DEAD_TIMES_S, |c| c.dead_time_s);
        has(&DEAD_TIME_ERRORS_S, error_s);
        has(&LAGS_S, |c| c.lag_s);
        has(&SLIPS, |c| c.slip);
        let any = |what: &str, f: &dyn Fn(&ProfileCase) -> bool| {
            assert!(cases.iter().any(f), "no case {what}");
        };
        any("short rope, long delay, configured short", &|c| {
            c.rope_length_m == 1.0 && c.dead_time_s == 0.25 && error_s(c) < 0.0
        });
        any("short rope, long delay, configured long", &|c| {
            c.rope_length_m == 1.0 && c.dead_time_s == 0.25 && error_s(c) > 0.0
        });
        any("long move on long rope", &|c| {
            c.distance_m == 25.0 && c.rope_length_m == 12.0
        });
        for err in [-0.05, 0.05] {
            any("slow drive with lag 0.15 configured wrong", &|c| {
                c.dead_time_s == 0.10 && c.lag_s == 0.15 && error_s(c) == err
            });
            any("issue 21's crane configured 0.05 s wrong", &|c| {
                c.dead_time_s == 0.15 && c.lag_s == 0.05 && error_s(c) == err
            });
        }
        let chains = cases
            .iter()
            .filter(|c| matches!(c.moves, Moves::Chain { .. }))
            .count();
        assert_eq!(chains, 1);
        for (i, a) in cases.iter().enumerate() {
            assert!(!cases[..i].contains(a), "case {i} appears twice: {a:?}");
        }
    }
}
