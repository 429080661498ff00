#![doc = include_str!("../README.md")]

mod check;
mod convert;
pub mod error;
mod locate;
mod logged;
mod overrides;
mod plan;
pub mod ranges;
pub mod run;
pub mod spec;

use std::io::Read as _;
use std::path::{Path, PathBuf};

use serde::Deserialize as _;
use toml::de::DeTable;

use self::check::Checker;
pub use self::convert::Timing;
pub use self::error::{Origin, ScenarioError};
use self::locate::Locator;
pub use self::logged::{review, scenario_of};
pub use self::overrides::{Override, OverrideError, PathPart};
use self::ranges::MAX_FILE_BYTES;
pub use self::run::{RunError, RunOptions, RunReport, run, run_recorded, run_with};
pub use self::spec::*;
pub use dfmav_log::LogSettings;
use dfmav_sim::SimConfig;

/// A parsed, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    /// Its text, as in the file (stored in the log's metadata).
    pub text: String,
    /// The overrides applied on top of the text.
    pub overrides: Vec<Override>,
    /// The typed contents after defaults and overrides.
    pub spec: ScenarioSpec,
    /// The phase names, by index.
    pub phase_names: Vec<String>,
    /// The run configuration.
    pub config: SimConfig,
    /// What the log keeps.
    pub log: LogSettings,
}

impl Scenario {
    /// A stable 64-bit FNV-1a hash of the text and the overrides, as 16 hex digits: two runs
    /// with the same hash ran the same scenario.
    #[must_use]
    pub fn hash(&self) -> String {
        let mut hash = dfmav_link::Fnv1a::new();
        hash.bytes(self.text.as_bytes());
        for o in &self.overrides {
            hash.bytes(b"\n--set ");
            hash.bytes(o.argument.as_bytes());
        }
        format!("{:016x}", hash.finish())
    }

    /// The same scenario with more overrides, validated again.
    ///
    /// # Errors
    /// As [`parse_with`].
    pub fn with_overrides(&self, more: &[Override]) -> Result<Self, ScenarioError> {
        let mut all = self.overrides.clone();
        all.extend_from_slice(more);
        parse_with(&self.text, &self.file, &all)
    }
}

/// Reads and parses a scenario file.
///
/// # Errors
/// The file cannot be read, or the contents are invalid ([`parse`]).
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    load_with(path, &[])
}

/// Reads a scenario file and applies overrides ([`parse_with`]).
///
/// # Errors
/// The file cannot be read (or is larger than 16 MiB, or is not UTF-8: the message gives the
/// byte offset), or the contents are invalid.
pub fn load_with(path: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    let fail = |line: usize, column: usize, message: String| {
        ScenarioError::new(
            path.to_path_buf(),
            Origin::File { line, column },
            "",
            &message,
        )
    };
    // A FIFO or a device would block or never end: only regular files are read.
    let metadata =
        std::fs::metadata(path).map_err(|e| fail(0, 0, format!("cannot read the file: {e}")))?;
    if !metadata.is_file() {
        return Err(fail(
            0,
            0,
            "not a regular file (a directory, FIFO or device): a scenario is a TOML file".into(),
        ));
    }
    let file =
        std::fs::File::open(path).map_err(|e| fail(0, 0, format!("cannot read the file: {e}")))?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(0, 0, format!("cannot read the file: {e}")))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(fail(
            0,
            0,
            format!(
                "the file is larger than {} MiB: not a scenario",
                MAX_FILE_BYTES >> 20
            ),
        ));
    }
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => {
            let offset = e.utf8_error().valid_up_to();
            let valid = std::str::from_utf8(&e.as_bytes()[..offset]).unwrap_or("");
            let (line, column) = locate::line_column(valid, offset);
            return Err(fail(
                line,
                column,
                format!("the file is not valid UTF-8: invalid byte at offset {offset}"),
            ));
        }
    };
    parse_with(&text, path, overrides)
}

/// Parses and validates scenario text; `file` is used in messages.
///
/// # Errors
/// The first problem, with its line, column and key path.
pub fn parse(text: &str, file: &Path) -> Result<Scenario, ScenarioError> {
    parse_with(text, file, &[])
}

/// Parses scenario text, applies `overrides` in order (a later one wins), and validates the
/// result. A problem in the file is reported at its line; a problem an override causes names
/// the `--set` argument.
///
/// # Errors
/// The first problem.
pub fn parse_with(
    text: &str,
    file: &Path,
    overrides: &[Override],
) -> Result<Scenario, ScenarioError> {
    let bare = Locator::bare(text, file);
    let document = DeTable::parse(text).map_err(|e| bare.toml_error(&e))?;
    let locate = Locator {
        table: Some(document.get_ref()),
        overrides,
        ..bare
    };
    // A key that moved is named with its new place before serde calls it unknown.
    for (old, new) in MOVED_KEYS {
        let message = || moved_message(old, new);
        if locate.in_file(old) {
            return Err(locate.at_key(old, &message()));
        }
        if let Some(o) = overrides.iter().find(|o| o.key == old) {
            return Err(ScenarioError::new(
                file.to_path_buf(),
                Origin::Override(o.argument.clone()),
                &o.key,
                &message(),
            ));
        }
    }
    // The file alone must be a valid scenario document (its errors have places).
    let mut spec: ScenarioSpec = toml::from_str(text).map_err(|e| locate.toml_error(&e))?;
    if !overrides.is_empty() {
        let mut merged: toml::Table = toml::from_str(text).map_err(|e| locate.toml_error(&e))?;
        for o in overrides {
            let blame = |message: String| {
                ScenarioError::new(
                    file.to_path_buf(),
                    Origin::Override(o.argument.clone()),
                    &o.key,
                    &message,
                )
            };
            o.apply(&mut merged).map_err(|e| blame(e.message))?;
            // Deserialise after each override, so a bad one is named.
            spec = ScenarioSpec::deserialize(merged.clone())
                .map_err(|e| blame(e.message().trim().to_owned()))?;
        }
    }
    let c = Checker { locate };
    build(text, file, overrides, spec, &c)
}

/// Keys of earlier versions and where their values live now: the controller's values moved
/// out of `[vehicle]`, which holds the plant's truth alone (SPEC 13).
pub const MOVED_KEYS: [(&str, &str); 5] = [
    ("vehicle.ram_drag_nominal", "nominal.ram_drag"),
    ("vehicle.wall_friction_nominal", "nominal.wall_friction"),
    ("vehicle.wall_nominal", "nominal.wall_position"),
    ("vehicle.wall_lower", "uncertainty.wall_lower"),
    ("vehicle.wall_upper", "uncertainty.wall_upper"),
];

fn moved_message(old: &str, new: &str) -> String {
    let table = new.split('.').next().unwrap_or_default();
    format!(
        "`{old}` has moved to `{new}`: `[vehicle]` holds the plant's true values, `[{table}]` what the controller is told (a nominal value left out is the true one)"
    )
}

/// Longest `name`, bytes (it is printed and stored in the log).
pub const MAX_NAME_LEN: usize = 200;
/// Longest `description`, bytes.
pub const MAX_DESCRIPTION_LEN: usize = 10_000;
/// Longest phase name, bytes (the supervisor status carries it).
pub const MAX_PHASE_NAME_LEN: usize = 64;

fn build(
    text: &str,
    file: &Path,
    overrides: &[Override],
    spec: ScenarioSpec,
    c: &Checker<'_>,
) -> Result<Scenario, ScenarioError> {
    for (key, value, max) in [
        ("name", &spec.name, MAX_NAME_LEN),
        ("description", &spec.description, MAX_DESCRIPTION_LEN),
    ] {
        if let Some(text) = value
            && text.len() > max
        {
            return Err(c.error(
                key,
                format!("expected at most {max} bytes, found {}", text.len()),
            ));
        }
    }
    let (timing, mut log) = spec.run.convert(c)?;
    let (truth, nominal) = convert::convert_params(&spec.vehicle, &spec.nominal, c)?;
    let intervals = spec.uncertainty.convert(&nominal, c)?;
    let initial = spec.initial.convert(&truth, c)?;
    let free_flight = spec.controller.free_flight.convert(c)?;
    let contact = spec.controller.contact.convert(&nominal, c)?;
    let limits = spec.controller.limits.convert(c)?;
    convert::check_sensors(&spec.sensors, c)?;
    let fix_schedule = convert::check_fix_schedule(&spec.sensors, timing.tick_nanos, c)?;
    let estimator = match fix_schedule {
        Some(schedule) => Some(spec.controller.estimator.convert(schedule, c)?),
        None => None,
    };
    log.estimate = estimator.is_some();
    let latency_ticks =
        convert::compensated_latency(spec.controller.latency_ticks, &spec.sensors, c)?;
    convert::check_actuators(&spec.actuators, c)?;
    convert::check_wind(&spec.wind, c)?;
    let zeno = spec.impact.convert(c)?;
    // A file without a `[plan]` table flies the paper's plan, unless an override gives a
    // plan (a built-in one or phases).
    let plan_spec =
        if spec.plan.builtin.is_none() && spec.plan.phase.is_empty() && !c.locate.in_file("plan") {
            PlanSpec {
                builtin: Some("paper".to_owned()),
                ..spec.plan.clone()
            }
        } else {
            spec.plan.clone()
        };
    let (plan, phase_names) = plan_spec.convert(&nominal, &intervals, c)?;
    let config = SimConfig {
        truth,
        nominal,
        intervals,
        fidelity: spec.run.fidelity,
        rebound: spec.run.rebound,
        zeno,
        step_nanos: timing.step_nanos,
        tick_nanos: timing.tick_nanos,
        duration_nanos: timing.duration_nanos,
        initial,
        seed: spec.run.seed,
        free_flight,
        contact,
        limits,
        latency_ticks,
        estimator,
        plan,
        controller_precision: spec.run.controller_precision,
        sensors: spec.sensors,
        actuators: spec.actuators,
        wind: spec.wind.clone(),
    };
    Ok(Scenario {
        file: file.to_path_buf(),
        text: text.to_owned(),
        overrides: overrides.to_vec(),
        spec,
        phase_names,
        config,
        log,
    })
}

#[cfg(test)]
mod tests;
