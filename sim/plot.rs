//! Plots like the paper's figs. 8–9: speed (reference and true) and sway
//! against time, one colour per axis, as SVG and PNG.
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

use crate::trace::Trace;

pub(crate) const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (1000, 700);
const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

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

/// One labelled line (with its legend entry).
pub(crate) fn line<'a, DB: Backend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: String,
    path: &Path,
) -> Result<(), PlotError> {
    chart
        .draw_series(LineSeries::new(points, style))
        .map_err(err(path))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    Ok(())
}

/// The chart's legend (at `position`, plotters' default when `None`).
pub(crate) fn legend<'a, DB: Backend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: Option<SeriesLabelPosition>,
    path: &Path,
) -> Result<(), PlotError> {
    let mut labels = chart.configure_series_labels();
    if let Some(p) = position {
        labels.position(p);
    }
    labels
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FONT, 13))
        .draw()
        .map_err(err(path))
}

struct Range {
    t_max_s: f64,
    v_min: f64,
    v_max: f64,
    sway_max_deg: f64,
}

fn ranges(trace: &Trace, axes: &[usize]) -> Range {
    let mut r = Range {
        t_max_s: 1.0,
        v_min: -0.1,
        v_max: 0.1,
        sway_max_deg: 0.5,
    };
    for row in trace.rows.iter().filter(|x| axes.contains(&x.axis)) {
        r.t_max_s = r.t_max_s.max(row.t_s);
        for v in [row.speed_ref_mps, row.speed_mps, row.request_mps] {
            if v.is_finite() {
                r.v_min = r.v_min.min(v);
                r.v_max = r.v_max.max(v);
            }
        }
        let s = row.sway_rad.to_degrees().abs();
        if s.is_finite() {
            r.sway_max_deg = r.sway_max_deg.max(s);
        }
    }
    let pad = 0.1 * (r.v_max - r.v_min);
    r.v_min -= pad;
    r.v_max += pad;
    r.sway_max_deg *= 1.15;
    r
}

/// Speed (reference and true) and sway of the moving axes against time.
struct SpeedSway<'a>(&'a Trace);

impl Figure for SpeedSway<'_> {
    fn draw<DB: Backend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
    ) -> Result<(), PlotError> {
        let trace = self.0;
        let axes = {
            let m = trace.moving_axes();
            if m.is_empty() {
                (0..trace.axes.len()).collect()
            } else {
                m
            }
        };
        let r = ranges(trace, &axes);
        let (top, bottom) = root.split_vertically(SIZE.1 / 2 - 20);
        let mut speed = time_chart(&top, r.t_max_s, r.v_min..r.v_max, "speed (m/s)", path)?;
        let sway_range = -r.sway_max_deg..r.sway_max_deg;
        let mut sway = time_chart(&bottom, r.t_max_s, sway_range, "sway (deg)", path)?;

        for (k, &ai) in axes.iter().enumerate() {
            let c = COLOURS[k % COLOURS.len()];
            let name = trace.axes.get(ai).cloned().unwrap_or_default();
            let rows: Vec<_> = trace.axis_rows(ai).collect();
            let (reference, true_speed) = (c.mix(0.45).stroke_width(2), c.stroke_width(1));
            let points = rows.iter().map(|x| (x.t_s, x.speed_ref_mps));
            line(
                &mut speed,
                points,
                reference,
                format!("{name} speed_ref"),
                path,
            )?;
            let points = rows.iter().map(|x| (x.t_s, x.speed_mps));
            line(
                &mut speed,
                points,
                true_speed,
                format!("{name} true speed"),
                path,
            )?;
            // Manual mode: the operator's request beside the shaped reference.
            if rows.iter().any(|x| x.request_mps != 0.0) {
                let points = rows.iter().map(|x| (x.t_s, x.request_mps));
                line(
                    &mut speed,
                    points,
                    c.mix(0.25).stroke_width(1),
                    format!("{name} joystick request"),
                    path,
                )?;
            }
            let points = rows.iter().map(|x| (x.t_s, x.sway_rad.to_degrees()));
            line(
                &mut sway,
                points,
                c.stroke_width(1),
                format!("{name} sway"),
                path,
            )?;
        }
        legend(&mut speed, None, path)?;
        legend(&mut sway, None, path)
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
    fn writes_an_svg_with_text_and_a_png() {
        let rows = (0..500)
            .map(|i| {
                let t = i as f64 * 0.01;
                TraceRow {
                    t_s: t,
                    axis: 0,
                    speed_ref_mps: (t / 4.0).min(1.0),
                    drive_ref_mps: 0.0,
                    speed_mps: (t / 4.0).min(1.0) * 0.98,
                    position_m: t,
                    laser_m: t,
                    sway_rad: 0.05 * (t * 1.5).sin(),
                    stage: 1,
                    request_mps: 0.0,
                    rope_length_m: 4.0,
                }
            })
            .collect();
        let trace = Trace {
            axes: vec!["trolley".into()],
            rows,
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let files = write_plots(&trace, dir.path(), "test").expect("plots");
        let svg = std::fs::read_to_string(&files[0]).expect("svg");
        assert!(
            svg.contains("<svg") && svg.contains("sway (deg)"),
            "svg lacks text"
        );
        let png = std::fs::read(&files[1]).expect("png");
        assert_eq!(&png[1..4], b"PNG");
        assert!(png.len() > 10_000);
    }
}
