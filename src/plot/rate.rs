//! `dfmav plot RESULTS.csv --rate KEY [--by COLUMN] -o DIR`: a sweep's success rate (status
//! `ok`: the goal reached) against one of its varied keys, in equal-width bins, with the Wilson
//! 95 % interval of each bin, one line per value of `--by` (by default `plan.builtin` when the
//! CSV has it).

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::common::{CliError, CommandResult, Outcome as Ended};

use super::{Figure, register_font, tick, write_figure};

/// Width and height of a rate figure, px (the SVG uses the same units).
pub const RATE_FIGURE_SIZE: (u32, u32) = (1000, 650);

/// Bins along the key.
pub const RATE_BINS: usize = 8;

/// Colours of the lines, in the order of the `--by` values.
const COLOURS: [RGBColor; 6] = [
    RGBColor(0x1f, 0x5f, 0xbf),
    RGBColor(0xd9, 0x5f, 0x02),
    RGBColor(0x1a, 0x9e, 0x4a),
    RGBColor(0x75, 0x70, 0xb3),
    RGBColor(0xc6, 0x1b, 0x1b),
    RGBColor(0x66, 0x66, 0x66),
];

/// The most lines a figure draws (distinct `--by` values).
const MAX_LINES: usize = COLOURS.len();

/// One line: per bin, runs and successes.
struct Line {
    label: String,
    bins: [(u64, u64); RATE_BINS],
}

/// What to draw.
pub struct RateFigure {
    /// The results CSV.
    pub results: PathBuf,
    /// The key on the horizontal axis.
    pub key: String,
    /// The column that splits the runs into lines (`None`: one line).
    pub by: Option<String>,
    /// The horizontal axis's title with its unit.
    pub label: Option<String>,
}

/// The Wilson 95 % interval of `ok` of `n` (the sweep summary's, [`dfmav_sweep::Rate`]).
fn wilson(ok: u64, n: u64) -> (f64, f64) {
    dfmav_sweep::Rate {
        successes: ok,
        trials: n,
    }
    .wilson()
    .unwrap_or((0.0, 1.0))
}

fn read(figure: &RateFigure) -> Result<((f64, f64), Vec<Line>), String> {
    let file = figure.results.display();
    let mut reader = csv::Reader::from_path(&figure.results).map_err(|e| format!("{file}: {e}"))?;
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
    let key = column(&figure.key)?;
    let status = column("status")?;
    let by = match &figure.by {
        Some(name) => Some(column(name)?),
        None => None,
    };
    let mut rows = Vec::new();
    let mut left_out = 0_u64;
    for (n, record) in reader.records().enumerate() {
        let record = record.map_err(|e| format!("{file}: {e}"))?;
        let value = record
            .get(key)
            .and_then(|v| v.parse::<f64>().ok())
            .ok_or_else(|| format!("{file}: row {}: `{}` is not a number", n + 1, figure.key))?;
        // `sweep` writes `inf` and `NaN` for values that are not finite: left out and counted.
        if !value.is_finite() {
            left_out += 1;
            continue;
        }
        let group = by
            .and_then(|i| record.get(i))
            .unwrap_or("all runs")
            .to_owned();
        rows.push((value, group, record.get(status) == Some("ok")));
    }
    if left_out > 0 {
        eprintln!(
            "note: {file}: {left_out} rows with a non-finite `{}` are left out",
            figure.key
        );
    }
    if rows.is_empty() {
        return Err(format!("{file}: no rows to plot"));
    }
    let low = rows.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
    let high = rows.iter().map(|r| r.0).fold(f64::NEG_INFINITY, f64::max);
    if high - low > 1e300 {
        return Err(format!("{file}: `{}` spans too wide a range", figure.key));
    }
    let width = if high > low {
        (high - low) / RATE_BINS as f64
    } else {
        1.0
    };
    let mut lines: BTreeMap<String, [(u64, u64); RATE_BINS]> = BTreeMap::new();
    for (value, group, ok) in rows {
        if !lines.contains_key(&group) && lines.len() == MAX_LINES {
            return Err(format!(
                "{file}: more than {MAX_LINES} values of `{}`; narrow it with a sweep of fewer",
                figure.by.as_deref().unwrap_or("")
            ));
        }
        let bins = lines.entry(group).or_insert([(0, 0); RATE_BINS]);
        // `as` saturates: a value at `high` falls into the last bin.
        let bin = (((value - low) / width) as usize).min(RATE_BINS - 1);
        if let Some(b) = bins.get_mut(bin) {
            b.0 += 1;
            b.1 += u64::from(ok);
        }
    }
    let lines = lines
        .into_iter()
        .map(|(label, bins)| Line { label, bins })
        .collect();
    Ok(((low, low + width * RATE_BINS as f64), lines))
}

struct Drawing<'a> {
    figure: &'a RateFigure,
    range: (f64, f64),
    lines: &'a [Line],
}

impl Figure for Drawing<'_> {
    fn size(&self) -> (u32, u32) {
        RATE_FIGURE_SIZE
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(fail)?;
        let (low, high) = self.range;
        let width = (high - low) / RATE_BINS as f64;
        let runs: u64 = self
            .lines
            .iter()
            .flat_map(|l| l.bins.iter().map(|b| b.0))
            .sum();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Goal reached against {} ({runs} runs)", self.figure.key),
                ("sans-serif", 24),
            )
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(low..high, 0.0..1.12)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(self.figure.label.as_deref().unwrap_or(&self.figure.key))
            .y_desc("goal reached (Wilson 95 %)")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .x_label_formatter(&tick)
            .y_label_formatter(&|v| format!("{:.0} %", v * 100.0))
            .draw()
            .map_err(fail)?;
        let count = self.lines.len().max(1) as f64;
        for (k, (line, colour)) in self.lines.iter().zip(COLOURS).enumerate() {
            // Lines side by side inside each bin, so that the intervals do not hide each other.
            let offset = width * (0.3 + 0.4 * (k as f64 + 0.5) / count);
            let points: Vec<(f64, f64, (f64, f64))> = line
                .bins
                .iter()
                .enumerate()
                .filter(|(_, b)| b.0 > 0)
                .map(|(i, b)| {
                    let x = low + width * i as f64 + offset;
                    (x, b.1 as f64 / b.0 as f64, wilson(b.1, b.0))
                })
                .collect();
            let total: (u64, u64) = line.bins.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(2),
                ))
                .map_err(fail)?
                .label(format!(
                    "{}: {} / {} = {:.1} %",
                    line.label,
                    total.1,
                    total.0,
                    100.0 * total.1 as f64 / total.0.max(1) as f64
                ))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|p| {
                    PathElement::new([(p.0, p.2.0), (p.0, p.2.1)], colour.stroke_width(2))
                }))
                .map_err(fail)?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|p| Circle::new((p.0, p.1), 5, colour.filled())),
                )
                .map_err(fail)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(fail)?;
        root.present().map_err(fail)
    }
}

/// Draws the rate figure into `directory` as `rate_<key>[_by_<column>].png` and `.svg`.
///
/// # Errors
/// A CSV that cannot be read, lacks a column or holds a key value that is not a finite number,
/// or a figure that cannot be written.
pub fn rate_figure(
    figure: &RateFigure,
    directory: &Path,
    force: bool,
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    let (range, lines) = read(figure)?;
    let by = figure
        .by
        .as_ref()
        .map(|b| format!("_by_{b}"))
        .unwrap_or_default();
    let drawing = Drawing {
        figure,
        range,
        lines: &lines,
    };
    write_figure(
        &drawing,
        &format!("rate_{}{by}", figure.key),
        &figure.results,
        directory,
        force,
    )
}

/// `dfmav plot RESULTS.csv --rate KEY [--by COLUMN] [--x-label T] -o DIR [--force]`.
pub(super) fn rate_command(
    input: &Path,
    key: String,
    by: Option<String>,
    label: Option<String>,
    directory: &Path,
    force: bool,
) -> CommandResult {
    // By the plan when the sweep varied it and no other column is asked for.
    let by = match by {
        Some(by) => Some(by),
        None => csv::Reader::from_path(input)
            .ok()
            .and_then(|mut r| r.headers().ok().cloned())
            .filter(|h| h.iter().any(|c| c == "plan.builtin"))
            .map(|_| "plan.builtin".to_owned()),
    };
    let figure = RateFigure {
        results: input.to_path_buf(),
        key,
        by,
        label,
    };
    match rate_figure(&figure, directory, force) {
        Ok(paths) => {
            for path in paths {
                // A closed stdout (`| head`) is no reason to fail once the figures are written.
                drop(writeln!(std::io::stdout().lock(), "{}", path.display()));
            }
            Ok(Ended::Success)
        }
        Err(e) => Err(CliError::Invalid(e)),
    }
}
