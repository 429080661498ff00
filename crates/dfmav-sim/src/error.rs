//! The simulator's errors: [`ScenarioError`] for input a user wrote, [`SimError`] for a run.

use std::fmt;
use std::path::PathBuf;

/// The longest key path kept in a [`ScenarioError`], in bytes: a longer one (a 1 MB key) is cut.
pub const MAX_KEY_LEN: usize = 120;
/// The longest message kept in a [`ScenarioError`], in bytes.
pub const MAX_MESSAGE_LEN: usize = 400;

/// Where a scenario problem is: a place in the file, or a `--set` argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// In the file: 1-based line and column (0, 0 when the problem has no place in the file).
    File {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// In an override, `--set KEY=VALUE` (the argument as the user gave it, cut if long).
    Override(String),
}

/// A scenario that could not be used: what is wrong, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0 when the problem has no place in the file, or is in an override).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The key path, e.g. `vehicle.mass` or `plan.phase[2].law.accel` (empty for syntax errors).
    /// At most [`MAX_KEY_LEN`] bytes.
    pub key: String,
    /// What is wrong and what was expected. At most [`MAX_MESSAGE_LEN`] bytes.
    pub message: String,
    /// The `--set` argument the problem comes from, if any.
    pub argument: Option<String>,
}

/// `text` cut to at most `max` bytes on a character boundary, with an ellipsis when cut.
#[must_use]
pub fn shorten(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max.saturating_sub(3);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes)", &text[..end], text.len())
}

impl ScenarioError {
    /// An error at a place in the file; the key and message are cut to their bounds.
    #[must_use]
    pub fn new(file: PathBuf, origin: Origin, key: &str, message: &str) -> Self {
        let (line, column, argument) = match origin {
            Origin::File { line, column } => (line, column, None),
            Origin::Override(argument) => (0, 0, Some(shorten(&argument, MAX_KEY_LEN))),
        };
        Self {
            file,
            line,
            column,
            key: shorten(key, MAX_KEY_LEN),
            message: shorten(message, MAX_MESSAGE_LEN),
            argument,
        }
    }

    /// Where the problem is.
    #[must_use]
    pub fn origin(&self) -> Origin {
        match &self.argument {
            Some(argument) => Origin::Override(argument.clone()),
            None => Origin::File {
                line: self.line,
                column: self.column,
            },
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.argument {
            Some(argument) => write!(f, "{}: --set {argument}: ", self.file.display())?,
            None if self.line == 0 => write!(f, "{}: ", self.file.display())?,
            None => write!(f, "{}:{}:{}: ", self.file.display(), self.line, self.column)?,
        }
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ScenarioError {}

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario is invalid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The flight computer rejected the configuration.
    #[error("configuration rejected by the flight computer: {0}")]
    Config(dfmav_control::ConfigError),
    /// The step, tick and duration of a hand-built configuration do not fit together.
    #[error(
        "the step ({step_nanos} ns) and tick ({tick_nanos} ns) must be positive, the tick a multiple of the step, and the duration ({duration_nanos} ns) not negative"
    )]
    Timing {
        /// Integration step, ns.
        step_nanos: i64,
        /// Controller period, ns.
        tick_nanos: i64,
        /// Run length, ns.
        duration_nanos: i64,
    },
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
    /// Writing the log failed.
    #[error("log: {0}")]
    Log(String),
    /// An output file cannot be used (it would destroy data, or it cannot be claimed).
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A file operation failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        source: std::io::Error,
    },
}

impl From<dfmav_control::ConfigError> for SimError {
    fn from(e: dfmav_control::ConfigError) -> Self {
        Self::Config(e)
    }
}
