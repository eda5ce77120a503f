//! Motion profiles side by side: the paper's five stages vs `direct`, against the
//! zero-sway time bound, on seeded simulated plants (in-process, simulated time).
//!
//! Two ways to set a case's planner up ([`Setup`]), because they answer different
//! questions:
//! - [`Setup::Commissioned`] (issue 10's envelope, [`default_envelope`]): the planner is
//!   commissioned on its nominal plant exactly as the daemon sees it (measured delay and
//!   braking table), and every measured move follows a 6 m warm-up move of the same
//!   planner (a crane that has been working: the speed ratio of the last move is
//!   known), the measured one starting with the load at rest. It shows what each
//!   profile can do when the config is right.
//! - [`Setup::ByTheBook`] (issue 21's envelope, [`by_the_book_envelope`]): the crane as
//!   a new user configures it. `dead_time_s` is the plant's dead time plus an error
//!   (−0.05, 0, +0.05 s; never below [`MIN_CONFIGURED_DEAD_TIME_S`]) — the drive's
//!   nominal dead time, which leaves out the motor lag and the PLC cycle — and the
//!   braking table is the one measured on the plant with that `dead_time_s` kept, as
//!   crane-sim's `--commission-keep-dead-time` writes it (the measured table through the
//!   PLC link, the configured delay). The measured move is the **first** after start,
//!   learning on as in the daemon's default, so the planner has only its config and
//!   what it sees during that move. This is what a new user gets, and what "fast by
//!   default" has to hold.
//!
//! The by-the-book envelope is a covering set of 47 cases, not the full factorial of its
//! dimensions (2835 moves): every value of every dimension appears, the four drive
//! dimensions go through an orthogonal array (every pair of their values together once)
//! on a long move and on the shortest rope, and the hardest corners are added by name;
//! [`cases`] says which and why.
//!
//! A case is one move or a chain ([`Moves::Chain`]): consecutive moves back and forth
//! on the same plant and planner, each started a gap after the previous one arrived,
//! the load still swinging from it; a chain reports its worst move.
//!
//! Per seed the laser noise, the chatter phase and the brake slides vary. The planner
//! sees the crane through a PLC link as over Modbus ([`PLC_CYCLE_S`]: the laser sampled
//! at the PLC's scans, at a phase that varies with the seed, the reference taken at the
//! next scan), and the table (and, commissioned, the delay) is the one the daemon sees
//! through it ([`crate::plant::commissioning::through_plc_link`]).
//!
//! Layout: [`cases`] the case sets and how the by-the-book one was chosen, `run` the
//! planner set-up and the moves of one case, [`table`] the Markdown tables and the
//! per-profile summary.

use crane_core::planner::{sway_period_s, MotionProfile};

use crate::compare::CompareError;
use crate::plant::PlantParams;
use crate::runner::RunOptions;

pub mod cases;
mod run;
pub mod table;

pub use cases::{by_the_book_envelope, chained_case, default_envelope, headline_cases};
pub use run::{profile_traces, run_chain};
pub use table::{envelope_summary, EnvelopeSummary, EnvelopeTable, ProfileTable};

/// The PLC's exchange cycle between the simulated crane and the planner, s.
pub const PLC_CYCLE_S: f64 = 0.01;

/// The smallest `dead_time_s` a by-the-book case configures, s: no drive here is
/// faster, and a config error must not make the delay vanish.
pub const MIN_CONFIGURED_DEAD_TIME_S: f64 = 0.05;

/// Issue 21's accuracy goal for every point of the envelope: final error, m.
pub const GOAL_ERROR_M: f64 = 0.005;
/// Issue 21's accuracy goal for every point of the envelope: residual sway, degrees.
pub const GOAL_RESIDUAL_DEG: f64 = 0.3;

/// How a case's planner is configured, and what it ran before the measured move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setup {
    /// Commissioned on the nominal plant as the daemon sees it (measured delay and
    /// braking table through the PLC link); the measured move follows a 6 m warm-up.
    Commissioned,
    /// `dead_time_s` = the plant's dead time + `dead_time_error_s` (at least
    /// [`MIN_CONFIGURED_DEAD_TIME_S`]), the braking table measured on the plant keeping
    /// that delay; the measured move is the first after start.
    ByTheBook { dead_time_error_s: f64 },
}

/// What a case measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Moves {
    /// One move of the case's distance, the load at rest at its start.
    One,
    /// `count` moves back and forth between `from_m` and `from_m + distance_m` on the
    /// same plant and planner, each started `gap_s` after the previous one arrived.
    Chain { count: u32, from_m: f64, gap_s: f64 },
}

/// One point of the envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileCase {
    pub distance_m: f64,
    pub rope_length_m: f64,
    /// Drive dead time of the plant, s.
    pub dead_time_s: f64,
    /// First-order lag of the plant, s.
    pub lag_s: f64,
    /// Load slip fraction of the plant.
    pub slip: f64,
    pub setup: Setup,
    pub moves: Moves,
}

impl ProfileCase {
    /// The `dead_time_s` a by-the-book case configures, s (`None`: commissioned, the
    /// measured one).
    pub fn configured_dead_time_s(&self) -> Option<f64> {
        match self.setup {
            Setup::Commissioned => None,
            Setup::ByTheBook { dead_time_error_s } => {
                Some((self.dead_time_s + dead_time_error_s).max(MIN_CONFIGURED_DEAD_TIME_S))
            }
        }
    }
}

/// Figures of one profile over the seeds of one case (of a chain: its worst move per
/// seed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProfileFigures {
    pub mean_time_s: f64,
    pub max_time_s: f64,
    pub max_abs_error_m: f64,
    pub max_residual_deg: f64,
    pub max_sway_deg: f64,
    /// Runs in which every measured move arrived.
    pub arrived: usize,
    pub runs: usize,
}

/// One row: a case, its bound and both profiles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileRow {
    pub case: ProfileCase,
    /// Issue 10's bound: `d/v_max + T + delay` when a one-period ramp reaches v_max
    /// (`d ≥ v_max·T`), else the ZV-shaped `2·sqrt(d/a0) + T/2 + delay`, a0 = v_max/T.
    pub bound_s: f64,
    pub paper: ProfileFigures,
    pub direct: ProfileFigures,
}

impl ProfileRow {
    /// The figures of `profile`.
    pub fn figures(&self, profile: MotionProfile) -> &ProfileFigures {
        match profile {
            MotionProfile::Paper => &self.paper,
            MotionProfile::Direct => &self.direct,
        }
    }
}

/// The bound of [`ProfileRow::bound_s`] (delay = dead time + lag).
pub fn time_bound_s(distance_m: f64, rope_length_m: f64, v_max_mps: f64, delay_s: f64) -> f64 {
    let t = sway_period_s(rope_length_m);
    if distance_m >= v_max_mps * t {
        distance_m / v_max_mps + t + delay_s
    } else {
        2.0 * (distance_m * t / v_max_mps).sqrt() + 0.5 * t + delay_s
    }
}

/// The plant of `case` (issue 10's drive: brake slide ≤ 1.5 mm, chatter below 0.08 m/s).
pub fn case_plant(template: &PlantParams, case: &ProfileCase) -> PlantParams {
    PlantParams {
        rope_length_m: case.rope_length_m,
        dead_time_s: case.dead_time_s,
        lag_time_constant_s: case.lag_s,
        load_slip_fraction: case.slip,
        brake_slide_max_m: 0.0015,
        ..template.clone()
    }
}

/// Run every case with `seeds` plants each, both profiles. `template` is the nominal
/// plant (its rope, dead time, lag and slip are replaced by the case's).
pub fn compare_profiles(
    cases: &[ProfileCase],
    seeds: u64,
    template: &PlantParams,
    v_max_mps: f64,
    v_min_mps: f64,
) -> Result<Vec<ProfileRow>, CompareError> {
    if seeds == 0 || seeds > 1000 {
        return Err(CompareError::Bad("seeds"));
    }
    let opts = RunOptions {
        cycle_jitter_s: 0.001,
        timeout_s: 200.0,
        ..RunOptions::default()
    };
    cases
        .iter()
        .map(|case| {
            check_case(case)?;
            let (nominal, per_profile) =
                run::configured_per_profile(case, template, v_max_mps, v_min_mps)?;
            let mut figures = [ProfileFigures::default(); 2];
            for (fig, params) in figures.iter_mut().zip(&per_profile) {
                for seed in 0..seeds {
                    let w = run::worst_move(&run::case_runs(params, &nominal, case, seed, &opts)?);
                    fig.runs += 1;
                    fig.arrived += usize::from(w.arrived);
                    fig.mean_time_s += w.move_time_s / seeds as f64;
                    fig.max_time_s = worst(fig.max_time_s, w.move_time_s);
                    fig.max_abs_error_m = worst(fig.max_abs_error_m, w.error_m.abs());
                    fig.max_residual_deg = worst(fig.max_residual_deg, w.residual_sway_deg);
                    fig.max_sway_deg = worst(fig.max_sway_deg, w.max_sway_deg);
                }
            }
            Ok(ProfileRow {
                case: *case,
                bound_s: time_bound_s(
                    case.distance_m,
                    case.rope_length_m,
                    v_max_mps,
                    case.dead_time_s + case.lag_s,
                ),
                paper: figures[0],
                direct: figures[1],
            })
        })
        .collect()
}

/// The larger of two figures, NaN if either is: a run that produced no number must
/// show in the table, not vanish behind `f64::max`.
fn worst(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn check_case(case: &ProfileCase) -> Result<(), CompareError> {
    let pos = |x: f64| x.is_finite() && x > 0.0;
    if !(pos(case.distance_m) && pos(case.rope_length_m)) {
        return Err(CompareError::Bad("case"));
    }
    match case.moves {
        Moves::One => Ok(()),
        Moves::Chain {
            count,
            from_m,
            gap_s,
        } => {
            if (1..=100).contains(&count) && from_m.is_finite() && gap_s.is_finite() && gap_s >= 0.0
            {
                Ok(())
            } else {
                Err(CompareError::Bad("case.moves"))
            }
        }
    }
}

/// Length of the warm-up move before each measured move of a commissioned case, m.
pub const WARM_UP_M: f64 = 6.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_matches_issue_10() {
        let b = |d, l| time_bound_s(d, l, 1.0, 0.2);
        assert!((b(8.0, 4.0) - 12.21).abs() < 0.01, "{}", b(8.0, 4.0));
        assert!((b(0.5, 4.0) - 5.04).abs() < 0.01, "{}", b(0.5, 4.0));
        assert!((b(0.2, 4.0) - 3.99).abs() < 0.01, "{}", b(0.2, 4.0));
    }

    #[test]
    fn configured_dead_time_is_the_plants_plus_the_error_clamped() {
        let case = |dead_time_s, dead_time_error_s| ProfileCase {
            distance_m: 1.0,
            rope_length_m: 4.0,
            dead_time_s,
            lag_s: 0.05,
            slip: 0.0,
            setup: Setup::ByTheBook { dead_time_error_s },
            moves: Moves::One,
        };
        let got = |c: ProfileCase| c.configured_dead_time_s().expect("by the book");
        assert!((got(case(0.15, 0.05)) - 0.20).abs() < 1e-12);
        assert!((got(case(0.10, -0.05)) - 0.05).abs() < 1e-12);
        assert_eq!(got(case(0.06, -0.05)), MIN_CONFIGURED_DEAD_TIME_S);
        let commissioned = ProfileCase {
            setup: Setup::Commissioned,
            ..case(0.15, 0.0)
        };
        assert_eq!(commissioned.configured_dead_time_s(), None);
    }

    #[test]
    fn worst_keeps_nan_and_bad_cases_are_refused() {
        assert!(worst(1.0, f64::NAN).is_nan());
        assert!(worst(f64::NAN, 1.0).is_nan());
        assert_eq!(worst(1.0, 2.0), 2.0);
        let bad = ProfileCase {
            moves: Moves::Chain {
                count: 0,
                from_m: 0.5,
                gap_s: 1.0,
            },
            ..headline_cases()[0]
        };
        assert_eq!(
            compare_profiles(&[bad], 1, &PlantParams::default(), 1.0, 0.1),
            Err(CompareError::Bad("case.moves"))
        );
    }
}
