//! The pieces of the run plot: a panel (chart, vertical marks and its legend
//! in a column of its own beside it) and the stage strip.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::marks::{Mark, Segment};
use super::{err, time_chart, Backend, Chart, PlotError, FAULT, FONT, LEGEND_W};
use std::path::Path;

/// One line of a panel, with its legend entry.
pub(crate) struct Series {
    pub(crate) label: String,
    pub(crate) style: ShapeStyle,
    pub(crate) dashed: bool,
    pub(crate) points: Vec<(f64, f64)>,
}

impl Series {
    /// A line in `colour`, `width` px wide, dashed or solid.
    pub(crate) fn new(
        label: String,
        colour: RGBColor,
        width: u32,
        dashed: bool,
        points: Vec<(f64, f64)>,
    ) -> Self {
        Series {
            label,
            style: colour.stroke_width(width),
            dashed,
            points,
        }
    }
}

/// A panel: its y axis and lines (the legend beside it, the marks across it).
pub(crate) struct Panel {
    pub(crate) y_desc: &'static str,
    pub(crate) series: Vec<Series>,
    /// The y range always includes ±this (a still axis is not a flat line at the edge).
    pub(crate) min_half_span: f64,
    /// The legend also explains the vertical marks.
    pub(crate) mark_legend: bool,
}

/// The y range of a panel's finite points, padded by 10 %.
fn y_range(panel: &Panel) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (-panel.min_half_span, panel.min_half_span);
    let pts = panel.series.iter().flat_map(|s| s.points.iter());
    if panel.min_half_span == 0.0 {
        (lo, hi) = (f64::INFINITY, f64::NEG_INFINITY);
    }
    for &(_, y) in pts {
        if y.is_finite() {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return -1.0..1.0;
    }
    let pad = 0.1 * (hi - lo).max(1e-3);
    (lo - pad)..(hi + pad)
}

/// Stage-strip fill per stage 0–9 (light, so the labels read on it).
const STAGE_FILL: [RGBColor; 10] = [
    RGBColor(235, 235, 235),
    RGBColor(198, 219, 239),
    RGBColor(199, 233, 192),
    RGBColor(253, 208, 162),
    RGBColor(255, 245, 180),
    RGBColor(218, 210, 235),
    RGBColor(200, 235, 225),
    RGBColor(250, 210, 230),
    RGBColor(252, 174, 170),
    RGBColor(200, 235, 245),
];

fn stage_fill(stage: u16) -> RGBColor {
    STAGE_FILL
        .get(usize::from(stage))
        .copied()
        .unwrap_or(RGBColor(255, 255, 255))
}

/// Vertical lines at the marks: grey dashes for stage changes, red for faults.
fn draw_marks<'a, DB: Backend + 'a>(
    chart: &mut Chart<'a, DB>,
    marks: &[Mark],
    y: &std::ops::Range<f64>,
    path: &Path,
) -> Result<(), PlotError> {
    for m in marks {
        let (t, style, dashed) = match *m {
            Mark::Stage { t_s, .. } => (t_s, BLACK.mix(0.3).stroke_width(1), true),
            Mark::Fault { t_s, .. } => (t_s, FAULT.stroke_width(2), false),
        };
        let pts = [(t, y.start), (t, y.end)];
        if dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 4, 4, style))
                .map_err(err(path))?;
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(err(path))?;
        }
    }
    Ok(())
}

/// The legend of a panel in its own area beside the chart, so it never covers a trace.
pub(crate) fn side_legend<DB: Backend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, ShapeStyle, bool)],
    path: &Path,
) -> Result<(), PlotError> {
    for (k, (label, style, dashed)) in entries.iter().enumerate() {
        let y = 24 + 22 * k as i32;
        let sample = [(8, y), (44, y)];
        if *dashed {
            area.draw(&plotters::element::DashedPathElement::new(
                sample, 5, 3, *style,
            ))
            .map_err(err(path))?;
        } else {
            area.draw(&PathElement::new(sample, *style))
                .map_err(err(path))?;
        }
        area.draw(&Text::new(label.clone(), (52, y - 8), (FONT, 14)))
            .map_err(err(path))?;
    }
    Ok(())
}

/// Draw `panel` on `area` (chart left, legend right) with `marks` across it.
pub(crate) fn draw_panel<DB: Backend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    t_max_s: f64,
    marks: &[Mark],
    path: &Path,
) -> Result<(), PlotError> {
    let (w, _) = area.dim_in_pixel();
    let (left, right) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    let y = y_range(panel);
    let mut chart = time_chart(&left, t_max_s, y.clone(), panel.y_desc, path)?;
    draw_marks(&mut chart, marks, &y, path)?;
    let mut entries = Vec::new();
    for s in &panel.series {
        // A NaN (no target yet) breaks the line instead of drawing to nowhere.
        for run in s.points.split(|p| !p.1.is_finite()) {
            if run.is_empty() {
                continue;
            }
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(run.iter().copied(), 8, 5, s.style))
                    .map_err(err(path))?;
            } else {
                chart
                    .draw_series(LineSeries::new(run.iter().copied(), s.style))
                    .map_err(err(path))?;
            }
        }
        entries.push((s.label.clone(), s.style, s.dashed));
    }
    if panel.mark_legend {
        if marks.iter().any(|m| matches!(m, Mark::Stage { .. })) {
            entries.push(("stage change".into(), BLACK.mix(0.3).stroke_width(1), true));
        }
        if marks.iter().any(|m| matches!(m, Mark::Fault { .. })) {
            entries.push(("fault latched".into(), FAULT.stroke_width(2), false));
        }
    }
    side_legend(&right, &entries, path)
}

/// The stage strip: per axis a band coloured by stage, labelled where it fits,
/// aligned with the charts' time axis.
pub(crate) fn draw_strip<DB: Backend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[(String, Vec<Segment>)],
    t_max_s: f64,
    path: &Path,
) -> Result<(), PlotError> {
    let (w, _) = area.dim_in_pixel();
    let (left, right) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    let n = rows.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&left)
        .margin(10)
        .margin_bottom(0)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max_s, 0.0..n)
        .map_err(err(path))?;
    let plot_w = f64::from(chart.plotting_area().dim_in_pixel().0.max(1));
    for (k, (name, segs)) in rows.iter().enumerate() {
        let (y0, y1) = (n - k as f64 - 1.0 + 0.08, n - k as f64 - 0.08);
        chart
            .draw_series(segs.iter().map(|s| {
                Rectangle::new([(s.from_s, y0), (s.to_s, y1)], stage_fill(s.stage).filled())
            }))
            .map_err(err(path))?;
        for s in segs {
            let text = match s.stage {
                8 if s.fault != 0 => format!("8 fault {}", s.fault),
                st => format!("{st} {}", crate::progress::stage_name(st)),
            };
            let px = (s.to_s - s.from_s) / t_max_s * plot_w;
            // ~7 px per character at 12 px; the number alone when the name does not fit.
            let label = if px > 7.0 * text.chars().count() as f64 + 6.0 {
                text
            } else if px > 14.0 {
                s.stage.to_string()
            } else {
                continue;
            };
            let colour = if s.stage == 8 { FAULT } else { BLACK };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (s.from_s, y1 - 0.25 * (y1 - y0)),
                    (FONT, 12).into_font().color(&colour),
                )))
                .map_err(err(path))?;
        }
        right
            .draw(&Text::new(
                format!("{name} stage"),
                (8, 10 + 22 * k as i32),
                (FONT, 14),
            ))
            .map_err(err(path))?;
    }
    Ok(())
}
