//! The load's path in the plane of two axes (bridge against trolley) with the
//! protected zones drawn: each zone filled, its edge grown by the clearance
//! dashed; the load is the true position plus `l·sin θ` per axis, as the
//! zone check takes it.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{err, write_figure, Backend, Figure, PlotError, FAULT, FONT, PALETTE};
use crate::trace::Trace;
use crane_core::zones::Zone;

struct LoadPath<'a> {
    trace: &'a Trace,
    zones: &'a [Zone],
}

impl LoadPath<'_> {
    /// The load's (axis 0, axis 1) positions, one per PLC cycle.
    fn points(&self) -> Vec<(f64, f64)> {
        let load = |r: &crate::trace::TraceRow| r.position_m + r.rope_length_m * r.sway_rad.sin();
        let a: Vec<f64> = self.trace.axis_rows(0).map(load).collect();
        let b: Vec<f64> = self.trace.axis_rows(1).map(load).collect();
        a.into_iter().zip(b).collect()
    }
}

/// `(lo, hi)` of a zone on axis `i`, or the whole plot's `span` when it spans the axis.
fn range(z: &Zone, i: usize, grow_m: f64, span: (f64, f64)) -> (f64, f64) {
    z.ranges_m
        .get(i)
        .copied()
        .flatten()
        .map_or(span, |(lo, hi)| (lo - grow_m, hi + grow_m))
}

impl Figure for LoadPath<'_> {
    fn draw<DB: Backend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        path: &Path,
    ) -> Result<(), PlotError> {
        let pts = self.points();
        let mut xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let mut ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        for z in self.zones {
            for (i, v) in [(0, &mut xs), (1, &mut ys)] {
                if let Some((lo, hi)) = z.ranges_m.get(i).copied().flatten() {
                    v.extend([lo - z.clearance_m, hi + z.clearance_m]);
                }
            }
        }
        let bounds = |v: &[f64]| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let pad = ((hi - lo) * 0.05).max(0.5);
            (lo - pad, hi + pad)
        };
        let (x, y) = (bounds(&xs), bounds(&ys));
        let name = |i: usize| self.trace.axes.get(i).cloned().unwrap_or_default();
        let mut chart = ChartBuilder::on(area)
            .margin(20)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(err(path))?;
        chart
            .configure_mesh()
            .x_desc(format!("{} load (m)", name(0)))
            .y_desc(format!("{} load (m)", name(1)))
            .label_style((FONT, 14))
            .draw()
            .map_err(err(path))?;
        for z in self.zones {
            let (x0, x1) = range(z, 0, 0.0, x);
            let (y0, y1) = range(z, 1, 0.0, y);
            chart
                .draw_series([Rectangle::new(
                    [(x0, y0), (x1, y1)],
                    FAULT.mix(0.25).filled(),
                )])
                .map_err(err(path))?
                .label(format!("zone {}", z.label()))
                .legend(|(a, b)| {
                    Rectangle::new([(a, b - 5), (a + 16, b + 5)], FAULT.mix(0.25).filled())
                });
            let (gx0, gx1) = range(z, 0, z.clearance_m, x);
            let (gy0, gy1) = range(z, 1, z.clearance_m, y);
            let edge = [(gx0, gy0), (gx1, gy0), (gx1, gy1), (gx0, gy1), (gx0, gy0)];
            chart
                .draw_series(DashedLineSeries::new(edge, 6, 4, FAULT.stroke_width(1)))
                .map_err(err(path))?;
        }
        chart
            .draw_series(LineSeries::new(pts, PALETTE[0].stroke_width(2)))
            .map_err(err(path))?
            .label("load path")
            .legend(|(a, b)| PathElement::new([(a, b), (a + 16, b)], PALETTE[0].stroke_width(2)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(err(path))
    }
}

/// Write `path.svg` and `path.png` (the load's path over the zones) into `dir`
/// when the trace has two axes and there are zones; their paths.
pub fn write_path_plot(
    trace: &Trace,
    zones: &[Zone],
    dir: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    if zones.is_empty() || trace.axes.len() < 2 {
        return Ok(Vec::new());
    }
    if trace.rows.is_empty() {
        return Err(PlotError::Empty);
    }
    write_figure(&LoadPath { trace, zones }, dir, "path", (1000, 800), title)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceRow;

    #[test]
    fn draws_the_load_path_over_the_zones() {
        let row = |t: f64, axis: usize, x: f64| TraceRow {
            t_s: t,
            axis,
            speed_ref_mps: 0.0,
            drive_ref_mps: 0.0,
            speed_mps: 0.0,
            position_m: x,
            laser_m: x,
            sway_rad: 0.0,
            stage: 1,
            request_mps: 0.0,
            rope_length_m: 4.0,
            fault: 0,
            target_m: f64::NAN,
            sway_estimate_deg: 0.0,
            sway_sensor_deg: f64::NAN,
        };
        let rows = (0..100)
            .flat_map(|i| {
                let t = f64::from(i) * 0.1;
                [
                    row(t, 0, 5.0 + 0.14 * f64::from(i)),
                    row(t, 1, 1.0 + 0.07 * f64::from(i)),
                ]
            })
            .collect();
        let trace = Trace {
            axes: vec!["bridge".into(), "trolley".into()],
            rows,
        };
        let zone = Zone {
            id: None,
            name: "press".into(),
            ranges_m: vec![Some((10.0, 14.0)), Some((3.0, 6.0))],
            clearance_m: 0.2,
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let files = write_path_plot(&trace, &[zone], dir.path(), "t").expect("plot");
        assert_eq!(files.len(), 2);
        let svg = std::fs::read_to_string(&files[0]).expect("svg");
        assert!(
            svg.contains("zone &quot;press&quot;") || svg.contains("zone \"press\""),
            "legend"
        );
        assert!(svg.contains("load path"));
        assert!(write_path_plot(&trace, &[], dir.path(), "t")
            .unwrap()
            .is_empty());
    }
}
