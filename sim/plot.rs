//! Plots like the paper's figs. 8–9, as SVG and PNG: speed (reference and
//! true), sway and position (with the target) against time, one distinct colour
//! per line, each panel's legend beside it (never over a trace), a stage strip
//! on top and the stage changes (grey dashes) and faults (red) marked across
//! every panel ([`marks`]).
//!
//! Pure-Rust backends only: text is rendered by plotters' `ab_glyph` feature
//! with DejaVu Sans embedded from the `dejavu` crate, so nothing links
//! fontconfig or freetype.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::trace::{Trace, TraceRow};

mod marks;
pub(crate) mod panel;
mod path;
use marks::{marks, segments};
use panel::{draw_panel, draw_strip, Panel, Series};
pub use path::write_path_plot;

pub(crate) const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (1200, 1000);
/// Series colours, one per line of a panel: distinct hues (Tableau 10 without
/// its red, which marks faults).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// Fault marks.
pub(crate) const FAULT: RGBColor = RGBColor(214, 39, 40);
/// The legend column right of every panel, px.
pub(crate) const LEGEND_W: u32 = 230;

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TTF; if it were not, text would be missing
        // and drawing would report an error, which the caller shows.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("creating {0}: {1}")]
    Dir(String, std::io::Error),
    #[error("drawing {0}: {1}")]
    Draw(String, String),
    #[error("nothing to plot: the trace is empty")]
    Empty,
}

pub(crate) fn err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw(path.display().to_string(), format!("{e:?}"))
}

/// A chart of f64 against f64.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A plotters backend whose errors can be reported.
pub(crate) trait Backend: DrawingBackend<ErrorType: 'static> {}

impl<B: DrawingBackend<ErrorType: 'static>> Backend for B {}

/// A figure drawn the same on any backend, below its title.
pub(crate) trait Figure {
    fn draw<DB: Backend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        path: &Path,
    ) -> Result<(), PlotError>;
}

/// Write `fig` under `title` as `<stem>.svg` and `<stem>.png` into `dir`; returns
/// their paths.
pub(crate) fn write_figure(
    fig: &impl Figure,
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Dir(dir.display().to_string(), e))?;
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    draw_titled(
        fig,
        SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        &svg,
    )?;
    draw_titled(
        fig,
        BitMapBackend::new(&png, size).into_drawing_area(),
        title,
        &png,
    )?;
    Ok(vec![svg, png])
}

fn draw_titled<DB: Backend>(
    fig: &impl Figure,
    root: DrawingArea<DB, Shift>,
    title: &str,
    path: &Path,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err(path))?;
    let area = root.titled(title, (FONT, 22)).map_err(err(path))?;
    fig.draw(&area, path)?;
    root.present().map_err(err(path))
}

/// A chart on `area` with its mesh: time on x, `y_desc` on y.
pub(crate) fn time_chart<'a, DB: Backend>(
    area: &'a DrawingArea<DB, Shift>,
    t_max_s: f64,
    y: std::ops::Range<f64>,
    y_desc: &str,
    path: &Path,
) -> Result<Chart<'a, DB>, PlotError> {
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max_s, y)
        .map_err(err(path))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .label_style((FONT, 14))
        .draw()
        .map_err(err(path))?;
    Ok(chart)
}

/// Speed, sway and position of the moving axes against time, with the stage
/// strip on top and stage and fault marks across every panel.
struct SpeedSway<'a>(&'a Trace);

impl SpeedSway<'_> {
    fn axes(&self) -> Vec<usize> {
        let m = self.0.moving_axes();
        if m.is_empty() {
            (0..self.0.axes.len()).collect()
        } else {
            m
        }
    }

    fn panels(&self, axes: &[usize]) -> [Panel; 3] {
        let trace = self.0;
        let mut speed = Vec::new();
        let mut sway = Vec::new();
        let mut position = Vec::new();
        for &ai in axes {
            let name = trace.axes.get(ai).cloned().unwrap_or_default();
            let rows: Vec<&TraceRow> = trace.axis_rows(ai).collect();
            let pts = |f: &dyn Fn(&TraceRow) -> f64| -> Vec<(f64, f64)> {
                rows.iter().map(|r| (r.t_s, f(r))).collect()
            };
            // One more line `what` of this axis in a panel, in its next palette colour.
            let add =
                |v: &mut Vec<Series>, what: &str, width, dashed, f: &dyn Fn(&TraceRow) -> f64| {
                    let (label, c) = (format!("{name} {what}"), PALETTE[v.len() % PALETTE.len()]);
                    v.push(Series::new(label, c, width, dashed, pts(f)));
                };
            add(&mut speed, "speed_ref", 2, false, &|r| r.speed_ref_mps);
            add(&mut speed, "true speed", 1, false, &|r| r.speed_mps);
            // Manual mode: the operator's request beside the shaped reference.
            if rows.iter().any(|x| x.request_mps != 0.0) {
                add(&mut speed, "joystick", 1, true, &|r| r.request_mps);
            }
            add(&mut sway, "sway", 1, false, &|r| r.sway_rad.to_degrees());
            // With a sway sensor: its samples and the daemon's fused estimate beside the
            // truth.
            if rows.iter().any(|r| r.sway_sensor_deg.is_finite()) {
                add(&mut sway, "sensor", 1, true, &|r| r.sway_sensor_deg);
                add(&mut sway, "estimate", 2, true, &|r| r.sway_estimate_deg);
            }
            add(&mut position, "position", 2, false, &|r| r.position_m);
            add(&mut position, "target", 2, true, &|r| r.target_m);
            // What the PLC wrote, where it differs from the truth (injected laser faults).
            if rows
                .iter()
                .any(|r| (r.laser_m - r.position_m).abs() > 0.005)
            {
                add(&mut position, "laser (written)", 1, false, &|r| r.laser_m);
            }
        }
        [
            Panel {
                y_desc: "speed (m/s)",
                series: speed,
                min_half_span: 0.1,
                mark_legend: true,
            },
            Panel {
                y_desc: "sway (deg)",
                series: sway,
                min_half_span: 0.5,
                mark_legend: false,
            },
            Panel {
                y_desc: "position (m)",
                series: position,
                min_half_span: 0.0,
                mark_legend: false,
            },
        ]
    }
}

impl Figure for SpeedSway<'_> {
    fn draw<DB: Backend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
    ) -> Result<(), PlotError> {
        let trace = self.0;
        let axes = self.axes();
        let t_max_s = trace
            .rows
            .iter()
            .filter(|r| axes.contains(&r.axis))
            .map(|r| r.t_s)
            .fold(1.0, f64::max);
        let mut all_marks = Vec::new();
        let mut strip = Vec::new();
        for &ai in &axes {
            all_marks.extend(marks(trace.axis_rows(ai)));
            let name = trace.axes.get(ai).cloned().unwrap_or_default();
            strip.push((name, segments(trace.axis_rows(ai))));
        }
        let (_, h) = root.dim_in_pixel();
        let strip_h = 12 + 26 * strip.len() as u32;
        let (top, rest) = root.split_vertically(strip_h);
        draw_strip(&top, &strip, t_max_s, path)?;
        let rest_h = h.saturating_sub(strip_h);
        let (speed, rest) = rest.split_vertically(rest_h * 2 / 5);
        let (sway, position) = rest.split_vertically(rest_h * 3 / 10);
        let [p_speed, p_sway, p_position] = self.panels(&axes);
        draw_panel(&speed, &p_speed, t_max_s, &all_marks, path)?;
        draw_panel(&sway, &p_sway, t_max_s, &all_marks, path)?;
        draw_panel(&position, &p_position, t_max_s, &all_marks, path)
    }
}

/// Write `speed_sway.svg` and `speed_sway.png` into `dir`; returns their paths.
pub fn write_plots(trace: &Trace, dir: &Path, title: &str) -> Result<Vec<PathBuf>, PlotError> {
    if trace.rows.is_empty() {
        return Err(PlotError::Empty);
    }
    write_figure(&SpeedSway(trace), dir, "speed_sway", SIZE, title)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceRow;

    #[test]
    fn writes_an_svg_with_panels_legends_marks_and_a_png() {
        // Accelerate for 3 s, then a fault 2 latches and the reference ramps down.
        let rows = (0..500)
            .map(|i| {
                let t = i as f64 * 0.01;
                let (stage, fault) = if t < 3.0 { (1, 0) } else { (8, 2) };
                TraceRow {
                    t_s: t,
                    axis: 0,
                    speed_ref_mps: (t / 4.0).min(1.0),
                    drive_ref_mps: 0.0,
                    speed_mps: (t / 4.0).min(1.0) * 0.98,
                    position_m: t,
                    laser_m: t,
                    sway_rad: 0.05 * (t * 1.5).sin(),
                    stage,
                    request_mps: 0.0,
                    rope_length_m: 4.0,
                    fault,
                    target_m: if t < 0.05 { f64::NAN } else { 9.0 },
                    sway_estimate_deg: 0.0,
                    sway_sensor_deg: f64::NAN,
                }
            })
            .collect();
        let trace = Trace {
            axes: vec!["trolley".into(), "bridge".into()],
            rows,
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let files = write_plots(&trace, dir.path(), "test").expect("plots");
        let svg = std::fs::read_to_string(&files[0]).expect("svg");
        for text in [
            "speed (m/s)",
            "sway (deg)",
            "position (m)",
            "trolley speed_ref",
            "trolley target",
            "1 accelerate",
            "8 fault 2",
            "stage change",
            "fault latched",
        ] {
            assert!(svg.contains(text), "svg lacks {text:?}");
        }
        // The idle bridge is not drawn.
        assert!(!svg.contains("bridge"), "the idle axis is drawn");
        let png = std::fs::read(&files[1]).expect("png");
        assert_eq!(&png[1..4], b"PNG");
        assert!(png.len() > 10_000);
    }
}
