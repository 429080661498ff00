#![doc = include_str!("../README.md")]

mod engine;
mod error;
mod merge;
mod outcome;
mod spec;
mod stats;

pub use self::engine::{
    JOBS_PER_CORE, RATE_VALUES, RateTable, Row, SWEEP_COLUMN, Shard, SweepOptions, SweepReport,
    cell, header, max_jobs, rates, run_point, run_sweep,
};
pub use self::error::SweepError;
pub use self::merge::merge;
pub use self::outcome::{Cell, CellKind, OUTCOME_COLUMNS, OUTCOME_KINDS, RunOutcome, Status};
pub use self::spec::{BuildError, MAX_RUNS, RunPoint, Sweep, Values, Variation, VariationError};
pub use self::stats::{Rate, Z_95};
