//! `dfmav plot RUN.mcap -o DIR`: the figures of one run, in the spirit of the paper's Figs. 4-8.
//!
//! - `<log>_path`: the x-z path with the wall and sketches of the vehicle at regular intervals
//!   and at every impact (Fig. 4);
//! - `<log>_ff_<k>_<phase>`: each free-flight phase visit, `x*`, `z*`, `theta*` against the
//!   measured values with the tracking errors (Figs. 5 and 8);
//! - `<log>_vi`: the wall-contact phases, `beta*`, `theta*` against the measured values with the
//!   errors (Fig. 6);
//! - `<log>_inputs`: `u_M` and `u_F` against their limits, and `F_X` (with `N` in `rigid`
//!   fidelity) (Fig. 7);
//! - `<log>_impact_<k>`: each impact's window, the compliance state `nu` of (12) and
//!   `F_X / alpha_V_dot` against the inelastic threshold (SPEC 5.2).
//!
//! The log is read by its embedded schemas through [`dfmav_sim::review::read_log`], the reader
//! of `dfmav info`, so failed, interrupted, cut and recovered logs give every figure their
//! messages allow; the command names the figures it could not draw and why.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use dfmav_model::{Params, State};
use dfmav_sim::review::{self, nested, number, text};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{Figure, register_font, render, tick, write_file};

/// Width and height of every run figure, px (the SVG uses the same units).
pub const RUN_FIGURE_SIZE: (u32, u32) = (1400, 1000);

/// Points kept per line: the min and the max of each of this many time buckets, so that peaks
/// survive and an SVG stays small.
const BUCKETS: usize = 1200;

const MEASURED: RGBColor = RGBColor(0x1f, 0x5f, 0xbf);
const REFERENCE: RGBColor = RGBColor(0x10, 0x10, 0x10);
const ERROR: RGBColor = RGBColor(0xc6, 0x28, 0x28);
const LIMIT: RGBColor = RGBColor(0x70, 0x70, 0x70);
const FORCE: RGBColor = RGBColor(0x1a, 0x8a, 0x4a);
const NORMAL: RGBColor = RGBColor(0x7b, 0x3f, 0xa0);
const CONTACT_PATH: RGBColor = RGBColor(0xe0, 0x7b, 0x00);
const CONTACT_BAND: RGBColor = RGBColor(0xfd, 0xe8, 0xc8);
const WINDOW_BAND: RGBColor = RGBColor(0xdc, 0xea, 0xf7);
const WALL: RGBColor = RGBColor(0x55, 0x55, 0x55);
const WALL_FILL: RGBColor = RGBColor(0xdd, 0xdd, 0xdd);
const SKETCH: RGBColor = RGBColor(0x6a, 0x8c, 0xb8);
const IMPACT: RGBColor = RGBColor(0xd0, 0x30, 0x00);
const RELEASE: RGBColor = NORMAL;
const FAULT: RGBColor = RGBColor(0x99, 0x00, 0x66);
const PHASE: RGBColor = RGBColor(0x90, 0x90, 0x90);
const GRID: RGBColor = RGBColor(0xee, 0xee, 0xee);

/// One `/dfmav/state` message, the fields the figures use (SI units, angles in rad).
#[derive(Clone, Copy, Debug)]
struct Sample {
    t: f64,
    contact: bool,
    phase: u32,
    x: f64,
    xdot: f64,
    z: f64,
    theta: f64,
    thetadot: f64,
    x_ref: f64,
    z_ref: f64,
    theta_ref: f64,
    x_err: f64,
    z_err: f64,
    theta_err: f64,
    beta: f64,
    beta_ref: f64,
    beta_err: f64,
    thrust: f64,
    flap: f64,
    f_x: f64,
    /// `NaN` when the message has none (free flight).
    normal_force: f64,
}

impl Sample {
    fn of(m: &review::LoggedMessage) -> Self {
        let f = |name: &str| number(m, name).unwrap_or(f64::NAN);
        Self {
            t: f("t"),
            contact: text(m, "mode") == "contact",
            phase: number(m, "phase").unwrap_or(0.0) as u32,
            x: f("x"),
            xdot: f("xdot"),
            z: f("z"),
            theta: f("theta"),
            thetadot: f("thetadot"),
            x_ref: f("x_ref"),
            z_ref: f("z_ref"),
            theta_ref: f("theta_ref"),
            x_err: f("x_err"),
            z_err: f("z_err"),
            theta_err: f("theta_err"),
            beta: f("beta"),
            beta_ref: f("beta_ref"),
            beta_err: f("beta_err"),
            thrust: f("thrust"),
            flap: f("flap"),
            f_x: f("f_x"),
            normal_force: if m.has_field_by_name("normal_force") {
                f("normal_force")
            } else {
                f64::NAN
            },
        }
    }
}

/// One `/dfmav/events` message.
#[derive(Clone, Debug)]
struct LoggedEvent {
    t: f64,
    kind: String,
    name: String,
    /// `F_X` the plant used (impact, rest), N.
    f_x: Option<f64>,
    /// `alpha_V_dot` before (impact, rest), m/s.
    contact_speed: Option<f64>,
    /// `(x, z, theta)` before the reset (impact).
    before: Option<(f64, f64, f64)>,
}

/// A run of consecutive states in one phase.
#[derive(Clone, Debug)]
struct Visit {
    name: String,
    /// Index of the first state and one past the last.
    states: (usize, usize),
    /// Most of its states in wall contact.
    contact: bool,
}

/// What the figures are drawn from.
struct RunLog {
    stem: String,
    scenario_name: String,
    samples: Vec<Sample>,
    events: Vec<LoggedEvent>,
    visits: Vec<Visit>,
    params: Option<Params<f64>>,
    rigid: bool,
    /// Why the log is incomplete (cut short, or no termination logged).
    incomplete: Option<String>,
}

impl RunLog {
    fn read(path: &Path) -> Result<Self, String> {
        let mut samples = Vec::new();
        let mut events = Vec::new();
        let mut phase_names: BTreeMap<u32, String> = BTreeMap::new();
        let contents = review::read_log(
            path,
            &["/dfmav/state", "/dfmav/events", "/dfmav/supervisor"],
            |topic, m| match topic {
                "/dfmav/state" => samples.push(Sample::of(m)),
                "/dfmav/events" => {
                    let before = nested(m, "before").map(|b| {
                        let f = |name: &str| number(&b, name).unwrap_or(f64::NAN);
                        (f("x"), f("z"), f("theta"))
                    });
                    let optional =
                        |name: &str| m.has_field_by_name(name).then(|| number(m, name)).flatten();
                    events.push(LoggedEvent {
                        t: number(m, "t").unwrap_or(f64::NAN),
                        kind: text(m, "kind"),
                        name: text(m, "name"),
                        f_x: optional("f_x"),
                        contact_speed: optional("contact_speed"),
                        before,
                    });
                }
                _ => {
                    let phase = number(m, "phase").unwrap_or(0.0) as u32;
                    phase_names
                        .entry(phase)
                        .or_insert_with(|| text(m, "phase_name"));
                }
            },
        )
        .map_err(|e| e.to_string())?;
        samples.retain(|s| s.t.is_finite());
        events.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut visits: Vec<Visit> = Vec::new();
        let mut start = 0;
        for k in 1..=samples.len() {
            let boundary = match (samples.get(k), samples.get(k - 1)) {
                (Some(next), Some(previous)) => next.phase != previous.phase,
                _ => true,
            };
            if boundary {
                let span = samples.get(start..k).unwrap_or_default();
                let phase = span.first().map_or(0, |s| s.phase);
                let in_contact = span.iter().filter(|s| s.contact).count();
                visits.push(Visit {
                    name: phase_names
                        .get(&phase)
                        .filter(|n| !n.is_empty())
                        .cloned()
                        .unwrap_or_else(|| format!("phase {phase}")),
                    states: (start, k),
                    contact: 2 * in_contact > span.len(),
                });
                start = k;
            }
        }
        let terminated = events.iter().any(|e| e.kind == "termination");
        let last = samples.last().map_or(0.0, |s| s.t);
        let incomplete = match (&contents.damage, terminated) {
            (Some(damage), _) => Some(format!("log cut short at t = {last:.3} s ({damage})")),
            (None, false) => Some(format!("no termination logged; last state t = {last:.3} s")),
            (None, true) => None,
        };
        let scenario = review::scenario_of(&contents.metadata);
        Ok(Self {
            stem: path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("run")
                .to_owned(),
            scenario_name: contents
                .metadata
                .get("name")
                .cloned()
                .unwrap_or_else(|| "run".to_owned()),
            rigid: contents.metadata.get("fidelity").map(String::as_str) == Some("rigid"),
            params: scenario.map(|s| s.config.params),
            samples,
            events,
            visits,
            incomplete,
        })
    }

    fn span(&self) -> (f64, f64) {
        let first = self.samples.first().map_or(0.0, |s| s.t);
        let last = self.samples.last().map_or(1.0, |s| s.t);
        if last > first {
            (first, last)
        } else {
            (first, first + 1.0)
        }
    }

    fn impacts(&self) -> impl Iterator<Item = &LoggedEvent> {
        self.events.iter().filter(|e| e.kind == "impact")
    }

    /// Intervals of wall contact, s.
    fn contact_bands(&self) -> Vec<(f64, f64)> {
        let mut bands = Vec::new();
        let mut start: Option<f64> = None;
        for s in &self.samples {
            match (s.contact, start) {
                (true, None) => start = Some(s.t),
                (false, Some(from)) => {
                    bands.push((from, s.t));
                    start = None;
                }
                _ => {}
            }
        }
        if let (Some(from), Some(last)) = (start, self.samples.last()) {
            bands.push((from, last.t));
        }
        bands
    }

    /// The events as labelled markers (impacts numbered), with the phase starts when asked.
    fn markers(&self, phases: bool) -> Vec<Marker> {
        let mut markers = Vec::new();
        let mut impacts = 0;
        // A fault raised at every tick is one marker, at its first time, with its count.
        let mut faults: BTreeMap<&str, usize> = BTreeMap::new();
        for e in self.events.iter().filter(|e| e.kind == "fault") {
            *faults.entry(e.name.as_str()).or_default() += 1;
        }
        let mut seen_faults = std::collections::BTreeSet::new();
        for e in &self.events {
            if e.kind == "fault" && !seen_faults.insert(e.name.as_str()) {
                continue;
            }
            let (label, colour) = match e.kind.as_str() {
                "impact" => {
                    impacts += 1;
                    (format!("impact {impacts} ({})", e.name), IMPACT)
                }
                "rest" => ("resting contact".to_owned(), IMPACT),
                "release" => ("release".to_owned(), RELEASE),
                "fault" => match faults.get(e.name.as_str()) {
                    Some(&n) if n > 1 => (format!("fault: {} (x{n} from here)", e.name), FAULT),
                    _ => (format!("fault: {}", e.name), FAULT),
                },
                "termination" if e.name != "completed" => (format!("end: {}", e.name), FAULT),
                _ => continue,
            };
            markers.push(Marker {
                t: e.t,
                label,
                colour,
                faint: false,
            });
        }
        if phases {
            for v in &self.visits {
                if let Some(s) = self.samples.get(v.states.0) {
                    markers.push(Marker {
                        t: s.t,
                        label: v.name.clone(),
                        colour: PHASE,
                        faint: true,
                    });
                }
            }
        }
        markers.sort_by(|a, b| a.t.total_cmp(&b.t));
        markers
    }

    fn title(&self, what: &str) -> String {
        format!("{}: {what}", self.scenario_name)
    }
}

/// A vertical marker with its label in the strip above the panels.
#[derive(Clone, Debug)]
struct Marker {
    t: f64,
    label: String,
    colour: RGBColor,
    /// Drawn dotted and light (phase starts), not dashed (events).
    faint: bool,
}

/// A line of a panel: one or more unbroken segments.
struct Line {
    label: String,
    colour: RGBColor,
    dashed: bool,
    segments: Vec<Vec<(f64, f64)>>,
}

impl Line {
    /// `value` of each state in `states` against time, decimated, broken at non-finite values.
    fn of(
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

    fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    fn constant(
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
struct Dot {
    label: String,
    colour: RGBColor,
    at: (f64, f64),
}

/// One chart: a title, the quantity and unit of its vertical axis, lines and dots.
struct Panel {
    title: String,
    y_label: String,
    lines: Vec<Line>,
    dots: Vec<Dot>,
    /// Draw `y = 0` (error panels).
    zero: bool,
    /// Clip the vertical range to this (quantities that blow up, such as a ratio).
    y_limit: Option<(f64, f64)>,
    /// The smallest vertical span, so that a signal held constant reads as constant rather
    /// than as single-precision steps (its error panel shows the detail).
    min_span: f64,
}

impl Panel {
    fn new(title: impl Into<String>, y_label: impl Into<String>, lines: Vec<Line>) -> Self {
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

    fn min_span(mut self, span: f64) -> Self {
        self.min_span = span;
        self
    }

    /// A length error in the unit that suits its size (m, mm or µm).
    fn length_error(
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

    fn error(title: impl Into<String>, y_label: impl Into<String>, line: Line) -> Self {
        Self {
            zero: true,
            ..Self::new(title, y_label, vec![line])
        }
    }

    fn y_range(&self) -> (f64, f64) {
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
struct Column {
    x_range: (f64, f64),
    x_label: String,
    panels: Vec<Panel>,
    markers: Vec<Marker>,
    bands: Vec<(f64, f64)>,
    /// The colour of the bands (wall contact, or the impact window).
    band_colour: RGBColor,
}

/// A figure of panels in columns, under a title, with shaded bands and labelled markers.
struct PanelFigure {
    title: String,
    note: Option<String>,
    band_legend: Option<(&'static str, RGBColor)>,
    columns: Vec<Column>,
}

/// The figures a log gives.
enum Kind {
    Path,
    FreeFlight(usize),
    Contact,
    Inputs,
    Impact(usize),
}

struct Drawing<'a> {
    log: &'a RunLog,
    kind: Kind,
}

impl Figure for Drawing<'_> {
    fn size(&self) -> (u32, u32) {
        RUN_FIGURE_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        match self.kind {
            Kind::Path => draw_path(root, self.log),
            Kind::FreeFlight(visit) => draw_panels(root, &free_flight(self.log, visit)),
            Kind::Contact => draw_panels(root, &contact(self.log)),
            Kind::Inputs => draw_panels(root, &inputs(self.log)),
            Kind::Impact(k) => match impact(self.log, k) {
                Some(figure) => draw_panels(root, &figure),
                None => Err(format!("impact {} has no force or speed logged", k + 1)),
            },
        }
    }
}

/// A time bucket's index with its lowest and highest point.
type Bucket = (i64, (f64, f64), (f64, f64));

/// Min and max of each time bucket, in time order; segments broken at non-finite values.
fn decimate(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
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

fn text_width<DB: DrawingBackend>(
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

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

fn fail<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// Draws a horizontal legend ending at `right` (px, centre height `y`); returns its left end.
fn draw_legend<DB: DrawingBackend>(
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
enum LegendMark {
    Line,
    Dashed,
    Dot,
    Band,
}

/// Space for the labels of the vertical axis and the margins, px (fixed, so that a time maps
/// to the same column in every panel and in the marker strip).
const Y_LABEL_AREA: i32 = 85;
const MARGIN_LEFT: i32 = 10;
const MARGIN_RIGHT: i32 = 25;
const MARKER_ROW: i32 = 20;
/// The most rows of marker labels above the panels.
const MAX_MARKER_ROWS: usize = 4;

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

fn to_pixel(t: f64, (t0, t1): (f64, f64), (left, right): (i32, i32)) -> i32 {
    let span = if t1 > t0 { t1 - t0 } else { 1.0 };
    left + ((t - t0) / span * f64::from(right - left)).round() as i32
}

fn draw_panels<DB: DrawingBackend>(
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

fn draw_panel<DB: DrawingBackend>(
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
fn without_sharp_turns<DB: DrawingBackend>(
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

fn degrees(v: f64) -> f64 {
    v.to_degrees()
}

fn free_flight(log: &RunLog, visit: usize) -> PanelFigure {
    let v = log.visits.get(visit);
    let (a, b) = v.map_or((0, 0), |v| v.states);
    let states = log.samples.get(a..b).unwrap_or_default();
    let x_range = span_of(states);
    let name = v.map_or("?", |v| v.name.as_str());
    let signal = |title: &str,
                  unit: &str,
                  measured: &dyn Fn(&Sample) -> f64,
                  reference: &dyn Fn(&Sample) -> f64,
                  symbol: &str,
                  span: f64| {
        Panel::new(
            title,
            unit,
            vec![
                Line::of(format!("{symbol} (measured)"), MEASURED, states, measured),
                Line::of(
                    format!("{symbol}* (reference)"),
                    REFERENCE,
                    states,
                    reference,
                )
                .dashed(),
            ],
        )
        .min_span(span)
    };
    let left = vec![
        signal(
            "horizontal position",
            "x, m",
            &|s| s.x,
            &|s| s.x_ref,
            "x",
            0.05,
        ),
        signal("height", "z, m", &|s| s.z, &|s| s.z_ref, "z", 0.05),
        signal(
            "pitch",
            "theta, deg",
            &|s| degrees(s.theta),
            &|s| degrees(s.theta_ref),
            "theta",
            1.0,
        ),
    ];
    let right = vec![
        Panel::length_error("error x - x*", "x~", states, |s| s.x_err),
        Panel::length_error("error z - z*", "z~", states, |s| s.z_err),
        Panel::error(
            "error theta - theta*",
            "theta~, deg",
            Line::of("", ERROR, states, |s| degrees(s.theta_err)),
        ),
    ];
    let markers = log.markers(false);
    let bands = log.contact_bands();
    let column = |panels| Column {
        x_range,
        x_label: "time, s".into(),
        panels,
        markers: markers.clone(),
        bands: bands.clone(),
        band_colour: CONTACT_BAND,
    };
    PanelFigure {
        title: log.title(&format!(
            "free-flight phase {name}, {:.2}-{:.2} s: references and tracking errors",
            x_range.0, x_range.1
        )),
        note: log.incomplete.clone(),
        band_legend: (!bands.is_empty()).then_some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![column(left), column(right)],
    }
}

fn span_of(states: &[Sample]) -> (f64, f64) {
    let first = states.first().map_or(0.0, |s| s.t);
    let last = states.last().map_or(1.0, |s| s.t);
    if last > first {
        (first, last)
    } else {
        (first - 0.5, first + 0.5)
    }
}

/// The states of the contact phases, from the first to the last.
fn contact_span(log: &RunLog) -> Option<(usize, usize)> {
    let first = log.visits.iter().find(|v| v.contact)?.states.0;
    let last = log.visits.iter().rev().find(|v| v.contact)?.states.1;
    Some((first, last))
}

fn contact(log: &RunLog) -> PanelFigure {
    let (a, b) = contact_span(log).unwrap_or((0, 0));
    let states = log.samples.get(a..b).unwrap_or_default();
    let x_range = span_of(states);
    let in_contact =
        |f: fn(&Sample) -> f64| move |s: &Sample| if s.contact { f(s) } else { f64::NAN };
    let left = vec![
        Panel::new(
            "height of the contact point P_V1",
            "beta, m",
            vec![
                Line::of("beta (true)", MEASURED, states, in_contact(|s| s.beta)),
                Line::of(
                    "beta* (reference)",
                    REFERENCE,
                    states,
                    in_contact(|s| s.beta_ref),
                )
                .dashed(),
            ],
        )
        .min_span(0.05),
        Panel::new(
            "pitch",
            "theta, deg",
            vec![
                Line::of(
                    "theta (measured)",
                    MEASURED,
                    states,
                    in_contact(|s| degrees(s.theta)),
                ),
                Line::of(
                    "theta* (reference)",
                    REFERENCE,
                    states,
                    in_contact(|s| degrees(s.theta_ref)),
                )
                .dashed(),
            ],
        )
        .min_span(1.0),
    ];
    let right = vec![
        Panel::length_error("error beta - beta*", "beta~", states, |s| {
            if s.contact { s.beta_err } else { f64::NAN }
        }),
        Panel::error(
            "error theta - theta*",
            "theta~, deg",
            Line::of("", ERROR, states, in_contact(|s| degrees(s.theta_err))),
        ),
    ];
    let markers = log.markers(true);
    let bands = log.contact_bands();
    let column = |panels| Column {
        x_range,
        x_label: "time, s".into(),
        panels,
        markers: markers.clone(),
        bands: bands.clone(),
        band_colour: CONTACT_BAND,
    };
    PanelFigure {
        title: log.title(&format!(
            "wall-contact (VI) phases, {:.2}-{:.2} s: references and tracking errors",
            x_range.0, x_range.1
        )),
        note: log.incomplete.clone(),
        band_legend: Some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![column(left), column(right)],
    }
}

fn inputs(log: &RunLog) -> PanelFigure {
    let states = log.samples.as_slice();
    let x_range = log.span();
    let mut thrust = vec![Line::of("u_M (applied)", MEASURED, states, |s| s.thrust)];
    let mut flap = vec![Line::of("u_F (applied)", MEASURED, states, |s| {
        degrees(s.flap)
    })];
    if let Some(p) = &log.params {
        thrust.push(Line::constant(
            format!("limits {:.1} and {:.2} N", p.thrust_min, p.thrust_max),
            LIMIT,
            p.thrust_min,
            x_range,
        ));
        thrust.push(Line::constant("", LIMIT, p.thrust_max, x_range));
        let limit = degrees(p.flap_max);
        flap.push(Line::constant(
            format!("limits +-{limit:.1} deg"),
            LIMIT,
            limit,
            x_range,
        ));
        flap.push(Line::constant("", LIMIT, -limit, x_range));
    }
    let mut forces = vec![Line::of("F_X (applied input)", FORCE, states, |s| s.f_x)];
    if log.rigid {
        forces.push(Line::of("N (wall's normal force)", NORMAL, states, |s| {
            s.normal_force
        }));
    }
    let mut force_panel = Panel::new(
        if log.rigid {
            "lateral force F_X and the wall's normal force N"
        } else {
            "lateral force F_X"
        },
        "force, N",
        forces,
    );
    force_panel.zero = true;
    let bands = log.contact_bands();
    PanelFigure {
        title: log.title("control inputs against their limits, and the lateral force"),
        note: log.incomplete.clone(),
        band_legend: (!bands.is_empty()).then_some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![Column {
            x_range,
            x_label: "time, s".into(),
            panels: vec![
                Panel::new("thrust u_M", "u_M, N", thrust),
                Panel::new("flap angle u_F", "u_F, deg", flap),
                force_panel,
            ],
            markers: log.markers(true),
            bands,
            band_colour: CONTACT_BAND,
        }],
    }
}

/// The impact window of the `k`-th impact; `None` without its force and speed or a scenario.
fn impact(log: &RunLog, k: usize) -> Option<PanelFigure> {
    let event = log.impacts().nth(k)?;
    let params = log.params.as_ref()?;
    let (force, speed) = (event.f_x?, event.contact_speed?);
    let window = params.impact_window;
    let threshold = dfmav_model::inelastic_threshold(params);
    // nu(t) of (12) over the window and a little after, in mm against ms.
    let end = 1.3 * window;
    let curve: Vec<(f64, f64)> = (0..=600)
        .map(|i| {
            let t = end * f64::from(i) / 600.0;
            (
                1e3 * t,
                1e3 * dfmav_model::deformation(params, force, speed, t),
            )
        })
        .collect();
    // The impact is inelastic when nu stays >= 0 over the window (SPEC 5.2): its lowest value
    // after the first peak (the wall springing back) decides.
    let peak = curve.iter().copied().fold(
        (0.0, f64::NEG_INFINITY),
        |a, p| if p.1 > a.1 { p } else { a },
    );
    let lowest = curve
        .iter()
        .filter(|p| p.0 >= peak.0 && p.0 <= 1e3 * window)
        .copied()
        .fold(peak, |a, p| if p.1 < a.1 { p } else { a });
    let mut nu = Panel::new(
        "compliance state nu of (12), F_X frozen at its impact value",
        "nu, mm",
        vec![Line {
            label: "nu".into(),
            colour: MEASURED,
            dashed: false,
            segments: vec![curve],
        }],
    );
    nu.zero = true;
    nu.dots.push(Dot {
        label: format!(
            "lowest after the peak {:.3} mm at {:.0} ms ({})",
            lowest.1,
            lowest.0,
            if lowest.1 < 0.0 {
                "< 0: elastic"
            } else if force >= 0.0 {
                ">= 0: inelastic"
            } else {
                "F_X < 0: elastic"
            }
        ),
        colour: if lowest.1 < 0.0 { IMPACT } else { FORCE },
        at: lowest,
    });
    // F_X / alpha_V_dot over the approach (the last second before the impact).
    let before: Vec<Sample> = log
        .samples
        .iter()
        .filter(|s| s.t >= event.t - 1.0 && s.t <= event.t)
        .copied()
        .collect();
    let ratio = |s: &Sample| {
        let state = State {
            x: s.x,
            xdot: s.xdot,
            z: s.z,
            zdot: 0.0,
            theta: s.theta,
            thetadot: s.thetadot,
        };
        let rate = state.contact_point_x_rate(params);
        if rate > 1e-3 { s.f_x / rate } else { f64::NAN }
    };
    let at_impact = if speed > 0.0 { force / speed } else { f64::NAN };
    let upper = threshold
        .map_or(5.0, |t| 2.5 * t)
        .max(1.3 * at_impact.abs());
    let mut ratio_lines = vec![Line::of("F_X / alpha_V_dot (log)", FORCE, &before, ratio)];
    let x_range = (event.t - 1.0, event.t + 0.05);
    if let Some(threshold) = threshold {
        ratio_lines.push(Line::constant(
            format!("inelastic above {threshold:.4} N s/m"),
            IMPACT,
            threshold,
            x_range,
        ));
    }
    let mut ratio_panel = Panel::new(
        "F_X / alpha_V_dot approaching the wall, against the threshold",
        "F_X / alpha_V_dot, N s/m",
        ratio_lines,
    );
    ratio_panel.y_limit = Some((0.0, upper));
    ratio_panel.zero = true;
    ratio_panel.dots.push(Dot {
        label: format!("at impact {at_impact:.3}"),
        colour: if event.name == "elastic" {
            IMPACT
        } else {
            FORCE
        },
        at: (event.t, at_impact),
    });
    let markers = log.markers(false);
    Some(PanelFigure {
        title: log.title(&format!(
            "impact {} at t = {:.3} s: {} (F_X = {force:.3} N, alpha_V_dot = {speed:.3} m/s)",
            k + 1,
            event.t,
            event.name
        )),
        note: log.incomplete.clone(),
        band_legend: Some(("impact window dT_i", WINDOW_BAND)),
        columns: vec![
            Column {
                x_range: (0.0, 1e3 * end),
                x_label: "time since contact, ms".into(),
                panels: vec![nu],
                markers: Vec::new(),
                bands: vec![(0.0, 1e3 * window)],
                band_colour: WINDOW_BAND,
            },
            Column {
                x_range,
                x_label: "time, s".into(),
                panels: vec![ratio_panel],
                markers,
                bands: Vec::new(),
                band_colour: CONTACT_BAND,
            },
        ],
    })
}

/// The x-z path (paper Fig. 4).
fn draw_path<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, log: &RunLog) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let Some(params) = log.params.as_ref() else {
        return Err("the scenario in the log's metadata cannot be rebuilt".into());
    };
    root.fill(&WHITE).map_err(fail)?;
    let (width, height) = root.dim_in_pixel();
    let (width, height) = (
        i32::try_from(width).unwrap_or(1400),
        i32::try_from(height).unwrap_or(1000),
    );
    root.draw(&Text::new(
        log.title("path in the x-z plane, with the vehicle's attitude"),
        (20, 22),
        font(24),
    ))
    .map_err(fail)?;
    if let Some(note) = &log.incomplete {
        root.draw(&Text::new(note.clone(), (20, 54), font(15).color(&FAULT)))
            .map_err(fail)?;
    }
    let wall = params.wall_position;
    draw_legend(
        root,
        &[
            ("free flight".into(), MEASURED, LegendMark::Line),
            ("wall contact".into(), CONTACT_PATH, LegendMark::Line),
            (format!("wall x = {wall:.2} m"), WALL_FILL, LegendMark::Band),
            ("attitude".into(), SKETCH, LegendMark::Line),
            ("at an impact".into(), IMPACT, LegendMark::Line),
        ],
        width - 25,
        34,
    )?;
    let header = 80;
    let reach = params.arm_length;
    let (mut x_low, mut x_high, mut z_low, mut z_high) =
        (wall, wall + 0.25, f64::INFINITY, f64::NEG_INFINITY);
    for s in &log.samples {
        if s.x.is_finite() && s.z.is_finite() {
            x_low = x_low.min(s.x - reach);
            x_high = x_high.max(s.x + reach);
            z_low = z_low.min(s.z - reach);
            z_high = z_high.max(s.z + reach);
        }
    }
    if !z_low.is_finite() {
        return Err("no finite state to draw".into());
    }
    // Equal scales on both axes: widen the shorter span to the plotting area's aspect.
    let (plot_w, plot_h) = (
        f64::from(width - 2 * 20 - Y_LABEL_AREA),
        f64::from(height - header - 20 - 60),
    );
    let (pad, title_room) = (0.2, 0.45);
    let (x_low, x_high) = (x_low - pad, x_high + pad);
    let (z_low, z_high) = (z_low - pad, z_high + pad + title_room);
    let scale = ((x_high - x_low) / plot_w).max((z_high - z_low) / plot_h);
    let (xc, zc) = (0.5 * (x_low + x_high), 0.5 * (z_low + z_high));
    let (x0, x1) = (xc - 0.5 * scale * plot_w, xc + 0.5 * scale * plot_w);
    let (z0, z1) = (zc - 0.5 * scale * plot_h, zc + 0.5 * scale * plot_h);
    let area = root.margin(header, 20, 20, 20);
    let mut chart = ChartBuilder::on(&area)
        .x_label_area_size(60)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, z0..z1)
        .map_err(fail)?;
    chart
        .draw_series([Rectangle::new([(wall, z0), (x1, z1)], WALL_FILL.filled())])
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("x, m")
        .y_desc("z, m")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(GRID)
        .max_light_lines(1)
        .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(fail)?;
    chart
        .draw_series(LineSeries::new(
            [(wall, z0), (wall, z1)],
            WALL.stroke_width(3),
        ))
        .map_err(fail)?;
    // The path, split where the mode changes, thinned to about a pixel.
    let mut segment: Vec<(f64, f64)> = Vec::new();
    let mut mode = log.samples.first().is_some_and(|s| s.contact);
    let mut segments = Vec::new();
    for s in &log.samples {
        if !(s.x.is_finite() && s.z.is_finite()) {
            continue;
        }
        if s.contact != mode {
            if let Some(&last) = segment.last() {
                segments.push((mode, std::mem::take(&mut segment)));
                segment.push(last);
            }
            mode = s.contact;
        }
        let far = segment
            .last()
            .is_none_or(|&(x, z)| (x - s.x).hypot(z - s.z) > scale);
        if far {
            segment.push((s.x, s.z));
        }
    }
    segments.push((mode, segment));
    // Sketches every half second where no other sketch is closer than the vehicle's width.
    let body = 2.0 * reach * params.arm_angle.cos();
    let mut sketched: Vec<(f64, f64)> = Vec::new();
    let mut next = f64::NEG_INFINITY;
    let mut regular = Vec::new();
    for s in &log.samples {
        if s.t + 1e-9 < next || !(s.x.is_finite() && s.z.is_finite() && s.theta.is_finite()) {
            continue;
        }
        next = s.t + 0.5;
        if sketched
            .iter()
            .all(|&(x, z)| (x - s.x).hypot(z - s.z) >= body)
        {
            sketched.push((s.x, s.z));
            regular.push(*s);
        }
    }
    for s in &regular {
        draw_vehicle(&mut chart, params, (s.x, s.z, s.theta), SKETCH, 1)?;
        chart
            .draw_series([Text::new(
                format!("{:.1} s", s.t),
                (s.x, s.z - 0.85 * reach),
                font(13)
                    .color(&SKETCH)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            )])
            .map_err(fail)?;
    }
    let mut labels = Vec::new();
    for (k, e) in log.impacts().enumerate() {
        let before = e.before.or_else(|| {
            log.samples
                .iter()
                .rev()
                .find(|s| s.t <= e.t)
                .map(|s| (s.x, s.z, s.theta))
        });
        if let Some(pose) = before {
            draw_vehicle(&mut chart, params, pose, IMPACT, 2)?;
            labels.push((
                pose,
                format!("impact {} ({}) at {:.2} s", k + 1, e.name, e.t),
            ));
        }
    }
    // The path over the sketches, so that the short stretch on the wall stays visible.
    for (contact, points) in &segments {
        let colour = if *contact { CONTACT_PATH } else { MEASURED };
        let pieces = without_sharp_turns(&chart, points);
        for piece in pieces {
            chart
                .draw_series(LineSeries::new(piece, colour.stroke_width(3)))
                .map_err(fail)?;
        }
    }
    // Impact labels stacked above the highest impact sketch, to the left of the wall.
    let top = labels
        .iter()
        .map(|((_, z, _), _)| *z)
        .fold(f64::NEG_INFINITY, f64::max);
    for (k, ((x, _, _), label)) in labels.iter().enumerate() {
        let z = top + 1.0 * reach + 22.0 * scale * k as f64;
        chart
            .draw_series([Text::new(
                label.clone(),
                (x.min(wall - 0.05), z),
                font(15)
                    .color(&IMPACT)
                    .pos(Pos::new(HPos::Right, VPos::Center)),
            )])
            .map_err(fail)?;
    }
    for (s, label) in [
        (log.samples.first(), "start"),
        (
            log.samples.last(),
            if log.incomplete.is_some() {
                "last state"
            } else {
                "end"
            },
        ),
    ] {
        if let Some(s) = s {
            chart
                .draw_series([Circle::new((s.x, s.z), 6, BLACK.filled())])
                .map_err(fail)?;
            // Left of the sketch drawn there, clear of its outline.
            chart
                .draw_series([Text::new(
                    label.to_owned(),
                    (s.x - 0.5 * body - 0.06, s.z),
                    font(15).pos(Pos::new(HPos::Right, VPos::Center)),
                )])
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// The vehicle at `(x, z, theta)`: the duct (contact points `P_V1`, `P_V2` at its lower
/// corners, arm `l_V` at `gamma_M` from the body axis) and `P_V1` as a dot.
fn draw_vehicle<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    params: &Params<f64>,
    (x, z, theta): (f64, f64, f64),
    colour: RGBColor,
    width: u32,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (c, s) = (
        params.arm_length * params.arm_angle.cos(),
        params.arm_length * params.arm_angle.sin(),
    );
    // Body frame to the plane, as in `alpha_V = x + l_V cos(theta + gamma_M)`,
    // `beta = z - l_V sin(theta + gamma_M)`.
    let (sin, cos) = theta.sin_cos();
    let place = |bx: f64, bz: f64| (x + bx * cos + bz * sin, z - bx * sin + bz * cos);
    let duct = [
        place(c, -s),
        place(c, 0.4 * s),
        place(-c, 0.4 * s),
        place(-c, -s),
        place(c, -s),
    ];
    chart
        .draw_series([PathElement::new(duct, colour.stroke_width(width))])
        .map_err(fail)?;
    chart
        .draw_series([Circle::new(place(c, -s), 3 + width, colour.filled())])
        .map_err(fail)?;
    Ok(())
}

/// The figures a log allows, with their file stems, and those it does not, with the reason.
fn plan(log: &RunLog) -> (Vec<(String, Kind)>, Vec<String>) {
    let mut figures = Vec::new();
    let mut missing = Vec::new();
    let stem = &log.stem;
    if log.samples.len() < 2 {
        missing.push("every figure: fewer than two states in /dfmav/state".to_owned());
        return (figures, missing);
    }
    let no_scenario = "the scenario in the log's metadata cannot be rebuilt";
    if log.params.is_some() {
        figures.push((format!("{stem}_path"), Kind::Path));
    } else {
        missing.push(format!("path: {no_scenario}"));
    }
    let mut ff = 0;
    for (k, v) in log.visits.iter().enumerate() {
        if !v.contact && v.states.1 > v.states.0 + 1 {
            ff += 1;
            let name: String = v
                .name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            figures.push((format!("{stem}_ff_{ff}_{name}"), Kind::FreeFlight(k)));
        }
    }
    if ff == 0 {
        missing.push("free-flight tracking: no free-flight phase in the log".into());
    }
    if contact_span(log).is_some() {
        figures.push((format!("{stem}_vi"), Kind::Contact));
    } else {
        missing.push("wall-contact tracking: no wall-contact (VI) phase in the log".into());
    }
    figures.push((format!("{stem}_inputs"), Kind::Inputs));
    let impacts = log.impacts().count();
    if impacts == 0 {
        missing.push("impact windows: no impact in the log".into());
    }
    for (k, e) in log.impacts().enumerate() {
        if log.params.is_none() {
            missing.push(format!("impact {}: {no_scenario}", k + 1));
        } else if e.f_x.is_none() || e.contact_speed.is_none() {
            missing.push(format!("impact {}: no force or speed logged", k + 1));
        } else {
            figures.push((format!("{stem}_impact_{}", k + 1), Kind::Impact(k)));
        }
    }
    (figures, missing)
}

/// Draws every figure `log` allows into `directory`; returns the files written and the figures
/// that could not be drawn, each with its reason.
///
/// # Errors
/// A log that cannot be read, an output that would overwrite an input or an existing file
/// (without `force`), or a figure that cannot be drawn or written.
pub fn run_figures(
    log: &Path,
    directory: &Path,
    force: bool,
) -> Result<(Vec<PathBuf>, Vec<String>), String> {
    register_font()?;
    let run = RunLog::read(log)?;
    let (figures, missing) = plan(&run);
    if figures.is_empty() {
        return Err(format!(
            "{}: nothing to draw ({})",
            log.display(),
            missing.join("; ")
        ));
    }
    let paths: Vec<(PathBuf, PathBuf)> = figures
        .iter()
        .map(|(stem, _)| {
            (
                directory.join(format!("{stem}.png")),
                directory.join(format!("{stem}.svg")),
            )
        })
        .collect();
    let outputs: Vec<&Path> = paths
        .iter()
        .flat_map(|(png, svg)| [png.as_path(), svg.as_path()])
        .collect();
    dfmav_sim::output::check_outputs(&[log], &outputs, force).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(directory)
        .map_err(|e| format!("cannot create {}: {e}", directory.display()))?;
    let mut written = Vec::new();
    for ((_, kind), (png, svg)) in figures.into_iter().zip(&paths) {
        let (png_bytes, svg_text) = render(&Drawing { log: &run, kind })?;
        written.push(write_file(png, &png_bytes, force)?);
        written.push(write_file(svg, svg_text.as_bytes(), force)?);
    }
    Ok((written, missing))
}

/// `dfmav plot RUN.mcap -o DIR [--force]`: prints each figure written, then on stderr the
/// figures the log does not allow; 0 when at least one figure was drawn, 2 otherwise.
#[must_use]
pub fn run_command(log: &Path, directory: &Path, force: bool) -> ExitCode {
    match run_figures(log, directory, force) {
        Ok((written, missing)) => {
            for path in written {
                println!("{}", path.display());
            }
            for reason in missing {
                eprintln!("not drawn: {reason}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            crate::cli::error(e);
            ExitCode::from(crate::cli::INVALID)
        }
    }
}
