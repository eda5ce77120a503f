//! What a completed commissioning run measured, and the config snippet it writes.

use super::Failure;
use crate::planner::estimate::vertex::mean_spread;

/// One row of the measured braking table.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakeRow {
    pub v_b_mps: f64,
    /// Mean of the runs, m (raised to the previous row's when the mean fell: a
    /// table must not shrink as the speed rises, see [`Report::raised_rows`]).
    pub d_b_m: f64,
    /// Each run's distance, m (directions alternate).
    pub runs_m: Vec<f64>,
    pub spread_m: f64,
}

impl BrakeRow {
    /// The row of these runs; `None` without one.
    pub fn of(v_b_mps: f64, runs_m: &[f64]) -> Option<Self> {
        let (d_b_m, spread_m) = mean_spread(runs_m)?;
        Some(Self {
            v_b_mps,
            d_b_m,
            runs_m: runs_m.to_vec(),
            spread_m,
        })
    }
}

/// The measurements of one axis and what they mean for its config.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub axis: String,
    /// Mean of the delay runs, as the daemon sees the drive: `dead_time_s`, s.
    pub dead_time_s: f64,
    pub delay_runs_s: Vec<f64>,
    pub delay_spread_s: f64,
    pub braking_table: Vec<BrakeRow>,
    /// Rows whose mean was raised to the row below's (noise at nearly equal speeds).
    pub raised_rows: Vec<usize>,
    /// Rope length at the start: `braking_table_rope_length`, m.
    pub rope_length_m: f64,
    /// The ramp rate of every run, m/s².
    pub a0_mps2: f64,
    /// The config's `dead_time_s` when the run began, s.
    pub config_dead_time_s: f64,
    pub duration_s: f64,
}

impl Report {
    pub(super) fn new(
        axis: &str,
        delays_s: &[f64],
        mut rows: Vec<BrakeRow>,
        rope_length_m: f64,
        a0_mps2: f64,
        config_dead_time_s: f64,
        duration_s: f64,
    ) -> Result<Self, Failure> {
        let (dead_time_s, delay_spread_s) = mean_spread(delays_s).ok_or(Failure::FitFailed)?;
        if rows.len() < 2 {
            return Err(Failure::FitFailed);
        }
        rows.sort_by(|a, b| a.v_b_mps.total_cmp(&b.v_b_mps));
        let mut raised_rows = Vec::new();
        for i in 1..rows.len() {
            if rows[i].d_b_m < rows[i - 1].d_b_m {
                rows[i].d_b_m = rows[i - 1].d_b_m;
                raised_rows.push(i + 1);
            }
        }
        Ok(Self {
            axis: axis.to_owned(),
            dead_time_s,
            delay_runs_s: delays_s.to_vec(),
            delay_spread_s,
            braking_table: rows,
            raised_rows,
            rope_length_m,
            a0_mps2,
            config_dead_time_s,
            duration_s,
        })
    }

    /// `braking_table` as `(v_b, d_b)` pairs.
    pub fn table(&self) -> Vec<(f64, f64)> {
        self.braking_table
            .iter()
            .map(|r| (r.v_b_mps, r.d_b_m))
            .collect()
    }

    /// The `[axes.<axis>]` snippet: the measured keys, with comments (runs, spread).
    /// Paste it over the axis's keys of the same names; the rest stay as they are.
    pub fn to_toml(&self) -> String {
        let ms = |s: f64| s * 1000.0;
        let mm = |m: f64| m * 1000.0;
        let runs: Vec<String> = self
            .delay_runs_s
            .iter()
            .map(|d| format!("{:.1}", ms(*d)))
            .collect();
        let mut t = format!(
            "# Guided commissioning of axis {axis:?} (crane-planner, command 7): {n} delay runs\n\
             # [{runs}] ms, spread {spread:.1} ms; {b} brake runs at a0 = {a0:.4} m/s^2, rope {rope} m;\n\
             # {dur:.0} s. Was: dead_time_s = {was}.\n\
             [axes.{axis}]\n\
             dead_time_s = {dead:.4}\n\
             braking_table = [\n",
            axis = self.axis,
            n = self.delay_runs_s.len(),
            runs = runs.join(", "),
            spread = ms(self.delay_spread_s),
            b = self.braking_table.iter().map(|r| r.runs_m.len()).sum::<usize>(),
            a0 = self.a0_mps2,
            rope = self.rope_length_m,
            dur = self.duration_s,
            was = self.config_dead_time_s,
            dead = self.dead_time_s,
        );
        for (i, r) in self.braking_table.iter().enumerate() {
            let each: Vec<String> = r.runs_m.iter().map(|d| format!("{:.1}", mm(*d))).collect();
            let raised = if self.raised_rows.contains(&(i + 1)) {
                ", raised to the row above's"
            } else {
                ""
            };
            t.push_str(&format!(
                "  [{:.4}, {:.5}], # row {}: runs [{}] mm, spread {:.1} mm{raised}\n",
                r.v_b_mps,
                r.d_b_m,
                i + 1,
                each.join(", "),
                mm(r.spread_m),
            ));
        }
        t.push_str(&format!(
            "]\nbraking_table_rope_length = {:?}\n",
            self.rope_length_m
        ));
        t
    }
}
