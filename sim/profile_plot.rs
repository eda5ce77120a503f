//! `crane-sim compare --plot DIR`: the paper's profile and `direct` on one figure —
//! speed (reference and true), sway and position against time — from in-process runs
//! of the same move on the same simulated crane. One colour per line, the legends
//! beside the panels.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crane_sim::runner::TraceRow;

use crate::plot::panel::{draw_panel, Panel, Series};
use crate::plot::{write_figure, Backend, Figure, PlotError, PALETTE};

const SIZE: (u32, u32) = (1200, 900);

/// One run: its name and rows.
type Run<'a> = (&'a str, &'a [TraceRow]);

/// A panel with one line per run (and its reference, dashed, when given): one
/// colour per run in every panel, the legend beside the chart.
fn panel(
    runs: &[Run],
    y_desc: &'static str,
    y: &dyn Fn(&TraceRow) -> f64,
    reference: Option<&dyn Fn(&TraceRow) -> f64>,
) -> Panel {
    let mut series = Vec::new();
    for (k, &(name, rows)) in runs.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let points = |f: &dyn Fn(&TraceRow) -> f64| rows.iter().map(|x| (x.t_s, f(x))).collect();
        if let Some(r) = reference {
            series.push(Series::new(
                format!("{name} reference"),
                c,
                2,
                true,
                points(r),
            ));
        }
        series.push(Series::new(name.to_string(), c, 1, false, points(y)));
    }
    Panel {
        y_desc,
        series,
        min_half_span: 0.0,
        mark_legend: false,
    }
}

/// The two profiles' speed, sway and travel, one panel each.
struct Profiles<'a> {
    paper: &'a [TraceRow],
    direct: &'a [TraceRow],
}

impl Figure for Profiles<'_> {
    fn draw<DB: Backend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
    ) -> Result<(), PlotError> {
        let parts = root.split_evenly((3, 1));
        let runs: [Run; 2] = [("paper", self.paper), ("direct", self.direct)];
        let t_max = runs
            .iter()
            .flat_map(|r| r.1.iter().map(|x| x.t_s))
            .fold(1.0, f64::max);
        let panels = [
            panel(
                &runs,
                "speed (m/s)",
                &|x| x.speed_mps,
                Some(&|x| x.speed_ref_mps),
            ),
            panel(&runs, "sway (deg)", &|x| x.sway_deg, None),
            panel(&runs, "travel (m)", &|x| x.position_m, None),
        ];
        for (area, p) in parts.iter().zip(&panels) {
            draw_panel(area, p, t_max, &[], path)?;
        }
        Ok(())
    }
}

/// Write `profiles.svg` and `profiles.png` into `dir`; returns their paths.
pub fn write_profile_plot(
    paper: &[TraceRow],
    direct: &[TraceRow],
    dir: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    if paper.is_empty() || direct.is_empty() {
        return Err(PlotError::Empty);
    }
    // Travel from each run's own start, so both lines begin at 0.
    let travel = |rows: &[TraceRow]| -> Vec<TraceRow> {
        let x0 = rows.first().map_or(0.0, |r| r.position_m);
        rows.iter()
            .map(|r| TraceRow {
                position_m: r.position_m - x0,
                ..*r
            })
            .collect()
    };
    let (paper, direct) = (travel(paper), travel(direct));
    let fig = Profiles {
        paper: &paper,
        direct: &direct,
    };
    write_figure(&fig, dir, "profiles", SIZE, title)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_sim::compare_profiles::{headline_cases, profile_traces};
    use crane_sim::plant::PlantParams;

    #[test]
    fn writes_both_profiles() {
        let case = headline_cases()[4];
        let [paper, direct] = profile_traces(&case, &PlantParams::default(), 1.0, 0.1).unwrap();
        let dir = std::env::temp_dir().join(format!("crane-sim-profiles-{}", std::process::id()));
        let files = write_profile_plot(&paper, &direct, &dir, "0.2 m").unwrap();
        let svg = std::fs::read_to_string(&files[0]).unwrap();
        assert!(svg.contains("direct") && svg.contains("paper") && svg.contains("travel (m)"));
        assert!(std::fs::metadata(&files[1]).unwrap().len() > 1000);
        std::fs::remove_dir_all(&dir).ok();
        assert!(matches!(
            write_profile_plot(&[], &direct, &dir, "x"),
            Err(PlotError::Empty)
        ));
    }
}
