//! `dfmav plot RESULTS.csv --x KEY --y KEY -o DIR`: the outcome map of a sweep over two of its
//! varied keys, as PNG and SVG, with the SPEC 5.2 boundary when asked (`--envelope SCENARIO`).

use crate::common::{CliError, CommandResult, Outcome as Ended};
use std::io::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::{Figure, register_font, tick, write_figure};

/// Width and height of an outcome map, px (the SVG uses the same units).
pub const FIGURE_SIZE: (u32, u32) = (1000, 750);

/// The outcome of one row, as the map colours it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    Docked,
    Rebounded,
    NoContact,
    Failed,
    NotRun,
}

impl Outcome {
    const ALL: [Self; 5] = [
        Self::Docked,
        Self::Rebounded,
        Self::NoContact,
        Self::Failed,
        Self::NotRun,
    ];

    fn label(self) -> &'static str {
        match self {
            Self::Docked => "docked on first contact",
            Self::Rebounded => "rebounded first (elastic)",
            Self::NoContact => "no contact",
            Self::Failed => "docked later, run failed",
            Self::NotRun => "invalid or error",
        }
    }

    fn colour(self) -> RGBColor {
        match self {
            Self::Docked => RGBColor(0x1a, 0x9e, 0x4a),
            Self::Rebounded => RGBColor(0xe0, 0x7b, 0x00),
            Self::NoContact => RGBColor(0x99, 0x99, 0x99),
            Self::Failed => RGBColor(0xc6, 0x1b, 0x1b),
            Self::NotRun => RGBColor(0x22, 0x22, 0x22),
        }
    }
}

/// One point of the map.
struct Point {
    x: f64,
    y: f64,
    outcome: Outcome,
}

/// What to draw.
pub struct OutcomeMap {
    /// The results CSV.
    pub results: PathBuf,
    /// The column on the horizontal axis.
    pub x: String,
    /// The column on the vertical axis.
    pub y: String,
    /// Only the rows whose column `.0` holds `.1` (`plan.builtin=robust`).
    pub filter: Option<(String, String)>,
    /// The horizontal axis's title with its unit (default: the column's name).
    pub x_label: Option<String>,
    /// The vertical axis's title with its unit (default: the column's name).
    pub y_label: Option<String>,
    /// Draw the SPEC 5.2 line `y = (threshold - lambda_x) x / M` of this scenario's vehicle
    /// (x the contact speed, y the push acceleration).
    pub envelope: Option<(f64, String)>,
}

fn read_points(map: &OutcomeMap) -> Result<Vec<Point>, String> {
    let file = map.results.display();
    let mut reader = csv::Reader::from_path(&map.results).map_err(|e| format!("{file}: {e}"))?;
    let header = reader
        .headers()
        .map_err(|e| format!("{file}: {e}"))?
        .clone();
    let column = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            format!(
                "{file}: no column `{name}`; the columns are {}",
                header.iter().collect::<Vec<_>>().join(", ")
            )
        })
    };
    let (x, y) = (column(&map.x)?, column(&map.y)?);
    let filter = match &map.filter {
        Some((key, value)) => Some((column(key)?, value.as_str())),
        None => None,
    };
    let (status, docked, first) = (
        column("status")?,
        column("docked_first_contact")?,
        column("first_contact")?,
    );
    let mut points = Vec::new();
    let mut left_out = 0_u64;
    for (n, record) in reader.records().enumerate() {
        let record = record.map_err(|e| format!("{file}: {e}"))?;
        if let Some((column, wanted)) = filter
            && record.get(column) != Some(wanted)
        {
            continue;
        }
        // `sweep` writes `inf` and `NaN` for values that are not finite: such a row has no
        // place on the map and is left out (and counted); text that is no number is an error.
        let value = |i: usize, name: &str| {
            let v = record
                .get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| format!("{file}: row {}: `{name}` is not a number", n + 1))?;
            if v.is_finite() && v.abs() > MAX_DRAWN {
                return Err(format!(
                    "{file}: row {}: `{name}` = {v} is too large to draw (at most {MAX_DRAWN:e} in magnitude)",
                    n + 1
                ));
            }
            Ok(v)
        };
        let outcome = match (record.get(status), record.get(docked), record.get(first)) {
            (Some("invalid" | "error"), _, _) => Outcome::NotRun,
            (_, Some("true"), _) => Outcome::Docked,
            (_, _, Some("elastic")) => Outcome::Rebounded,
            (_, _, Some("none")) => Outcome::NoContact,
            _ => Outcome::Failed,
        };
        let (px, py) = (value(x, &map.x)?, value(y, &map.y)?);
        if !(px.is_finite() && py.is_finite()) {
            left_out += 1;
            continue;
        }
        points.push(Point {
            x: px,
            y: py,
            outcome,
        });
    }
    if left_out > 0 {
        eprintln!(
            "note: {file}: {left_out} rows with a non-finite `{}` or `{}` are left out of the map",
            map.x, map.y
        );
    }
    if points.is_empty() {
        return Err(format!("{file}: no rows to plot (check --where)"));
    }
    Ok(points)
}

/// The largest magnitude an axis value may have: its padding and headroom then stay finite.
const MAX_DRAWN: f64 = 1e300;

fn padded(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let low = values.clone().fold(f64::INFINITY, f64::min);
    let high = values.fold(f64::NEG_INFINITY, f64::max);
    let pad = if high > low { 0.05 * (high - low) } else { 0.5 };
    (low - pad, high + pad)
}

struct MapFigure<'a> {
    map: &'a OutcomeMap,
    points: &'a [Point],
}

impl Figure for MapFigure<'_> {
    fn size(&self) -> (u32, u32) {
        FIGURE_SIZE
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.map, self.points)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    map: &OutcomeMap,
    points: &[Point],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(fail)?;
    let (x_low, x_high) = padded(points.iter().map(|p| p.x));
    let (y_low, y_high) = padded(points.iter().map(|p| p.y));
    // Headroom above the data for the legend, so it covers no marker.
    let y_high = y_high + 0.28 * (y_high - y_low);
    let title = match &map.filter {
        Some((k, v)) => format!(
            "Outcome of the first contact, {k} = {v} ({} runs)",
            points.len()
        ),
        None => format!("Outcome of the first contact ({} runs)", points.len()),
    };
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(80)
        .build_cartesian_2d(x_low..x_high, y_low..y_high)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(map.x_label.as_deref().unwrap_or(&map.x))
        .y_desc(map.y_label.as_deref().unwrap_or(&map.y))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(0xee, 0xee, 0xee))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(fail)?;
    // Each marker covers most of its grid cell on a regular grid.
    let count = |v: &dyn Fn(&Point) -> f64| {
        let mut values: Vec<f64> = points.iter().map(v).collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        values.len().max(1) as u32
    };
    let (nx, ny) = (count(&|p| p.x), count(&|p| p.y));
    let (w, h) = FIGURE_SIZE;
    let radius = ((w - 150) / nx).min((h - 180) / ny).clamp(10, 40) * 2 / 5;
    for outcome in Outcome::ALL {
        let colour = outcome.colour();
        let series: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.outcome == outcome)
            .map(|p| (p.x, p.y))
            .collect();
        if series.is_empty() {
            continue;
        }
        let size = i32::try_from(radius).unwrap_or(4);
        chart
            .draw_series(
                series
                    .iter()
                    .map(|&c| Circle::new(c, size, colour.filled())),
            )
            .map_err(fail)?
            .label(format!("{} ({})", outcome.label(), series.len()))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, colour.filled()));
    }
    if let Some((slope, label)) = &map.envelope {
        let line = [
            (x_low.max(0.0), slope * x_low.max(0.0)),
            (x_high, slope * x_high),
        ];
        chart
            .draw_series(LineSeries::new(line, BLUE.stroke_width(3)))
            .map_err(fail)?
            .label(label.clone())
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(fail)?;
    root.present().map_err(fail)
}

/// Draws the outcome map into `directory` as `outcome_<x>_<y>.png` and `.svg`; returns both paths.
///
/// # Errors
/// A CSV that cannot be read or lacks a column, or a figure that cannot be written.
pub fn outcome_map(
    map: &OutcomeMap,
    directory: &Path,
    force: bool,
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    let points = read_points(map)?;
    let selected = map
        .filter
        .as_ref()
        .map(|(k, v)| format!("_where_{k}_{v}"))
        .unwrap_or_default();
    let figure = MapFigure {
        map,
        points: &points,
    };
    write_figure(
        &figure,
        &format!("outcome_{}_{}{selected}", map.x, map.y),
        &map.results,
        directory,
        force,
    )
}

/// `dfmav plot RESULTS.csv --x KEY --y KEY [--x-label T] [--y-label T] -o DIR [--envelope
/// SCENARIO] [--force]`.
pub(super) fn outcome_command(
    input: &Path,
    (x, y): (Option<String>, Option<String>),
    (x_label, y_label): (Option<String>, Option<String>),
    filter: Option<&str>,
    envelope: Option<&Path>,
    directory: &Path,
    force: bool,
) -> CommandResult {
    let invalid = |message: String| Err(CliError::Invalid(message));
    let (Some(x), Some(y)) = (x, y) else {
        return invalid("an outcome map needs --x KEY and --y KEY (two columns of the CSV)".into());
    };
    let filter = match filter.map(|f| f.split_once('=')) {
        None => None,
        Some(Some((k, v))) => Some((k.to_owned(), v.to_owned())),
        Some(None) => {
            return invalid("--where: expected KEY=VALUE, e.g. plan.builtin=robust".into());
        }
    };
    let envelope = match envelope {
        None => None,
        Some(path) => match dfmav_scenario::load(path) {
            Ok(s) => {
                let p = s.config.truth;
                let Some(threshold) = dfmav_model::inelastic_threshold(&p) else {
                    return invalid(format!(
                        "{}: no inelastic threshold for this vehicle",
                        path.display()
                    ));
                };
                let slope = (threshold - p.ram_drag) / p.mass;
                Some((
                    slope,
                    format!("SPEC 5.2: F_X / alpha_V_dot = {threshold:.4} N s/m, y = {slope:.4} x"),
                ))
            }
            Err(e) => return invalid(e.to_string()),
        },
    };
    let map = OutcomeMap {
        results: input.to_path_buf(),
        x,
        y,
        x_label,
        y_label,
        filter,
        envelope,
    };
    match outcome_map(&map, directory, force) {
        Ok(paths) => {
            for path in paths {
                // A closed stdout (`| head`) is no reason to fail once the figures are written.
                drop(writeln!(std::io::stdout().lock(), "{}", path.display()));
            }
            Ok(Ended::Success)
        }
        Err(e) => invalid(e),
    }
}
