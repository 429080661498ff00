//! Running a scenario end to end: the simulation, its summary and its log, with outputs that
//! never destroy data ([`dfmav_log::output`]).

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use dfmav_log::output::{OutputError, PartialFile, check_outputs};
use dfmav_log::{LiveServer, LogInfo, LogRecorder, McapLog};
use dfmav_sim::{
    Both, NoRecorder, Outcome, Progress, Recorder, RemoteComputer, SimError, Simulation, Summary,
    SummaryBuilder,
};

use crate::{Scenario, ScenarioError};

/// Why a scenario could not be run (a plant failure, a controller fault or an interrupt is not
/// an error: it is in the report).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scenario is invalid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The simulation could not start, or a recorder (the log) failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The log would be larger than a log may be.
    #[error(
        "the log would hold {messages} `/dfmav/state` messages (about {megabytes} MB), more than the {limit} a log may hold: set `run.log_every` to {every} or more, shorten the run, or run without a log (--no-log)"
    )]
    LogTooLarge {
        /// State messages the run would log.
        messages: u64,
        /// The estimated size, MB.
        megabytes: u64,
        /// The limit.
        limit: u64,
        /// The smallest `run.log_every` that fits.
        every: u64,
    },
    /// An output file cannot be used (it would destroy data, or it cannot be claimed).
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// How to run a scenario.
#[derive(Default)]
pub struct RunOptions {
    /// The MCAP log to write, if any.
    pub log: Option<PathBuf>,
    /// Replace an existing log file (atomically) instead of refusing.
    pub force: bool,
    /// Stops the run at the next step once it holds a signal number ([`Simulation::with_stop`]).
    pub stop: Option<Arc<AtomicUsize>>,
    /// Called every few thousand steps with (simulated ns, total ns).
    pub progress: Option<Progress>,
    /// Serve the run live (the run is then paced to real time times the speed factor).
    pub live: Option<(LiveServer, f64)>,
    /// Drive a flight computer at the other end of a link instead of the in-process one
    /// (`dfmav run --hil`, `docs/hil.md`), already connected.
    pub remote: Option<Box<dyn RemoteComputer>>,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// The summary.
    pub summary: Summary,
    /// The run's outcome.
    pub outcome: Outcome,
    /// Where the log went (the requested file, or a `.failed.mcap` name), if logging.
    pub log: Option<PathBuf>,
}

/// A writer that keeps nothing (a live view without a log file).
#[derive(Debug, Default)]
pub struct Discard {
    position: u64,
    end: u64,
}

impl Write for Discard {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.position += data.len() as u64;
        self.end = self.end.max(self.position);
        Ok(data.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Discard {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.position = match to {
            SeekFrom::Start(p) => p,
            SeekFrom::End(d) => self.end.saturating_add_signed(d),
            SeekFrom::Current(d) => self.position.saturating_add_signed(d),
        };
        Ok(self.position)
    }
}

/// The `dfmav` metadata of a scenario's log.
#[must_use]
pub fn log_info(scenario: &Scenario) -> LogInfo {
    let spec = &scenario.spec;
    let stem = scenario.file.file_stem().map_or_else(
        || "scenario".to_owned(),
        |s| s.to_string_lossy().into_owned(),
    );
    LogInfo {
        name: spec.name.clone().unwrap_or(stem),
        file: scenario.file.display().to_string(),
        scenario: scenario.text.clone(),
        overrides: scenario
            .overrides
            .iter()
            .map(|o| o.argument.as_str())
            .collect::<Vec<_>>()
            .join("\n"),
        hash: scenario.hash(),
        fidelity: format!("{:?}", spec.run.fidelity).to_lowercase(),
        rebound: format!("{:?}", spec.run.rebound).to_lowercase(),
        duration: format!("{}", spec.run.duration),
    }
}

/// The logging thread of `scenario`'s run over `mcap`, serving `live` if given, its real-time
/// wait ended by `stop`.
fn spawn_log<W: Write + Seek + Send + 'static>(
    mcap: McapLog<W>,
    scenario: &Scenario,
    live: Option<(LiveServer, f64)>,
    stop: Option<&Arc<AtomicUsize>>,
) -> Result<LogRecorder<W>, RunError> {
    let log = LogRecorder::spawn(
        mcap,
        scenario.log,
        scenario.config.truth,
        scenario.phase_names.clone(),
        live,
    )?;
    Ok(match stop {
        Some(flag) => log.with_stop(Arc::clone(flag)),
        None => log,
    })
}

/// Most `/dfmav/state` messages one log may hold: 4 million (4 000 s at a 1 kHz tick, about
/// 1.4 GB uncompressed). A longer run logs with `run.log_every` > 1, or without a log.
pub const MAX_LOGGED_TICKS: u64 = 4_000_000;

/// Bytes a logged tick takes in an uncompressed log: the state message and its record, its
/// share of the decimated channels and of the indexes (a 3.9-million-tick run wrote 1.38 GB).
const BYTES_PER_LOGGED_TICK: u64 = 354;

/// Checks that the scenario's log stays within [`MAX_LOGGED_TICKS`].
///
/// # Errors
/// [`RunError::LogTooLarge`], saying which `run.log_every` would fit.
pub fn check_log_size(scenario: &Scenario) -> Result<(), RunError> {
    let config = &scenario.config;
    let ticks = u64::try_from(config.duration_nanos / config.tick_nanos.max(1)).unwrap_or(0) + 1;
    let every = u64::from(scenario.log.every.max(1));
    let messages = ticks.div_ceil(every);
    if messages <= MAX_LOGGED_TICKS {
        return Ok(());
    }
    Err(RunError::LogTooLarge {
        messages,
        megabytes: messages * BYTES_PER_LOGGED_TICK / 1_000_000,
        limit: MAX_LOGGED_TICKS,
        every: ticks.div_ceil(MAX_LOGGED_TICKS),
    })
}

/// Runs a scenario, logging to `log` if given (refusing to replace an existing file).
///
/// # Errors
/// As [`run_with`].
pub fn run(scenario: &Scenario, log: Option<&Path>) -> Result<RunReport, RunError> {
    run_with(
        scenario,
        RunOptions {
            log: log.map(Path::to_path_buf),
            ..RunOptions::default()
        },
    )
}

/// Runs a scenario with options.
///
/// The log is written to a temporary file beside `log` and claimed atomically when the run
/// ends: under its own name when the run succeeds (completed, no controller fault), under
/// `<stem>.failed[.n].mcap` when it fails or is interrupted. A failed run still finishes its
/// MCAP (everything up to the failure and the termination event). Nothing is left behind when
/// the log cannot be written.
///
/// # Errors
/// Configuration, output and log errors ([`check_log_size`] among them). A plant failure, a controller fault or an interrupt
/// is not an error: it is in the report.
pub fn run_with(scenario: &Scenario, options: RunOptions) -> Result<RunReport, RunError> {
    run_recorded(scenario, options, &mut NoRecorder)
}

/// [`run_with`], feeding `recorder` as well (every tick and event, in order, beside the summary
/// and the log): how the Python bindings collect a trajectory.
///
/// # Errors
/// As [`run_with`], and `recorder`'s errors.
pub fn run_recorded(
    scenario: &Scenario,
    options: RunOptions,
    recorder: &mut dyn Recorder,
) -> Result<RunReport, RunError> {
    let mut simulation = Simulation::new(scenario.config.clone())?;
    let stop = options.stop.clone();
    if let Some(stop) = options.stop {
        simulation = simulation.with_stop(stop);
    }
    if let Some(progress) = options.progress {
        simulation = simulation.with_progress(progress);
    }
    if let Some(remote) = options.remote {
        simulation = simulation.with_remote(remote);
    }
    let mut summary = SummaryBuilder::new(scenario.phase_names.clone());
    let params = scenario.config.truth;
    let info = log_info(scenario);
    let Some(output) = options.log else {
        let outcome = match options.live {
            Some(live) => {
                let mcap = McapLog::new(Discard::default(), &params, &info, None)?;
                let mut log = spawn_log(mcap, scenario, Some(live), stop.as_ref())?;
                let result = simulation.run(&mut Both(&mut Both(&mut summary, &mut log), recorder));
                log.finish()?;
                result?
            }
            None => simulation.run(&mut Both(&mut summary, recorder))?,
        };
        let mut summary = summary.finish(&outcome);
        summary.link = simulation.link_stats();
        return Ok(RunReport {
            summary,
            outcome,
            log: None,
        });
    };
    check_log_size(scenario)?;
    // The scenario's own file is an input: a log never lands on it, whatever `force` says
    // (the CLI checks this too; Python and other callers get it here).
    check_outputs(&[&scenario.file], &[&output], options.force)?;
    let (partial, file) = PartialFile::create(&output, options.force)?;
    let mcap = McapLog::new(
        BufWriter::with_capacity(64 << 10, file),
        &params,
        &info,
        scenario.log.compression.mcap(),
    )?;
    let mut log = spawn_log(mcap, scenario, options.live, stop.as_ref())?;
    let result = simulation.run(&mut Both(&mut Both(&mut summary, &mut log), recorder));
    // Any error below drops `partial`, which removes the temporary file.
    let writer = log.finish()?;
    let file: File = writer.into_inner().map_err(|e| SimError::Io {
        context: format!("cannot write {}", partial.path().display()),
        source: e.into_error(),
    })?;
    drop(file);
    let outcome = result?;
    let mut summary = summary.finish(&outcome);
    summary.link = simulation.link_stats();
    // A run cut short of its goal is not a failed one: its log keeps its name.
    let destination = if summary.succeeded() || summary.timed_out() {
        partial.commit()?
    } else {
        partial.commit_failed()?
    };
    Ok(RunReport {
        summary,
        outcome,
        log: Some(destination),
    })
}
