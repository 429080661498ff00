//! Drawing a figure of panels: the title, the marker strip, and each panel's heading, chart and
//! lines.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::markers::{draw_marker_lines, draw_marker_strip};
use super::text::{LegendMark, draw_legend, draw_title, fail, font, text_width};
use super::{Chart, Column, MARGIN_LEFT, MARGIN_RIGHT, Panel, PanelFigure, Y_LABEL_AREA};
use crate::plot::run::{GRID, LIMIT};

/// Draws `figure`: its title and note, the legend of its bands when a band shows, the marker
/// strip, then its columns of panels.
pub(in crate::plot::run) fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &PanelFigure,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(fail)?;
    let (width, _) = root.dim_in_pixel();
    let width = i32::try_from(width).unwrap_or(1400);
    draw_title(root, &figure.title, figure.note.as_deref())?;
    let banded = figure.columns.iter().any(|c| {
        c.bands
            .iter()
            .any(|&(a, b)| b > c.x_range.0 && a < c.x_range.1)
    });
    if let Some((label, colour)) = figure.band_legend.filter(|_| banded) {
        draw_legend(
            root,
            &[(label.to_owned(), colour, LegendMark::Band)],
            width - 25,
            34,
        )?;
    }
    let header = 70;
    let columns = i32::try_from(figure.columns.len().max(1)).unwrap_or(1);
    let column_width = width / columns;
    let strip = draw_marker_strip(root, figure, header, column_width)?;
    let body = root.margin(header + strip, 0, 0, 0);
    let column_areas = body.split_evenly((1, figure.columns.len().max(1)));
    for (column, area) in figure.columns.iter().zip(&column_areas) {
        let panels = area.split_evenly((column.panels.len().max(1), 1));
        for (panel, panel_area) in column.panels.iter().zip(&panels) {
            draw_panel(panel_area, panel, column)?;
        }
    }
    Ok(())
}

/// Draws `panel` of `column` in `area`: its heading, then a chart with the column's bands and
/// marker lines, the panel's lines and its dots.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    column: &Column,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let chart_area = draw_heading(area, panel)?;
    let y_range = panel.y_range();
    let mut chart = draw_frame(&chart_area, panel, column, y_range)?;
    draw_marker_lines(&mut chart, &column.markers, column.x_range, y_range)?;
    draw_lines(&mut chart, panel, y_range)?;
    let (y0, y1) = y_range;
    let clip = |(t, v): (f64, f64)| (t, v.clamp(y0, y1));
    for dot in &panel.dots {
        chart
            .draw_series([Circle::new(clip(dot.at), 6, dot.colour.filled())])
            .map_err(fail)?;
    }
    Ok(())
}

/// The legend entries of a panel: its labelled lines, then its dots.
fn legend_entries(panel: &Panel) -> Vec<(String, RGBColor, LegendMark)> {
    panel
        .lines
        .iter()
        .filter(|l| !l.label.is_empty())
        .map(|l| {
            let mark = if l.dashed {
                LegendMark::Dashed
            } else {
                LegendMark::Line
            };
            (l.label.clone(), l.colour, mark)
        })
        .chain(
            panel
                .dots
                .iter()
                .map(|d| (d.label.clone(), d.colour, LegendMark::Dot)),
        )
        .collect()
}

/// Draws the panel's title and legend at the top of `area`; returns the area left for the chart.
fn draw_heading<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<DrawingArea<DB, Shift>, String>
where
    DB::ErrorType: 'static,
{
    let entries = legend_entries(panel);
    // The legend goes beside the title when both fit, on its own line below it otherwise.
    let (width, _) = area.dim_in_pixel();
    let width = i32::try_from(width).unwrap_or(700);
    let title_width = text_width(area, &panel.title, 17)?;
    let mut legend_width = 0;
    for (label, _, _) in &entries {
        legend_width += text_width(area, label, 15)? + 52;
    }
    let beside =
        MARGIN_LEFT + Y_LABEL_AREA + title_width + 30 + legend_width <= width - MARGIN_RIGHT;
    let (title_area, chart_area) = area.split_vertically(if beside { 28 } else { 50 });
    title_area
        .draw(&Text::new(
            panel.title.clone(),
            (MARGIN_LEFT + Y_LABEL_AREA, 14),
            font(17).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(fail)?;
    draw_legend(
        &title_area,
        &entries,
        width - MARGIN_RIGHT,
        if beside { 14 } else { 37 },
    )?;
    Ok(chart_area)
}

/// The panel's chart in `area` over the column's time range and `y_range`, with the column's
/// bands, the grid and axes, and `y = 0` when the panel asks for it.
fn draw_frame<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    panel: &Panel,
    column: &Column,
    (y0, y1): (f64, f64),
) -> Result<Chart<'a, DB>, String>
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = column.x_range;
    let (x_tick, y_tick) = (ticks_for(x1 - x0), ticks_for(y1 - y0));
    let mut chart = ChartBuilder::on(area)
        .margin_left(MARGIN_LEFT)
        .margin_right(MARGIN_RIGHT)
        .margin_top(4)
        .margin_bottom(6)
        .x_label_area_size(44)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    for &(a, b) in &column.bands {
        let (a, b) = (a.max(x0), b.min(x1));
        if b > a {
            chart
                .draw_series([Rectangle::new(
                    [(a, y0), (b, y1)],
                    column.band_colour.filled(),
                )])
                .map_err(fail)?;
        }
    }
    chart
        .configure_mesh()
        .x_desc(column.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(GRID)
        .max_light_lines(1)
        .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
        .x_label_formatter(&x_tick)
        .y_label_formatter(&y_tick)
        .x_labels(10)
        .y_labels(6)
        .draw()
        .map_err(fail)?;
    if panel.zero {
        chart
            .draw_series(LineSeries::new(
                [(x0, 0.0), (x1, 0.0)],
                LIMIT.stroke_width(1),
            ))
            .map_err(fail)?;
    }
    Ok(chart)
}

/// Draws the panel's lines, solid or dashed, broken where a value leaves `y_range`.
fn draw_lines<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    panel: &Panel,
    (y0, y1): (f64, f64),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    for line in &panel.lines {
        let style = line.colour.stroke_width(2);
        // Values outside the range (a clipped ratio) break the line rather than run along the
        // frame.
        let pieces = line.segments.iter().flat_map(|segment| {
            segment
                .split(|p| p.1 < y0 || p.1 > y1)
                .filter(|piece| piece.len() > 1)
        });
        let pieces: Vec<Vec<(f64, f64)>> = pieces
            .flat_map(|piece| without_sharp_turns(chart, piece))
            .collect();
        for segment in pieces {
            let points = segment.into_iter();
            if line.dashed {
                chart
                    .draw_series(DashedLineSeries::new(points, 8, 5, style))
                    .map_err(fail)?;
            } else {
                chart
                    .draw_series(LineSeries::new(points, style))
                    .map_err(fail)?;
            }
        }
    }
    Ok(())
}

/// Tick labels with the decimals that a span of about six labels needs, and no `-0`.
fn ticks_for(span: f64) -> impl Fn(&f64) -> String {
    let step = (span / 6.0).abs();
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 8.0) as usize
    } else {
        1
    };
    move |value: &f64| {
        let label = format!("{value:.decimals$}");
        match label.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
            _ => label,
        }
    }
}

/// A polyline split where it turns back by more than 100 degrees on the screen, with points
/// that fall on the same pixel dropped: the backend joins wide lines with unbounded mitres, and
/// a reversal (a flap against its limit, a rebound) would draw a long spike.
pub(in crate::plot::run) fn without_sharp_turns<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    points: &[(f64, f64)],
) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    let mut last_pixel: Option<(i32, i32)> = None;
    let mut heading: Option<(f64, f64)> = None;
    for &point in points {
        let pixel = chart.backend_coord(&point);
        let Some(previous) = last_pixel else {
            last_pixel = Some(pixel);
            piece.push(point);
            continue;
        };
        if pixel == previous {
            continue;
        }
        let step = (
            f64::from(pixel.0 - previous.0),
            f64::from(pixel.1 - previous.1),
        );
        if let Some(h) = heading {
            let dot = h.0 * step.0 + h.1 * step.1;
            let lengths = h.0.hypot(h.1) * step.0.hypot(step.1);
            if dot < -0.17 * lengths
                && let Some(&turn) = piece.last()
            {
                pieces.push(std::mem::replace(&mut piece, vec![turn]));
            }
        }
        heading = Some(step);
        last_pixel = Some(pixel);
        piece.push(point);
    }
    if piece.len() > 1 {
        pieces.push(piece);
    }
    pieces
}
