//! Panels of time series in columns, under a title: shaded bands, labelled markers set so that
//! no label overlaps another, legends beside or under each panel's title, and lines thinned to
//! the min and max of each time bucket.

//!
//! `mod.rs` holds what a figure is made of (lines, dots, panels, columns) and the thinning of
//! lines; `draw.rs` draws the panels, `markers.rs` the marker strip and the marker lines, and
//! `text.rs` the titles, legends and fonts the path figure shares.

mod draw;
mod markers;
mod text;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::ERROR;
use super::Marker;
use super::log::Sample;

pub(super) use draw::{draw_panels, without_sharp_turns};
pub(super) use text::{LegendMark, draw_legend, draw_title, fail, font};

/// Space for the labels of the vertical axis and the margins, px (fixed, so that a time maps
/// to the same column in every panel and in the marker strip).
pub(super) const Y_LABEL_AREA: i32 = 85;
const MARGIN_LEFT: i32 = 10;
const MARGIN_RIGHT: i32 = 25;

/// A chart with linear axes in metres, seconds or the panel's unit, as the figures draw them.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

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

    /// The panel with one more line.
    pub(super) fn with(mut self, line: Line) -> Self {
        self.lines.push(line);
        self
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
