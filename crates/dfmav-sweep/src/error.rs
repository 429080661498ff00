//! Errors of sweep files, sweep runs and merges.

use std::path::PathBuf;

/// Why a sweep cannot be read, run or merged.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The sweep file is invalid; `place` is `line:column` or a `vary[n]` entry.
    #[error("{}:{place}: {message}", file.display())]
    File {
        /// The sweep file.
        file: PathBuf,
        /// Where in it (`3:1`, `vary[2] (vehicle.wall_position)`).
        place: String,
        /// What is wrong.
        message: String,
    },
    /// `--shard K/N` is not two whole numbers with `1 <= K <= N`.
    #[error("--shard {0}: expected K/N with 1 <= K <= N, e.g. 2/4")]
    Shard(String),
    /// A results CSV cannot be merged.
    #[error("{}: {message}", file.display())]
    Merge {
        /// The CSV.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An output file cannot be used.
    #[error(transparent)]
    Output(#[from] dfmav_log::output::OutputError),
    /// More worker threads than [`crate::max_jobs`].
    #[error(
        "-j {jobs}: at most {max} worker threads on this machine ({} per core)",
        crate::JOBS_PER_CORE
    )]
    Jobs {
        /// Asked for.
        jobs: usize,
        /// The most allowed here.
        max: usize,
    },
    /// Writing the results failed.
    #[error("{}: cannot write: {message}", file.display())]
    Write {
        /// The CSV.
        file: PathBuf,
        /// The error.
        message: String,
    },
}
