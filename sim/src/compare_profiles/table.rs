//! The Markdown tables of a comparison: [`ProfileTable`] (issue 10's commissioned
//! envelope, as docs/RESULTS.md shows it) and [`EnvelopeTable`] (both profiles alike,
//! with the set-up of each case and a summary per profile against issue 21's goals).

use std::fmt;

use crane_core::planner::MotionProfile;

use super::{Moves, ProfileFigures, ProfileRow, Setup, GOAL_ERROR_M, GOAL_RESIDUAL_DEG};

/// A Markdown table of `rows`: issue 10's columns (`direct` in detail, `paper` beside it).
pub struct ProfileTable<'a>(pub &'a [ProfileRow]);

impl fmt::Display for ProfileTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| d (m) | rope (m) | dead+lag (s) | slip | bound (s) | paper time (s) | paper max abs(e) (mm) | paper residual (°) | direct time (s) | direct / bound | direct max abs(e) (mm) | direct residual (°) | direct max sway (°) | arrived p/d |"
        )?;
        writeln!(
            f,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )?;
        for r in self.0 {
            let c = &r.case;
            writeln!(
                f,
                "| {} | {} | {:.2}+{:.2} | {:.1} % | {:.2} | {:.2} | {:.1} | {:.3} | {:.2} (max {:.2}) | {:.3} | {:.1} | {:.3} | {:.2} | {}/{} {}/{} |",
                c.distance_m,
                c.rope_length_m,
                c.dead_time_s,
                c.lag_s,
                100.0 * c.slip,
                r.bound_s,
                r.paper.mean_time_s,
                1e3 * r.paper.max_abs_error_m,
                r.paper.max_residual_deg,
                r.direct.mean_time_s,
                r.direct.max_time_s,
                r.direct.mean_time_s / r.bound_s,
                1e3 * r.direct.max_abs_error_m,
                r.direct.max_residual_deg,
                r.direct.max_sway_deg,
                r.paper.arrived,
                r.paper.runs,
                r.direct.arrived,
                r.direct.runs,
            )?;
        }
        Ok(())
    }
}

/// The worst figures of one profile over a table, and the rows that miss issue 21's
/// goals. Row numbers are 1-based, as [`EnvelopeTable`] prints them; `None` for an
/// empty table.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeSummary {
    pub profile: MotionProfile,
    /// Largest final error, m, and its row.
    pub worst_error: Option<(f64, usize)>,
    /// Largest residual sway, degrees, and its row.
    pub worst_residual: Option<(f64, usize)>,
    /// Largest max time / bound, and its row.
    pub worst_time_per_bound: Option<(f64, usize)>,
    /// Rows worse than [`GOAL_ERROR_M`] or [`GOAL_RESIDUAL_DEG`], or with a run that
    /// did not arrive or gave no number.
    pub off_goal_rows: Vec<usize>,
    /// Rows in the table.
    pub rows: usize,
    pub arrived: usize,
    pub runs: usize,
}

/// Whether a profile's figures of one row meet issue 21's goals (NaN never does).
fn on_goal(p: &ProfileFigures) -> bool {
    p.arrived == p.runs
        && p.max_abs_error_m <= GOAL_ERROR_M
        && p.max_residual_deg <= GOAL_RESIDUAL_DEG
}

/// The [`EnvelopeSummary`] of `profile` over `rows`.
pub fn envelope_summary(rows: &[ProfileRow], profile: MotionProfile) -> EnvelopeSummary {
    let figures = || rows.iter().map(|r| r.figures(profile)).zip(1..);
    // The largest value and its row; a NaN is the largest (it must show).
    let worst = |value: &dyn Fn(&ProfileRow, &ProfileFigures) -> f64| {
        rows.iter()
            .zip(1..)
            .map(|(r, n)| (value(r, r.figures(profile)), n))
            .reduce(|a, b| {
                if b.0 > a.0 || (b.0.is_nan() && !a.0.is_nan()) {
                    b
                } else {
                    a
                }
            })
    };
    EnvelopeSummary {
        profile,
        worst_error: worst(&|_, p| p.max_abs_error_m),
        worst_residual: worst(&|_, p| p.max_residual_deg),
        worst_time_per_bound: worst(&|r, p| p.max_time_s / r.bound_s),
        off_goal_rows: figures()
            .filter(|(p, _)| !on_goal(p))
            .map(|(_, n)| n)
            .collect(),
        rows: rows.len(),
        arrived: figures().map(|(p, _)| p.arrived).sum(),
        runs: figures().map(|(p, _)| p.runs).sum(),
    }
}

impl fmt::Display for EnvelopeSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = |w: Option<(f64, usize)>, scale: f64, digits: usize, unit: &str| match w {
            Some((v, n)) => format!("{:.digits$}{unit} (#{n})", scale * v),
            None => "—".to_string(),
        };
        let rows: Vec<String> = self.off_goal_rows.iter().map(|n| format!("#{n}")).collect();
        write!(
            f,
            "{}: worst abs(e) {}, worst residual sway {}, worst max time / bound {}; {} of {} rows worse than {} mm or {}° or not arrived{}; {}/{} runs arrived",
            self.profile.name(),
            at(self.worst_error, 1e3, 1, " mm"),
            at(self.worst_residual, 1.0, 3, "°"),
            at(self.worst_time_per_bound, 1.0, 3, ""),
            self.off_goal_rows.len(),
            self.rows,
            1e3 * GOAL_ERROR_M,
            GOAL_RESIDUAL_DEG,
            if rows.is_empty() {
                String::new()
            } else {
                format!(" ({})", rows.join(", "))
            },
            self.arrived,
            self.runs,
        )
    }
}

/// A Markdown table of `rows` with both profiles in the same columns, each case's
/// set-up (configured delay, chain) and, after it, one [`EnvelopeSummary`] line per
/// profile.
pub struct EnvelopeTable<'a>(pub &'a [ProfileRow]);

/// How the planner of a case was set up, for a table cell.
fn setup_cell(r: &ProfileRow) -> String {
    match (r.case.setup, r.case.configured_dead_time_s()) {
        (Setup::ByTheBook { dead_time_error_s }, Some(configured_s)) => {
            format!("{configured_s:.2} ({:+.2})", dead_time_error_s)
        }
        _ => "commissioned".to_string(),
    }
}

/// What a case measured, for a table cell.
fn moves_cell(r: &ProfileRow) -> String {
    match r.case.moves {
        Moves::One => "1".to_string(),
        Moves::Chain { count, gap_s, .. } => format!("{count}, {gap_s} s apart: worst"),
    }
}

/// A profile's cells: mean / max time, max / bound, error, residual sway, arrived.
fn profile_cells(r: &ProfileRow, p: &ProfileFigures) -> String {
    format!(
        "{:.2} / {:.2} | {:.3} | {:.1} | {:.3} | {}/{}",
        p.mean_time_s,
        p.max_time_s,
        p.max_time_s / r.bound_s,
        1e3 * p.max_abs_error_m,
        p.max_residual_deg,
        p.arrived,
        p.runs
    )
}

impl fmt::Display for EnvelopeTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let per_profile = |name: &str| {
            format!(
                "{name} mean / max time (s) | {name} max / bound | {name} max abs(e) (mm) | {name} max residual (°) | {name} arrived"
            )
        };
        writeln!(
            f,
            "| # | d (m) | rope (m) | plant dead+lag (s) | slip | configured dead_time_s (s) | moves | bound (s) | {} | {} |",
            per_profile("paper"),
            per_profile("direct"),
        )?;
        writeln!(f, "|{}", "---|".repeat(18))?;
        for (r, n) in self.0.iter().zip(1..) {
            let c = &r.case;
            writeln!(
                f,
                "| {n} | {} | {} | {:.2}+{:.2} | {:.1} % | {} | {} | {:.2} | {} | {} |",
                c.distance_m,
                c.rope_length_m,
                c.dead_time_s,
                c.lag_s,
                100.0 * c.slip,
                setup_cell(r),
                moves_cell(r),
                r.bound_s,
                profile_cells(r, &r.paper),
                profile_cells(r, &r.direct),
            )?;
        }
        writeln!(f)?;
        for profile in [MotionProfile::Paper, MotionProfile::Direct] {
            writeln!(f, "{}", envelope_summary(self.0, profile))?;
            writeln!(f)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare_profiles::{by_the_book_envelope, chained_case};

    fn row(error_m: f64, residual_deg: f64, arrived: usize) -> ProfileRow {
        let fig = ProfileFigures {
            mean_time_s: 10.0,
            max_time_s: 11.0,
            max_abs_error_m: error_m,
            max_residual_deg: residual_deg,
            max_sway_deg: 2.0,
            arrived,
            runs: 3,
        };
        ProfileRow {
            case: by_the_book_envelope()[0],
            bound_s: 10.0,
            paper: fig,
            direct: fig,
        }
    }

    #[test]
    fn summary_names_the_worst_rows_and_those_off_goal() {
        let rows = [
            row(0.001, 0.1, 3),
            row(0.009, 0.1, 3),
            row(0.002, 0.4, 3),
            row(0.001, 0.1, 2),
        ];
        let s = envelope_summary(&rows, MotionProfile::Direct);
        assert_eq!(s.worst_error, Some((0.009, 2)));
        assert_eq!(s.worst_residual, Some((0.4, 3)));
        assert_eq!(s.worst_time_per_bound, Some((1.1, 1)));
        assert_eq!(s.off_goal_rows, vec![2, 3, 4]);
        assert_eq!((s.arrived, s.runs), (11, 12));
        let text = s.to_string();
        assert!(
            text.starts_with("direct: worst abs(e) 9.0 mm (#2)"),
            "{text}"
        );
        assert!(text.contains("3 of 4 rows worse than 5 mm or 0.3° or not arrived (#2, #3, #4)"));
        let nan = envelope_summary(
            &[row(0.001, 0.1, 3), row(f64::NAN, 0.1, 3)],
            MotionProfile::Paper,
        );
        assert!(nan.worst_error.is_some_and(|(e, n)| e.is_nan() && n == 2));
        assert_eq!(nan.off_goal_rows, vec![2]);
        assert_eq!(
            envelope_summary(&[], MotionProfile::Paper).worst_error,
            None
        );
    }

    #[test]
    fn envelope_table_has_a_line_per_row_and_a_summary_per_profile() {
        let mut chained = row(0.001, 0.1, 3);
        chained.case = chained_case();
        let rows = [row(0.001, 0.1, 3), chained];
        let text = EnvelopeTable(&rows).to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0].matches('|').count(), 19, "{}", lines[0]);
        assert_eq!(lines[1].matches('|').count(), 19);
        assert!(
            lines[2].starts_with("| 1 | 0.2 | 4 | 0.15+0.05 | 1.5 % | 0.15 (+0.00) | 1 |"),
            "{}",
            lines[2]
        );
        assert_eq!(lines[2].matches('|').count(), 19);
        assert!(lines[3].contains("| 4, 1 s apart: worst |"), "{}", lines[3]);
        assert!(text.contains("\npaper: worst abs(e) 1.0 mm"));
        assert!(text.contains("\ndirect: worst abs(e) 1.0 mm"));
    }
}
