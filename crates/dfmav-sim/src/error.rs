//! The simulator's errors: a run that cannot start, or a recorder that failed.

/// Errors of a simulation and of the recorders it feeds.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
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

impl From<dfmav_control::ConfigError> for SimError {
    fn from(e: dfmav_control::ConfigError) -> Self {
        Self::Config(e)
    }
}
