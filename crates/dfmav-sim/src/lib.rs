//! The dfmav simulator: the hybrid plant of a ducted-fan MAV docking with a wall, integrated by
//! fixed-step RK4 with impacts located inside the step, run around the real `dfmav-control`
//! flight computer through sensor and actuator models, configured by scenario files and logged
//! to MCAP for Foxglove.
//!
//! ```no_run
//! let scenario = dfmav_sim::scenario::load("scenarios/paper_dock_undock.toml".as_ref()).unwrap();
//! let report = dfmav_sim::run(&scenario, None).unwrap();
//! print!("{}", report.summary.timeline());
//! ```

pub mod hil;
pub mod integrator;
pub mod log;
pub mod plant;
pub mod rng;
pub mod scenario;
pub mod sim;
pub mod summary;

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

pub use scenario::{Scenario, ScenarioError};
pub use sim::{Outcome, Recorder, SimConfig, SimEvent, Simulation, Termination};
pub use summary::{Summary, SummaryBuilder};

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario is invalid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The flight computer rejected the configuration.
    #[error("configuration rejected by the flight computer: {0}")]
    Config(String),
    /// Writing the log failed.
    #[error("log: {0}")]
    Log(String),
    /// A file operation failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        source: std::io::Error,
    },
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

/// Runs a scenario, logging to `log` if given.
///
/// The log is written to a temporary file beside `log` and renamed into place when the run
/// succeeds (completed, no controller fault). A run that fails part-way still finishes its MCAP
/// (everything up to the failure and the termination event) and stores it under
/// `<stem>.failed.mcap`, never over an existing file.
///
/// # Errors
/// Configuration and log errors. A plant failure or a controller fault is not an error: it is
/// in the report.
pub fn run(scenario: &Scenario, log: Option<&Path>) -> Result<RunReport, SimError> {
    let mut simulation = Simulation::new(scenario.config.clone())?;
    let mut summary = SummaryBuilder::new(scenario.phase_names.clone());
    let Some(output) = log else {
        let outcome = simulation.run(&mut summary)?;
        return Ok(RunReport {
            summary: summary.finish(&outcome),
            outcome,
            log: None,
        });
    };
    let target = log::LogTarget::new(output);
    let mut mcap = log::BackgroundLog::spawn(log::McapLog::<BufWriter<File>>::create(
        &target,
        scenario.config.params,
        scenario.phase_names.clone(),
        &scenario.text,
        scenario.log_every,
        scenario.scene_every,
    )?)?;
    let result = simulation.run(&mut sim::Both(&mut summary, &mut mcap));
    let finished = mcap.finish();
    let place = |to: &Path| {
        std::fs::rename(&target.partial, to).map_err(|source| SimError::Io {
            context: format!("cannot move the log to {}", to.display()),
            source,
        })
    };
    match (result, finished) {
        (Ok(outcome), Ok(_)) => {
            let summary = summary.finish(&outcome);
            let destination = if summary.succeeded() {
                target.output.clone()
            } else {
                target.failed_path()
            };
            place(&destination)?;
            Ok(RunReport {
                summary,
                outcome,
                log: Some(destination),
            })
        }
        (Err(error), Ok(_)) => {
            place(&target.failed_path())?;
            Err(error)
        }
        (_, Err(error)) => {
            let _ = std::fs::remove_file(&target.partial);
            Err(error)
        }
    }
}
