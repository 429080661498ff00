//! Running a sweep: runs in parallel (`rayon`), rows written in run order.

use std::collections::BTreeMap;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

use rayon::prelude::*;

use super::error::SweepError;
use super::outcome::{OUTCOME_COLUMNS, RunOutcome, Status};
use super::spec::{RunPoint, Sweep, Values};
use super::stats::Rate;
use dfmav_scenario::{RunOptions, run_with};
use dfmav_sim::Termination;

/// The `K`-th of `N` disjoint slices of a sweep: runs `i` with `i % N == K - 1`, so every slice
/// mixes the whole grid and takes about as long as the others.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// `K - 1`, from 0.
    pub index: u64,
    /// `N`, at least 1.
    pub count: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Self { index: 0, count: 1 }
    }
}

impl Shard {
    /// Parses `K/N` (1-based `K`).
    ///
    /// # Errors
    /// Not two whole numbers with `1 <= K <= N`.
    ///
    /// # Example
    /// ```
    /// use dfmav_sweep::Shard;
    /// assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 1, count: 4 });
    /// assert!(Shard::parse("5/4").is_err());
    /// ```
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::Shard(text.to_owned());
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k: u64 = k.trim().parse().map_err(|_| bad())?;
        let n: u64 = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || k > n {
            return Err(bad());
        }
        Ok(Self {
            index: k - 1,
            count: n,
        })
    }

    /// The run indices of this slice of a sweep of `runs` runs.
    pub fn indices(self, runs: u64) -> impl Iterator<Item = u64> {
        (self.index..runs).step_by(usize::try_from(self.count).unwrap_or(usize::MAX))
    }
}

/// The most worker threads a sweep takes: this many per core ([`max_jobs`]).
pub const JOBS_PER_CORE: usize = 4;

/// The most worker threads a sweep takes on this machine: [`JOBS_PER_CORE`] per core (runs
/// are CPU-bound; more threads only cost memory and time).
#[must_use]
pub fn max_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get) * JOBS_PER_CORE
}

/// Grid and choice variations with at most this many values get a line of their own in
/// [`SweepReport::rates`].
pub const RATE_VALUES: usize = 10;

/// How to run a sweep.
#[derive(Default)]
pub struct SweepOptions {
    /// Worker threads; 0 = one per core; at most [`max_jobs`].
    pub jobs: usize,
    /// The slice to run.
    pub shard: Shard,
    /// Stops the sweep once it holds a signal number: no new run starts, the runs under way are
    /// stopped and left out, and the finished rows before the first stopped run are written, so
    /// that the output is a prefix of the uninterrupted sweep's (a run that finished after a
    /// stopped one, at most `jobs - 1` of them, is left out).
    pub stop: Option<Arc<AtomicUsize>>,
    /// Called after each finished run with (finished, total in this slice).
    pub progress: Option<Box<dyn Fn(u64, u64) + Send>>,
    /// Keep every row in [`SweepReport::rows`] (the Python bindings build their columns from
    /// them). Without it the report holds only the counts, so memory does not grow with the
    /// number of runs.
    pub keep_rows: bool,
}

/// One finished run.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The run's values and seed.
    pub point: RunPoint,
    /// Its outcome.
    pub outcome: RunOutcome,
}

/// What a sweep did.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepReport {
    /// Runs in this slice.
    pub planned: u64,
    /// Rows written.
    pub finished: u64,
    /// `true` when the stop flag ended the sweep early.
    pub interrupted: bool,
    /// The success rates of the written rows ([`rates`], with [`RATE_VALUES`]), counted as
    /// they were written.
    pub rates: Vec<(String, Rate, Rate)>,
    /// Every written row, in run order, with [`SweepOptions::keep_rows`]; empty otherwise.
    pub rows: Vec<Row>,
}

/// The last column of a results CSV: the sweep's id ([`Sweep::id`]), the same in every row.
pub const SWEEP_COLUMN: &str = "sweep";

/// The CSV header of a sweep: `run`, `seed`, the varied keys, [`OUTCOME_COLUMNS`], then
/// [`SWEEP_COLUMN`].
#[must_use]
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut columns = vec!["run".to_owned(), "seed".to_owned()];
    columns.extend(sweep.variations.iter().map(|v| v.key.clone()));
    columns.extend(OUTCOME_COLUMNS.iter().map(|c| (*c).to_owned()));
    columns.push(SWEEP_COLUMN.to_owned());
    columns
}

/// A TOML value as a CSV cell: numbers in their shortest round-trip form, strings bare, except
/// that a string a spreadsheet would read as a formula (starting with `=`, `+`, `-`, `@`, a tab
/// or a carriage return) gets a leading `'`, which spreadsheets show as text (`docs/sweeps.md`).
#[must_use]
pub fn cell(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) if s.starts_with(['=', '+', '-', '@', '\t', '\r']) => {
            format!("'{s}")
        }
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        other => serde_json::to_string(other).unwrap_or_default(),
    }
}

impl Row {
    /// The CSV record, in the order of [`header`], for the sweep of id `sweep`
    /// ([`Sweep::id`]).
    #[must_use]
    pub fn record(&self, sweep: &str) -> Vec<String> {
        let mut out = vec![self.point.index.to_string(), self.point.seed.to_string()];
        out.extend(self.point.values.iter().map(cell));
        out.extend(self.outcome.columns());
        out.push(sweep.to_owned());
        out
    }
}

/// Runs one point of a sweep. A fault, an invalid draw, a simulator error or a panic is an
/// outcome; `None` only when `stop` interrupted the run.
#[must_use]
pub fn run_point(
    sweep: &Sweep,
    point: &RunPoint,
    stop: Option<&Arc<AtomicUsize>>,
) -> Option<RunOutcome> {
    let scenario = match sweep.scenario(point) {
        Ok(s) => s,
        Err(error) => {
            return Some(RunOutcome {
                status: Status::Invalid,
                summary: None,
                error,
            });
        }
    };
    let options = RunOptions {
        stop: stop.cloned(),
        ..RunOptions::default()
    };
    let result = catch_unwind(AssertUnwindSafe(|| run_with(&scenario, options)));
    let outcome = match result {
        Ok(Ok(report)) => {
            if matches!(report.summary.termination, Termination::Interrupted(_)) {
                return None;
            }
            RunOutcome {
                status: if report.summary.succeeded() {
                    Status::Ok
                } else {
                    Status::Failed
                },
                summary: Some(report.summary),
                error: String::new(),
            }
        }
        Ok(Err(error)) => RunOutcome {
            status: Status::Error,
            summary: None,
            error: error.to_string(),
        },
        Err(panic) => RunOutcome {
            status: Status::Error,
            summary: None,
            error: format!(
                "the simulator panicked: {}",
                panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default()
            ),
        },
    };
    Some(outcome)
}

/// Runs a sweep's slice on `jobs` threads and writes its CSV (header, then one row per finished
/// run in run order) to `out`. The rows do not depend on the number of jobs: each run's values
/// and seed are a function of the sweep and the run's index only.
///
/// # Errors
/// Writing fails (`name` is the file, for the message), or the thread pool cannot start.
pub fn run_sweep<W: Write>(
    sweep: &Sweep,
    options: SweepOptions,
    out: W,
    name: &std::path::Path,
) -> Result<SweepReport, SweepError> {
    let max = max_jobs();
    if options.jobs > max {
        return Err(SweepError::Jobs {
            jobs: options.jobs,
            max,
        });
    }
    let mut writer = csv::Writer::from_writer(out);
    writer
        .write_record(header(sweep))
        .map_err(|e| write_error(name, &e))?;
    writer.flush().map_err(|e| write_error(name, &e))?;
    let indices: Vec<u64> = options.shard.indices(sweep.len()).collect();
    let planned = indices.len() as u64;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .build()
        .map_err(|e| write_error(name, &e))?;
    let stop = options.stop.clone();
    let stopped = || {
        stop.as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed) != 0)
    };
    // Set by the first failed write: no new run starts, and the sweep ends with the error.
    let abort = AtomicBool::new(false);
    let (sender, receiver) = mpsc::channel::<(usize, Option<Row>)>();
    let mut rows = InOrder {
        writer,
        name,
        id: sweep.id(),
        keep_rows: options.keep_rows,
        abort: &abort,
        pending: BTreeMap::new(),
        next: 0,
        gap: false,
        failure: None,
        written: 0,
        table: RateTable::new(sweep, RATE_VALUES),
        rows: Vec::new(),
    };
    let mut done = 0u64;
    std::thread::scope(|scope| {
        let indices = &indices;
        let stop = stop.as_ref();
        let abort = &abort;
        scope.spawn(move || run_slots(&pool, sweep, indices, (stop, abort), sender));
        for (slot, row) in receiver {
            if row.is_some() {
                done += 1;
                if let Some(progress) = &options.progress {
                    progress(done, planned);
                }
            }
            rows.receive(slot, row);
        }
    });
    let InOrder {
        mut writer,
        failure,
        written,
        table,
        rows,
        ..
    } = rows;
    if let Some(e) = failure {
        return Err(e);
    }
    writer.flush().map_err(|e| write_error(name, &e))?;
    Ok(SweepReport {
        planned,
        finished: written,
        interrupted: stopped() && written < planned,
        rates: table.finish(),
        rows,
    })
}

/// A failed write of the results file `name`.
fn write_error(name: &std::path::Path, e: &dyn std::fmt::Display) -> SweepError {
    SweepError::Write {
        file: name.to_path_buf(),
        message: e.to_string(),
    }
}

/// Runs the points of `indices` on `pool`, each slot's row sent to `sender` as it finishes
/// (`None`: not run, because `stop` holds a signal or a write failed and set `abort`).
fn run_slots(
    pool: &rayon::ThreadPool,
    sweep: &Sweep,
    indices: &[u64],
    (stop, abort): (Option<&Arc<AtomicUsize>>, &AtomicBool),
    sender: mpsc::Sender<(usize, Option<Row>)>,
) {
    pool.install(|| {
        indices
            .par_iter()
            .enumerate()
            .for_each_with(sender, |sender, (slot, &index)| {
                let stopped = stop.is_some_and(|s| s.load(Ordering::Relaxed) != 0)
                    || abort.load(Ordering::Relaxed);
                let row = if stopped {
                    None
                } else {
                    let point = sweep.point(index);
                    run_point(sweep, &point, stop).map(|outcome| Row { point, outcome })
                };
                let _ = sender.send((slot, row));
            });
    });
}

/// A sweep's rows, written to its CSV as soon as every earlier one is in, so that the file
/// grows in run order whatever order the runs finish in.
struct InOrder<'a, W: Write> {
    writer: csv::Writer<W>,
    /// The results file, for the messages.
    name: &'a std::path::Path,
    /// The sweep's id, the last cell of every row.
    id: String,
    /// Keep every row written in `rows`.
    keep_rows: bool,
    /// Set by the first failed write, so that no new run starts.
    abort: &'a AtomicBool,
    /// Rows received before an earlier one, by slot (`None`: a run that did not run).
    pending: BTreeMap<usize, Option<Row>>,
    /// The next slot to write.
    next: usize,
    /// A slot before `next` did not run: no later row is written.
    gap: bool,
    /// The first failed write.
    failure: Option<SweepError>,
    /// Rows written.
    written: u64,
    /// The success rates of the rows written.
    table: RateTable,
    /// The rows written, with `keep_rows`.
    rows: Vec<Row>,
}

impl<W: Write> InOrder<'_, W> {
    /// The row of `slot` (`None`: not run) is in: writes it and the pending rows after it
    /// that are now in order.
    fn receive(&mut self, slot: usize, row: Option<Row>) {
        self.pending.insert(slot, row);
        while let Some(row) = self.pending.remove(&self.next) {
            self.next += 1;
            match row {
                // A run that finished after one that was stopped is left out: the file
                // stays a prefix, in run order, of the uninterrupted sweep's.
                Some(_) if self.gap => {}
                Some(_) if self.failure.is_some() => {}
                Some(row) => {
                    // Flushed row by row: a full disk stops the sweep at its first row.
                    if let Err(e) = self
                        .writer
                        .write_record(row.record(&self.id))
                        .and_then(|()| self.writer.flush().map_err(csv::Error::from))
                    {
                        self.failure = Some(write_error(self.name, &e));
                        self.abort.store(true, Ordering::Relaxed);
                        continue;
                    }
                    self.written += 1;
                    self.table.add(&row);
                    if self.keep_rows {
                        self.rows.push(row);
                    }
                }
                None => self.gap = true,
            }
        }
    }
}

/// The success rates of rows counted one at a time ([`rates`] without keeping the rows).
#[derive(Clone, Debug)]
pub struct RateTable {
    lines: Vec<RateLine>,
}

/// A line of a [`RateTable`]: its label, the variation it selects on (`None`: all runs) with
/// the value, and the success and docked counts.
type RateLine = (String, Option<(usize, toml::Value)>, Rate, Rate);

impl RateTable {
    /// An empty table: all runs, then each value of each grid or choice variation with at
    /// least 2 and at most `max_values` values.
    #[must_use]
    pub fn new(sweep: &Sweep, max_values: usize) -> Self {
        let zero = Rate {
            successes: 0,
            trials: 0,
        };
        let mut lines = vec![("all runs".to_owned(), None, zero, zero)];
        for (n, variation) in sweep.variations.iter().enumerate() {
            let (Values::Grid(values) | Values::Choice(values)) = &variation.values else {
                continue;
            };
            if values.len() < 2 || values.len() > max_values {
                continue;
            }
            for value in values {
                let label = format!("{} = {}", variation.key, cell(value));
                lines.push((label, Some((n, value.clone())), zero, zero));
            }
        }
        Self { lines }
    }

    /// Counts one row.
    pub fn add(&mut self, row: &Row) {
        let ok = u64::from(row.outcome.status == Status::Ok);
        let docked = u64::from(row.outcome.docked_first_contact());
        for (_, selects, rate, docked_rate) in &mut self.lines {
            if selects
                .as_ref()
                .is_none_or(|(n, value)| row.point.values.get(*n) == Some(value))
            {
                rate.trials += 1;
                rate.successes += ok;
                docked_rate.trials += 1;
                docked_rate.successes += docked;
            }
        }
    }

    /// The lines: label, success rate, docked-at-first-contact rate.
    #[must_use]
    pub fn finish(self) -> Vec<(String, Rate, Rate)> {
        self.lines
            .into_iter()
            .map(|(label, _, ok, docked)| (label, ok, docked))
            .collect()
    }
}

/// The success rates of a sweep's rows, overall and for each value of each grid or choice
/// variation with at most `max_values` values.
#[must_use]
pub fn rates(sweep: &Sweep, rows: &[Row], max_values: usize) -> Vec<(String, Rate, Rate)> {
    let mut table = RateTable::new(sweep, max_values);
    for row in rows {
        table.add(row);
    }
    table.finish()
}
