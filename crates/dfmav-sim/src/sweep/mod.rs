//! Sweeps: many runs of one scenario with keys varied by dotted path (grids and seeded draws),
//! run in parallel, one CSV row per run, success rates with Wilson intervals. The format and
//! the CSV schema are in `docs/sweeps.md`.
//!
//! ```no_run
//! use dfmav_sim::sweep::{Sweep, SweepOptions, run_sweep};
//! let sweep = Sweep::load("sweeps/robustness.toml".as_ref()).unwrap();
//! let mut csv = Vec::new();
//! let report = run_sweep(&sweep, SweepOptions::default(), &mut csv, "results.csv".as_ref()).unwrap();
//! assert_eq!(report.finished, sweep.len());
//! ```

mod engine;
mod error;
mod merge;
mod outcome;
mod spec;
mod stats;

pub use self::engine::{
    Row, Shard, SweepOptions, SweepReport, cell, header, rates, run_point, run_sweep,
};
pub use self::error::SweepError;
pub use self::merge::merge;
pub use self::outcome::{Cell, CellKind, OUTCOME_COLUMNS, OUTCOME_KINDS, RunOutcome, Status};
pub use self::spec::{BuildError, MAX_RUNS, RunPoint, Sweep, Values, Variation, VariationError};
pub use self::stats::{Rate, Z_95};
