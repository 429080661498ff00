//! What every command of the CLI shares: error printing, the exit code of invalid input,
//! loading a scenario with its `--set` overrides, and the stopping signals. The bottom floor
//! of the package: it uses no other module of it.

use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use dfmav_scenario::error::shorten;
use dfmav_scenario::{self as scenario, Override, Scenario};
use dfmav_sim::Signal;

/// The longest message line the CLI prints, bytes.
const MAX_LINE: usize = 2000;

/// Exit code of invalid input.
pub(crate) const INVALID: u8 = 2;

pub(crate) fn error(message: impl std::fmt::Display) {
    eprintln!("error: {}", shorten(&message.to_string(), MAX_LINE));
}

/// How a command that did its work ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Exit 0.
    Success,
    /// The run (or one of its parts) ended in a fault, which the command has reported: exit 1.
    Fault,
    /// The run's duration ended before its plan reached its goal, without a fault: exit 3.
    TimedOut,
    /// Stopped by a signal, what was done kept: exit 128 + its number (130, 143).
    Interrupted(Signal),
}

/// The exit code of a run whose duration ended before its plan reached its goal.
pub const TIMED_OUT: u8 = 3;

/// Why a command could not do its work.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CliError {
    /// Invalid input (the scenario, the arguments, an output that would destroy data, a
    /// refused handshake): nothing was run or written. Exit 2.
    Invalid(String),
    /// A failure while working (a link lost, a file the disk did not take). Exit 1.
    Failed(String),
}

impl CliError {
    /// [`CliError::Invalid`] of a message.
    pub fn invalid(message: impl std::fmt::Display) -> Self {
        Self::Invalid(message.to_string())
    }

    /// [`CliError::Failed`] of a message.
    pub fn failed(message: impl std::fmt::Display) -> Self {
        Self::Failed(message.to_string())
    }
}

/// What every command returns.
pub type CommandResult = Result<Outcome, CliError>;

/// The process exit code of a command's result, the one mapping of the CLI: 0 success, 1 a
/// fault or a failure, 2 invalid input, 128 + N a stopping signal. Prints the error.
#[must_use]
pub fn exit_code(result: CommandResult) -> ExitCode {
    match result {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::Fault) => ExitCode::from(1),
        Ok(Outcome::TimedOut) => ExitCode::from(TIMED_OUT),
        Ok(Outcome::Interrupted(signal)) => ExitCode::from(signal.exit_code()),
        Err(CliError::Invalid(message)) => {
            error(message);
            ExitCode::from(INVALID)
        }
        Err(CliError::Failed(message)) => {
            error(message);
            ExitCode::from(1)
        }
    }
}

/// `--set KEY=VALUE`, shared by the commands that read a scenario.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Overrides {
    /// Override a scenario key by its dotted path (repeatable), e.g.
    /// `--set vehicle.wall_position=5.1 --set run.fidelity=rigid`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Parses `--set` arguments.
///
/// # Errors
/// The first that is not `KEY=VALUE` with a dotted key (a message for the user).
pub fn parse_overrides(set: &[String]) -> Result<Vec<Override>, String> {
    set.iter()
        .map(|a| Override::parse(a).map_err(|e| e.to_string()))
        .collect()
}

/// The scenario at `path` with the `--set` overrides `set`; prints why not.
pub(crate) fn load(path: &Path, set: &[String]) -> Result<Scenario, CliError> {
    let overrides = parse_overrides(set).map_err(CliError::invalid)?;
    scenario::load_with(path, &overrides).map_err(CliError::invalid)
}

/// A flag the stopping signals (SIGINT, SIGTERM) set to their number; `None` if they cannot be
/// caught.
pub(crate) fn signals() -> Option<Arc<AtomicUsize>> {
    let flag = Arc::new(AtomicUsize::new(0));
    for signal in Signal::ALL {
        let number = signal.number();
        let registered = i32::try_from(number)
            .ok()
            .and_then(|n| signal_hook::flag::register_usize(n, Arc::clone(&flag), number).ok());
        registered?;
    }
    Some(flag)
}
