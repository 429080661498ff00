//! `dfmav plot`: figures as PNG and SVG, chosen by the input file. A sweep's results CSV gives
//! its outcome map over two columns ([`outcome`]); a run's MCAP log gives the run's figures in
//! the spirit of the paper's Figs. 4-8 ([`run`]).
//!
//! Text is drawn with the bundled DejaVu Sans (`assets/fonts`, Bitstream Vera licence), so the
//! figures render the same on a machine without system fonts. Figures are written through the
//! project's output rules (`dfmav_log::output`): never over an input, never over an existing
//! file without `--force`, and atomically.

pub mod outcome;
pub mod rate;
pub mod run;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter as _;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::common::{CliError, CommandResult};

pub use outcome::FIGURE_SIZE;
pub use rate::RATE_FIGURE_SIZE;
pub use run::RUN_FIGURE_SIZE;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn register_font() -> Result<(), String> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the bundled font cannot be loaded".to_owned())
}

/// A figure that draws itself on any plotters backend (the PNG and the SVG are the same drawing).
trait Figure {
    /// Width and height, px.
    fn size(&self) -> (u32, u32);

    /// Draws the figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static;
}

/// The figure as PNG bytes and SVG text.
fn render(figure: &impl Figure) -> Result<(Vec<u8>, String), String> {
    let (width, height) = figure.size();
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        figure.draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        figure.draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut png = Vec::new();
    {
        use image::ImageEncoder as _;
        use image::codecs::png::{CompressionType, FilterType, PngEncoder};
        PngEncoder::new_with_quality(&mut png, CompressionType::Best, FilterType::Adaptive)
            .write_image(&pixels, width, height, image::ExtendedColorType::Rgb8)
            .map_err(|e| format!("cannot encode the PNG: {e}"))?;
    }
    Ok((png, svg))
}

/// Writes one output file through a partial file, committed when complete.
fn write_file(path: &Path, bytes: &[u8], force: bool) -> Result<PathBuf, String> {
    use std::io::Write as _;
    let (partial, mut file) =
        dfmav_log::output::PartialFile::create(path, force).map_err(|e| e.to_string())?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .map_err(|e| format!("cannot write {}: {e}", partial.path().display()))?;
    drop(file);
    partial.commit().map_err(|e| e.to_string())
}

/// Writes `figure` as `<stem>.png` and `<stem>.svg` into `directory` (the stem's characters
/// other than ASCII letters, digits and `_` become `_`), after checking that neither output is
/// `input` or exists without `force`; returns both paths.
fn write_figure(
    figure: &impl Figure,
    stem: &str,
    input: &Path,
    directory: &Path,
    force: bool,
) -> Result<Vec<PathBuf>, String> {
    let stem: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let png = directory.join(format!("{stem}.png"));
    let svg = directory.join(format!("{stem}.svg"));
    dfmav_log::output::check_outputs(&[input], &[&png, &svg], force).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(directory)
        .map_err(|e| format!("cannot create {}: {e}", directory.display()))?;
    let (png_bytes, svg_text) = render(figure)?;
    let mut written = Vec::new();
    for (path, bytes) in [(&png, png_bytes.as_slice()), (&svg, svg_text.as_bytes())] {
        written.push(write_file(path, bytes, force)?);
    }
    Ok(written)
}

/// A tick label: plotters' own format, without the sign of a zero (`-0.0` -> `0.0`) that a
/// rounding error below the label's precision leaves.
fn tick(value: &f64) -> String {
    let label = RangedCoordf64::format(value);
    match label.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => label,
    }
}

/// What `dfmav plot` draws from which input (its command-line parser, and its library call).
#[derive(Debug, Default, clap::Args)]
pub struct PlotArgs {
    /// The results CSV of `dfmav sweep` (`.csv`) or the log of `dfmav run` (`.mcap`).
    pub input: PathBuf,
    /// The column on the horizontal axis (results CSV).
    #[arg(long)]
    pub x: Option<String>,
    /// The column on the vertical axis (results CSV).
    #[arg(long)]
    pub y: Option<String>,
    /// Instead of the outcome map: the success rate (status `ok`) against this key, in 8 bins
    /// with Wilson 95 % intervals (results CSV).
    #[arg(long, value_name = "KEY")]
    pub rate: Option<String>,
    /// With `--rate`: one line per value of this column (default: `plan.builtin` when the CSV
    /// has it).
    #[arg(long, value_name = "COLUMN")]
    pub by: Option<String>,
    /// The horizontal axis's title, with its unit (default: the column name).
    #[arg(long)]
    pub x_label: Option<String>,
    /// The vertical axis's title, with its unit (default: the column name).
    #[arg(long)]
    pub y_label: Option<String>,
    /// Only the rows whose column KEY holds VALUE (e.g. `plan.builtin=robust`).
    #[arg(long = "where", value_name = "KEY=VALUE")]
    pub filter: Option<String>,
    /// Draw the SPEC 5.2 docking boundary of this scenario's vehicle (x: contact speed,
    /// y: push acceleration).
    #[arg(long, value_name = "SCENARIO")]
    pub envelope: Option<PathBuf>,
    /// The folder to write the figures into.
    #[arg(short = 'o', long = "output", required = true)]
    pub output: PathBuf,
    /// Replace existing figures (atomically).
    #[arg(long)]
    pub force: bool,
}

/// `dfmav plot INPUT -o DIR`: the outcome map of a `.csv`, the run figures of a `.mcap`.
pub fn plot_command(args: &PlotArgs) -> CommandResult {
    let invalid = |message: String| Err(CliError::Invalid(message));
    match args.input.extension().and_then(|e| e.to_str()) {
        Some("csv") if args.rate.is_some() => {
            let map_only = [
                ("--x", args.x.is_some()),
                ("--y", args.y.is_some()),
                ("--y-label", args.y_label.is_some()),
                ("--where", args.filter.is_some()),
                ("--envelope", args.envelope.is_some()),
            ];
            if let Some((name, _)) = map_only.iter().find(|(_, given)| *given) {
                return invalid(format!(
                    "{}: {name} is for the outcome map, not for --rate (its axis title is \
                     --x-label)",
                    args.input.display()
                ));
            }
            rate::rate_command(
                &args.input,
                args.rate.clone().unwrap_or_default(),
                args.by.clone(),
                args.x_label.clone(),
                &args.output,
                args.force,
            )
        }
        Some("csv") if args.by.is_some() => invalid(format!(
            "{}: --by goes with --rate KEY",
            args.input.display()
        )),
        Some("csv") => outcome::outcome_command(
            &args.input,
            (args.x.clone(), args.y.clone()),
            (args.x_label.clone(), args.y_label.clone()),
            args.filter.as_deref(),
            args.envelope.as_deref(),
            &args.output,
            args.force,
        ),
        Some("mcap") => {
            let map_only = [
                ("--x", args.x.is_some()),
                ("--y", args.y.is_some()),
                ("--x-label", args.x_label.is_some()),
                ("--y-label", args.y_label.is_some()),
                ("--where", args.filter.is_some()),
                ("--envelope", args.envelope.is_some()),
                ("--rate", args.rate.is_some()),
                ("--by", args.by.is_some()),
            ];
            if let Some((name, _)) = map_only.iter().find(|(_, given)| *given) {
                return invalid(format!(
                    "{}: {name} is for the figures of a results CSV, not for a run's log",
                    args.input.display()
                ));
            }
            run::run_command(&args.input, &args.output, args.force)
        }
        _ => invalid(format!(
            "{}: expected a sweep's results CSV (.csv) or a run's MCAP log (.mcap)",
            args.input.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn tick_labels_of_zero_have_no_sign() {
        assert_eq!(tick(&-1e-17), "0.0");
        assert_eq!(tick(&-0.0), "0.0");
        assert_eq!(tick(&-0.5), "-0.5");
        assert_eq!(tick(&2.0), "2.0");
    }
}
