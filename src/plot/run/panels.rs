//! Panels of time series in columns, under a title: shaded bands, labelled markers set so that
//! no label overlaps another, legends beside or under each panel's title, and lines thinned to
//! the min and max of each time bucket.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Marker;
use super::log::Sample;
use super::{ERROR, FAULT, GRID, LIMIT};

/// Points kept per line: the min and the max of each of this many time buckets, so that peaks
/// survive and an SVG stays small.
const BUCKETS: usize = 1200;

/// A line of a panel: one or more unbroken segments.
pub(super) struct Line {
    pub(super) label: String,
    pub(super) colour: RGBColor,
    pub(super) dashed: bool,
    pub(super) segments: Vec<Vec<(f64, f64)>>,
}

impl Line {
    /// `value` of each state in `states` against time, decimated, broken at non-finite values.
    pub(super) fn of(
        label: impl Into<String>,
        colour: RGBColor,
        states: &[Sample],
        value: impl Fn(&Sample) -> f64,
    ) -> Self {
        let points: Vec<(f64, f64)> = states.iter().map(|s| (s.t, value(s))).collect();
        Self {
            label: label.into(),
            colour,
            dashed: false,
            segments: decimate(&points),
        }
    }

    pub(super) fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    pub(super) fn constant(
        label: impl Into<String>,
        colour: RGBColor,
        value: f64,
        (t0, t1): (f64, f64),
    ) -> Self {
        Self {
            label: label.into(),
            colour,
            dashed: true,
            segments: vec![vec![(t0, value), (t1, value)]],
        }
    }
}

/// A dot with a legend entry.
pub(super) struct Dot {
    pub(super) label: String,
    pub(super) colour: RGBColor,
    pub(super) at: (f64, f64),
}

/// One chart: a title, the quantity and unit of its vertical axis, lines and dots.
pub(super) struct Panel {
    pub(super) title: String,
    pub(super) y_label: String,
    pub(super) lines: Vec<Line>,
    pub(super) dots: Vec<Dot>,
    /// Draw `y = 0` (error panels).
    pub(super) zero: bool,
    /// Clip the vertical range to this (quantities that blow up, such as a ratio).
    pub(super) y_limit: Option<(f64, f64)>,
    /// The smallest vertical span, so that a signal held constant reads as constant rather
    /// than as single-precision steps (its error panel shows the detail).
    pub(super) min_span: f64,
}

impl Panel {
    pub(super) fn new(
        title: impl Into<String>,
        y_label: impl Into<String>,
        lines: Vec<Line>,
    ) -> Self {
        Self {
            title: title.into(),
            y_label: y_label.into(),
            lines,
            dots: Vec::new(),
            zero: false,
            y_limit: None,
            min_span: 0.0,
        }
    }

    pub(super) fn min_span(mut self, span: f64) -> Self {
        self.min_span = span;
        self
    }

    /// A length error in the unit that suits its size (m, mm or µm).
    pub(super) fn length_error(
        title: &str,
        symbol: &str,
        states: &[Sample],
        error: fn(&Sample) -> f64,
    ) -> Self {
        let largest = states
            .iter()
            .map(|s| error(s).abs())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let (unit, scale) = if largest >= 0.1 {
            ("m", 1.0)
        } else if largest >= 1e-4 {
            ("mm", 1e3)
        } else {
            ("µm", 1e6)
        };
        Self::error(
            title,
            format!("{symbol}, {unit}"),
            Line::of("", ERROR, states, move |s| scale * error(s)),
        )
    }

    pub(super) fn error(title: impl Into<String>, y_label: impl Into<String>, line: Line) -> Self {
        Self {
            zero: true,
            ..Self::new(title, y_label, vec![line])
        }
    }

    pub(super) fn y_range(&self) -> (f64, f64) {
        let values = self
            .lines
            .iter()
            .flat_map(|l| l.segments.iter().flatten().map(|p| p.1))
            .chain(self.dots.iter().map(|d| d.at.1))
            .chain(self.zero.then_some(0.0))
            .filter(|v| v.is_finite());
        let (low, high) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
        let (low, high) = match self.y_limit {
            Some((l, h)) => (low.max(l), high.min(h)),
            None => (low, high),
        };
        if !(low.is_finite() && high.is_finite()) {
            return (-1.0, 1.0);
        }
        let (low, high) = if high - low < self.min_span {
            let centre = 0.5 * (low + high);
            (centre - 0.5 * self.min_span, centre + 0.5 * self.min_span)
        } else {
            (low, high)
        };
        let pad = if high > low {
            0.08 * (high - low)
        } else {
            0.5 * low.abs().max(1e-3)
        };
        (low - pad, high + pad)
    }
}

/// A column of panels sharing a horizontal axis.
pub(super) struct Column {
    pub(super) x_range: (f64, f64),
    pub(super) x_label: String,
    pub(super) panels: Vec<Panel>,
    pub(super) markers: Vec<Marker>,
    pub(super) bands: Vec<(f64, f64)>,
    /// The colour of the bands (wall contact, or the impact window).
    pub(super) band_colour: RGBColor,
}

/// A figure of panels in columns, under a title, with shaded bands and labelled markers.
pub(super) struct PanelFigure {
    pub(super) title: String,
    pub(super) note: Option<String>,
    pub(super) band_legend: Option<(&'static str, RGBColor)>,
    pub(super) columns: Vec<Column>,
}

/// A time bucket's index with its lowest and highest point.
pub(super) type Bucket = (i64, (f64, f64), (f64, f64));

/// Min and max of each time bucket, in time order; segments broken at non-finite values.
pub(super) fn decimate(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Vec::new();
    };
    let width = (last.0 - first.0) / BUCKETS as f64;
    let mut segments = Vec::new();
    let mut segment: Vec<(f64, f64)> = Vec::new();
    let mut bucket: Option<Bucket> = None;
    let flush = |segment: &mut Vec<(f64, f64)>, b: Bucket| {
        let (_, low, high) = b;
        if low.0 <= high.0 {
            segment.extend([low, high]);
        } else {
            segment.extend([high, low]);
        }
    };
    for &(t, v) in points {
        if !v.is_finite() {
            if let Some(b) = bucket.take() {
                flush(&mut segment, b);
            }
            if !segment.is_empty() {
                segments.push(std::mem::take(&mut segment));
            }
            continue;
        }
        let index = if width > 0.0 {
            ((t - first.0) / width) as i64
        } else {
            0
        };
        bucket = match bucket {
            Some((i, low, high)) if i == index => Some((
                i,
                if v < low.1 { (t, v) } else { low },
                if v > high.1 { (t, v) } else { high },
            )),
            other => {
                if let Some(b) = other {
                    flush(&mut segment, b);
                }
                Some((index, (t, v), (t, v)))
            }
        };
    }
    if let Some(b) = bucket {
        flush(&mut segment, b);
    }
    if !segment.is_empty() {
        segments.push(segment);
    }
    for s in &mut segments {
        s.dedup();
    }
    segments
}

pub(super) fn text_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: u32,
) -> Result<i32, String>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.estimate_text_size(text, &font(size)).map_err(fail)?;
    Ok(i32::try_from(w).unwrap_or(200))
}

pub(super) fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

pub(super) fn fail<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// Draws a horizontal legend ending at `right` (px, centre height `y`); returns its left end.
pub(super) fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, LegendMark)],
    right: i32,
    y: i32,
) -> Result<i32, String>
where
    DB::ErrorType: 'static,
{
    let style = font(15);
    let mut x = right;
    for (label, colour, mark) in entries.iter().rev() {
        let (w, _) = root.estimate_text_size(label, &style).map_err(fail)?;
        x -= i32::try_from(w).unwrap_or(100);
        root.draw(&Text::new(
            label.clone(),
            (x, y),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(fail)?;
        x -= 30;
        let (a, b) = ((x, y), (x + 24, y));
        match mark {
            LegendMark::Line => root.draw(&PathElement::new([a, b], colour.stroke_width(2))),
            LegendMark::Dashed => {
                for k in 0..3 {
                    root.draw(&PathElement::new(
                        [(x + 9 * k, y), (x + 9 * k + 6, y)],
                        colour.stroke_width(2),
                    ))
                    .map_err(fail)?;
                }
                Ok(())
            }
            LegendMark::Dot => root.draw(&Circle::new((x + 12, y), 5, colour.filled())),
            LegendMark::Band => root.draw(&Rectangle::new(
                [(x, y - 7), (x + 24, y + 7)],
                colour.filled(),
            )),
        }
        .map_err(fail)?;
        x -= 22;
    }
    Ok(x)
}

#[derive(Clone, Copy)]
pub(super) enum LegendMark {
    Line,
    Dashed,
    Dot,
    Band,
}

/// Space for the labels of the vertical axis and the margins, px (fixed, so that a time maps
/// to the same column in every panel and in the marker strip).
pub(super) const Y_LABEL_AREA: i32 = 85;
pub(super) const MARGIN_LEFT: i32 = 10;
pub(super) const MARGIN_RIGHT: i32 = 25;
pub(super) const MARKER_ROW: i32 = 20;
/// The most rows of marker labels above the panels.
pub(super) const MAX_MARKER_ROWS: usize = 4;

/// Labels of markers placed in rows so that none overlaps another: (row, left px, marker).
pub(super) fn place_markers<'m, DB: DrawingBackend>(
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

/// Tick labels with the decimals that a span of about six labels needs, and no `-0`.
pub(super) fn ticks_for(span: f64) -> impl Fn(&f64) -> String {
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

pub(super) fn to_pixel(t: f64, (t0, t1): (f64, f64), (left, right): (i32, i32)) -> i32 {
    let span = if t1 > t0 { t1 - t0 } else { 1.0 };
    left + ((t - t0) / span * f64::from(right - left)).round() as i32
}

pub(super) fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &PanelFigure,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(fail)?;
    let (width, _) = root.dim_in_pixel();
    let width = i32::try_from(width).unwrap_or(1400);
    root.draw(&Text::new(figure.title.clone(), (20, 22), font(24)))
        .map_err(fail)?;
    if let Some(note) = &figure.note {
        root.draw(&Text::new(note.clone(), (20, 54), font(15).color(&FAULT)))
            .map_err(fail)?;
    }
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
    // The marker strip holds as many rows as the busiest column needs.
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
            let y = header + i32::try_from(*row).unwrap_or(0) * MARKER_ROW + MARKER_ROW / 2;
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

pub(super) fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    column: &Column,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let entries: Vec<(String, RGBColor, LegendMark)> = panel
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
        .collect();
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
    let (x0, x1) = column.x_range;
    let (y0, y1) = panel.y_range();
    let (x_tick, y_tick) = (ticks_for(x1 - x0), ticks_for(y1 - y0));
    let mut chart = ChartBuilder::on(&chart_area)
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
    for m in &column.markers {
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
    let clip = |(t, v): (f64, f64)| (t, v.clamp(y0, y1));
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
            .flat_map(|piece| without_sharp_turns(&chart, piece))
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
    for dot in &panel.dots {
        chart
            .draw_series([Circle::new(clip(dot.at), 6, dot.colour.filled())])
            .map_err(fail)?;
    }
    Ok(())
}

/// A polyline split where it turns back by more than 100 degrees on the screen, with points
/// that fall on the same pixel dropped: the backend joins wide lines with unbounded mitres, and
/// a reversal (a flap against its limit, a rebound) would draw a long spike.
pub(super) fn without_sharp_turns<DB: DrawingBackend>(
    chart: &ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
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
