//! `dfmav plot RUN.mcap -o DIR`: the figures of one run, in the spirit of the paper's Figs. 4-8.
//!
//! - `<log>_path`: the x-z path with the wall and sketches of the vehicle at regular intervals
//!   and at every impact, and a zoomed inset of the wall region with the vehicle at each event
//!   and phase start there (Fig. 4);
//! - `<log>_ff_<k>_<phase>`: each free-flight phase visit, `x*`, `z*`, `theta*` against the
//!   true values with the tracking errors (Figs. 5 and 8);
//! - `<log>_vi`: the wall-contact phases, `beta*`, `theta*` against the true values with the
//!   errors, the height rate with the slide's speed, and the forces (Fig. 6);
//! - `<log>_inputs`: `u_M` and `u_F`, commanded and applied, against their limits, and `F_X`
//!   with the wall's force (`F_X + d_x`, or `N` in `rigid` fidelity) (Fig. 7);
//! - `<log>_impact_<k>`: each impact's window, the compliance state `nu` of (12) and
//!   `F_X / alpha_V_dot` against the inelastic threshold (SPEC 5.2);
//! - `<log>_zoom_impact_<k>`, `<log>_zoom_release_<k>`: every state in a short window around
//!   each impact and each release (with the rotation before it), the contact point, speed and
//!   pitch beside the inputs and forces;
//! - `<log>_estimate` (a run whose computer estimates its state, `[sensors] kind = "imu"`): the
//!   estimate's errors against the true state with the filter's +-3 sigma, the fixes'
//!   innovations, the biases and the wall the computer uses.
//!
//! The log is read by its embedded schemas through [`dfmav_log::review::read_log`], the reader
//! of `dfmav info`, so failed, interrupted, cut and recovered logs give every figure their
//! messages allow; the command names the figures it could not draw and why.

mod estimate;
mod figures;
mod inset;
mod log;
mod panels;
mod path;
mod zoom;

use std::io::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, register_font, render, tick, write_file};
use crate::common::{CliError, CommandResult, Outcome};
use estimate::estimate;
use figures::{contact, contact_span, free_flight, impact, inputs};
use log::RunLog;
use panels::draw_panels;
use path::draw_path;
use zoom::{Zoom, zoom, zoom_windows};

/// A vertical marker with its label in the strip above the panels.
#[derive(Clone, Debug)]
pub(super) struct Marker {
    pub(super) t: f64,
    pub(super) label: String,
    pub(super) colour: RGBColor,
    /// Drawn dotted and light (phase starts), not dashed (events).
    pub(super) faint: bool,
}

/// Width and height of every run figure, px (the SVG uses the same units).
pub const RUN_FIGURE_SIZE: (u32, u32) = (1400, 1000);

const MEASURED: RGBColor = RGBColor(0x1f, 0x5f, 0xbf);
const COMMAND: RGBColor = RGBColor(0x00, 0xb4, 0xc8);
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

/// The figures a log gives.
enum Kind {
    Path,
    FreeFlight(usize),
    Contact,
    Inputs,
    Impact(usize),
    Zoom(Zoom),
    Estimate,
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
        match &self.kind {
            Kind::Path => draw_path(root, self.log),
            Kind::FreeFlight(visit) => draw_panels(root, &free_flight(self.log, *visit)),
            Kind::Contact => draw_panels(root, &contact(self.log)),
            Kind::Inputs => draw_panels(root, &inputs(self.log)),
            Kind::Impact(k) => match impact(self.log, *k) {
                Some(figure) => draw_panels(root, &figure),
                None => Err(format!("impact {} has no force or speed logged", k + 1)),
            },
            Kind::Zoom(window) => draw_panels(root, &zoom(self.log, window)),
            Kind::Estimate => match estimate(self.log) {
                Some(figure) => draw_panels(root, &figure),
                None => Err("no valid estimate beside a state in /dfmav/estimate".to_owned()),
            },
        }
    }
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
    if log.releases().next().is_none() {
        missing.push("release window: no release in the log".into());
    }
    for window in zoom_windows(log) {
        figures.push((format!("{stem}_{}", window.suffix), Kind::Zoom(window)));
    }
    // A run whose computer estimates its state (`[sensors] kind = "imu"`).
    if !log.estimates.is_empty() {
        figures.push((format!("{stem}_estimate"), Kind::Estimate));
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
    dfmav_log::output::check_outputs(&[log], &outputs, force).map_err(|e| e.to_string())?;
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
pub fn run_command(log: &Path, directory: &Path, force: bool) -> CommandResult {
    match run_figures(log, directory, force) {
        Ok((written, missing)) => {
            for path in written {
                // A closed stdout (`| head`) is no reason to fail once the figures are written.
                drop(writeln!(std::io::stdout().lock(), "{}", path.display()));
            }
            for reason in missing {
                eprintln!("not drawn: {reason}");
            }
            Ok(Outcome::Success)
        }
        Err(e) => Err(CliError::Invalid(e)),
    }
}
