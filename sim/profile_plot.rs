//! `crane-sim compare --plot DIR`: the paper's profile and `direct` on one figure —
//! speed (reference and true), sway and position against time — from in-process runs
//! of the same move on the same simulated crane.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crane_planner::runner::TraceRow;

use crate::plot::{err, register_font, PlotError, FONT};

const SIZE: (u32, u32) = (1000, 900);
const PAPER: RGBColor = RGBColor(31, 119, 180);
const DIRECT: RGBColor = RGBColor(214, 39, 40);

type Series<'a> = (&'a str, RGBColor, &'a [TraceRow]);

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[Series],
    y_desc: &str,
    y: &dyn Fn(&TraceRow) -> f64,
    reference: Option<&dyn Fn(&TraceRow) -> f64>,
    path: &Path,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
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
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
        .map_err(err(path))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .label_style((FONT, 14))
        .draw()
        .map_err(err(path))?;
    for &(name, c, rows) in runs {
        if let Some(r) = reference {
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|x| (x.t_s, r(x))),
                    c.mix(0.4).stroke_width(2),
                ))
                .map_err(err(path))?
                .label(format!("{name} reference"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.mix(0.4).stroke_width(2))
                });
        }
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|x| (x.t_s, y(x))),
                c.stroke_width(1),
            ))
            .map_err(err(path))?
            .label(name.to_string())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FONT, 13))
        .draw()
        .map_err(err(path))?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    paper: &[TraceRow],
    direct: &[TraceRow],
    title: &str,
    path: &Path,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err(path))?;
    let root = root.titled(title, (FONT, 22)).map_err(err(path))?;
    let parts = root.split_evenly((3, 1));
    let runs: [Series; 2] = [("paper", PAPER, paper), ("direct", DIRECT, direct)];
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
    )?;
    root.present().map_err(err(path))?;
    Ok(())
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
    register_font();
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Dir(dir.display().to_string(), e))?;
    let svg = dir.join("profiles.svg");
    let png = dir.join("profiles.png");
    draw(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        &paper,
        &direct,
        title,
        &svg,
    )?;
    draw(
        BitMapBackend::new(&png, SIZE).into_drawing_area(),
        &paper,
        &direct,
        title,
        &png,
    )?;
    Ok(vec![svg, png])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crane_planner::compare_profiles::{headline_cases, profile_traces};
    use crane_planner::plant::PlantParams;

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
