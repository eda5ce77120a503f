//! `crane-sim compare --plot DIR`: the paper's profile and `direct` on one figure —
//! speed (reference and true), sway and position against time — from in-process runs
//! of the same move on the same simulated crane.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crane_sim::runner::TraceRow;

use crate::plot::{legend, line, time_chart, write_figure, Backend, Figure, PlotError};

const SIZE: (u32, u32) = (1000, 900);
const PAPER: RGBColor = RGBColor(31, 119, 180);
const DIRECT: RGBColor = RGBColor(214, 39, 40);

type Series<'a> = (&'a str, RGBColor, &'a [TraceRow]);

fn panel<DB: Backend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[Series],
    y_desc: &str,
    y: &dyn Fn(&TraceRow) -> f64,
    reference: Option<&dyn Fn(&TraceRow) -> f64>,
    path: &Path,
) -> Result<(), PlotError> {
    let t_max = runs
        .iter()
        .flat_map(|r| r.2.iter().map(|x| x.t_s))
        .fold(1.0, f64::max);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in runs.iter().flat_map(|r| r.2.iter()) {
        let v = y(x);
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(PlotError::Empty);
    }
    let pad = 0.1 * (hi - lo).max(1e-3);
    let mut chart = time_chart(area, t_max, (lo - pad)..(hi + pad), y_desc, path)?;
    for &(name, c, rows) in runs {
        if let Some(r) = reference {
            let points = rows.iter().map(|x| (x.t_s, r(x)));
            let style = c.mix(0.4).stroke_width(2);
            line(&mut chart, points, style, format!("{name} reference"), path)?;
        }
        let points = rows.iter().map(|x| (x.t_s, y(x)));
        line(
            &mut chart,
            points,
            c.stroke_width(1),
            name.to_string(),
            path,
        )?;
    }
    legend(&mut chart, Some(SeriesLabelPosition::UpperRight), path)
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
        let runs: [Series; 2] = [
            ("paper", PAPER, self.paper),
            ("direct", DIRECT, self.direct),
        ];
        panel(
            &parts[0],
            &runs,
            "speed (m/s)",
            &|x| x.speed_mps,
            Some(&|x| x.speed_ref_mps),
            path,
        )?;
        panel(&parts[1], &runs, "sway (deg)", &|x| x.sway_deg, None, path)?;
        panel(
            &parts[2],
            &runs,
            "travel (m)",
            &|x| x.position_m,
            None,
            path,
        )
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
