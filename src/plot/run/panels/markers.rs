//! Markers: their labels in the strip above the panels, set in rows so that none overlaps
//! another, and their lines across each panel.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::text::{fail, font};
use super::{Chart, MARGIN_LEFT, MARGIN_RIGHT, PanelFigure, Y_LABEL_AREA};
use crate::plot::run::Marker;

/// Height of a row of marker labels, px.
const MARKER_ROW: i32 = 20;
/// The most rows of marker labels above the panels.
const MAX_MARKER_ROWS: usize = 4;

/// Draws the labels of every column's markers in rows from `top` (px), in columns of
/// `column_width`; returns the strip's height, px (as many rows as the busiest column needs).
pub(super) fn draw_marker_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &PanelFigure,
    top: i32,
    column_width: i32,
) -> Result<i32, String>
where
    DB::ErrorType: 'static,
{
    let mut placements = Vec::new();
    for (c, column) in figure.columns.iter().enumerate() {
        let left = i32::try_from(c).unwrap_or(0) * column_width + MARGIN_LEFT + Y_LABEL_AREA;
        let right = (i32::try_from(c).unwrap_or(0) + 1) * column_width - MARGIN_RIGHT;
        placements.push(place_markers(
            root,
            &column.markers,
            column.x_range,
            (left, right),
        )?);
    }
    let rows = placements
        .iter()
        .flat_map(|p| p.iter().map(|(r, _, _)| r + 1))
        .max()
        .unwrap_or(0);
    let strip = i32::try_from(rows).unwrap_or(0) * MARKER_ROW + if rows > 0 { 8 } else { 0 };
    for placed in &placements {
        for (row, left, m) in placed {
            let y = top + i32::try_from(*row).unwrap_or(0) * MARKER_ROW + MARKER_ROW / 2;
            root.draw(&Text::new(
                m.label.clone(),
                (*left, y),
                font(14)
                    .color(&m.colour)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(fail)?;
        }
    }
    Ok(strip)
}

/// Labels of markers placed in rows so that none overlaps another: (row, left px, marker).
fn place_markers<'m, DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    markers: &'m [Marker],
    x_range: (f64, f64),
    (left, right): (i32, i32),
) -> Result<Vec<(usize, i32, &'m Marker)>, String>
where
    DB::ErrorType: 'static,
{
    let style = font(14);
    let mut rows: Vec<i32> = Vec::new();
    let mut placed = Vec::new();
    for m in markers {
        if m.t < x_range.0 || m.t > x_range.1 {
            continue;
        }
        let (w, _) = root.estimate_text_size(&m.label, &style).map_err(fail)?;
        let w = i32::try_from(w).unwrap_or(100);
        let x = to_pixel(m.t, x_range, (left, right));
        let start = (x - w / 2).clamp(left, (right - w).max(left));
        let row = match rows.iter().position(|&end| end + 12 <= start) {
            Some(r) => r,
            // Past the last row a label is left out (its marker line stays), so that the strip
            // never crowds out the panels.
            None if rows.len() >= MAX_MARKER_ROWS => continue,
            None => {
                rows.push(i32::MIN);
                rows.len() - 1
            }
        };
        if let Some(end) = rows.get_mut(row) {
            *end = start + w;
        }
        placed.push((row, start, m));
    }
    Ok(placed)
}

/// The pixel column of time `t` on an axis from `t0` at `left` to `t1` at `right`.
fn to_pixel(t: f64, (t0, t1): (f64, f64), (left, right): (i32, i32)) -> i32 {
    let span = if t1 > t0 { t1 - t0 } else { 1.0 };
    left + ((t - t0) / span * f64::from(right - left)).round() as i32
}

/// Draws each of `markers` inside `x_range` as a vertical line over `y_range`: dotted and light
/// when faint (phase starts), dashed otherwise (events).
pub(super) fn draw_marker_lines<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    markers: &[Marker],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    for m in markers {
        if m.t < x0 || m.t > x1 {
            continue;
        }
        let style = if m.faint {
            m.colour.mix(0.6).stroke_width(1)
        } else {
            m.colour.stroke_width(2)
        };
        chart
            .draw_series(DashedLineSeries::new(
                [(m.t, y0), (m.t, y1)],
                if m.faint { 2 } else { 6 },
                4,
                style,
            ))
            .map_err(fail)?;
    }
    Ok(())
}
