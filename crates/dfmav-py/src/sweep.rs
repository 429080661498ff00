//! `dfmav.sweep`: the CLI's sweep engine (`dfmav_sweep`) on a `Scenario` and variations
//! given as plain data, with the rows as typed columns (a pandas DataFrame, or a dict of NumPy
//! arrays without pandas).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use dfmav_sim::Signal;
use dfmav_sweep::{
    self as engine, BuildError, Cell, CellKind, OUTCOME_KINDS, Row, Shard, Sweep, SweepOptions,
    Values, Variation, VariationError,
};
use numpy::PyArray1;
use pyo3::exceptions::{PyImportError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyString};

use crate::convert::{numbers, to_python, toml_value};
use crate::errors::scenario_error;
use crate::scenario::Scenario;

/// How often a running sweep looks for Ctrl-C (Python's signal handlers run on its thread).
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The kinds of values a variation can take, as its dict spells them.
const KINDS: [&str; 4] = ["grid", "uniform", "normal", "choice"];

/// `variations[key]`: one dict with exactly one of `grid`, `uniform`, `normal`, `choice`.
fn variation(key: &str, spec: &Bound<'_, PyAny>) -> PyResult<Variation> {
    let place = format!("variations[{key:?}]");
    let spec = spec.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{place} must be a dict with one of {KINDS:?}, e.g. {{\"grid\": [1, 2]}} or {{\"uniform\": (4.9, 5.1)}}"
        ))
    })?;
    if spec.len() != 1 {
        return Err(PyValueError::new_err(format!(
            "{place} must have exactly one of {KINDS:?}, not {} entries",
            spec.len()
        )));
    }
    let Some((kind, value)) = spec.iter().next() else {
        return Err(PyValueError::new_err(format!("{place} is empty")));
    };
    let kind: String = kind
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{place}: the entry's name must be a str")))?;
    let what = format!("{place}[{kind:?}]");
    let list = |value: &Bound<'_, PyAny>| -> PyResult<Vec<toml::Value>> {
        if value.is_instance_of::<PyString>() || value.hasattr("keys")? {
            return Err(PyTypeError::new_err(format!(
                "{what} must be a list of values"
            )));
        }
        let items = value
            .try_iter()
            .map_err(|_| PyTypeError::new_err(format!("{what} must be a list of values")))?;
        items.map(|item| toml_value(key, &item?)).collect()
    };
    let values = match kind.as_str() {
        "grid" => Values::Grid(list(&value)?),
        "choice" => Values::Choice(list(&value)?),
        "uniform" => {
            let [low, high] = numbers::<2>(&format!("{what} (low, high)"), &value)?;
            Values::Uniform { low, high }
        }
        "normal" => {
            let [mean, std] = numbers::<2>(&format!("{what} (mean, std)"), &value)?;
            Values::Normal { mean, std }
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "{place}: unknown entry {other:?}; expected one of {KINDS:?}"
            )));
        }
    };
    Ok(Variation {
        key: key.to_owned(),
        values,
    })
}

/// A whole number `>= 1`, or `default` for `None`; `name` is the argument's.
fn at_least_one(name: &str, value: Option<&Bound<'_, PyAny>>, default: u64) -> PyResult<u64> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok(default);
    };
    if !value.is_instance_of::<PyInt>() || value.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an int, not {}",
            value.get_type().name()?
        )));
    }
    match value.extract::<i128>() {
        Ok(n) if n >= 1 => u64::try_from(n)
            .map_err(|_| PyValueError::new_err(format!("{name} = {n} is too large"))),
        _ => Err(PyValueError::new_err(format!(
            "{name} must be at least 1, not {value}"
        ))),
    }
}

fn build_error(py: Python<'_>, e: BuildError) -> PyErr {
    match e {
        BuildError::Draws => PyValueError::new_err("n must be at least 1"),
        BuildError::TooManyRuns(runs) => PyValueError::new_err(format!(
            "the sweep has {runs} runs, more than {}: split the study into smaller sweeps",
            engine::MAX_RUNS
        )),
        BuildError::Variation { key, error, .. } => match *error {
            VariationError::Scenario(e) => {
                let err = scenario_error(py, &e);
                let message = format!("variations[{key:?}]: {e}");
                // The attributes say where; the message also names the variation.
                match err.value(py).setattr("args", (message,)) {
                    Ok(()) => err,
                    Err(failed) => failed,
                }
            }
            VariationError::Key(e) => PyValueError::new_err(format!("variations[{key:?}]: {e}")),
            other => PyValueError::new_err(format!("variations[{key:?}]: {other}")),
        },
        other => PyValueError::new_err(other.to_string()),
    }
}

/// The sweep of `base` and `variations` (a dict by key, in column order).
fn build(
    py: Python<'_>,
    base: &Scenario,
    variations: &Bound<'_, PyAny>,
    draws: u64,
    seed: u64,
) -> PyResult<Sweep> {
    let variations = variations.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(
            "variations must be a dict {key: {\"grid\" | \"uniform\" | \"normal\" | \"choice\": ...}}",
        )
    })?;
    let mut list = Vec::with_capacity(variations.len());
    for (key, spec) in variations.iter() {
        let key: String = key
            .extract()
            .map_err(|_| PyTypeError::new_err("variation keys must be str (dotted paths)"))?;
        list.push(variation(&key, &spec)?);
    }
    let name = base
        .inner
        .file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    Sweep::new(name, base.inner.clone(), seed, draws, list).map_err(|e| build_error(py, e))
}

/// Runs the sweep on a thread of its own with the GIL released, looking for Ctrl-C every
/// [`SIGNAL_POLL`]: a signal handler that raises (`KeyboardInterrupt`) sets the engine's stop
/// flag, the runs under way stop, and the exception is raised once the engine has returned.
fn run(py: Python<'_>, sweep: &Sweep, options: SweepOptions) -> PyResult<Vec<Row>> {
    let stop = Arc::new(AtomicUsize::new(0));
    let options = SweepOptions {
        stop: Some(Arc::clone(&stop)),
        ..options
    };
    let mut raised = None;
    let finished = AtomicBool::new(false);
    let waiting = std::thread::current();
    let result = std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let report = engine::run_sweep(sweep, options, std::io::sink(), Path::new("<memory>"));
            finished.store(true, Ordering::Release);
            waiting.unpark();
            report
        });
        loop {
            // `unpark` after `finished` is set: a wake-up is never missed.
            let over = py.detach(|| {
                if !finished.load(Ordering::Acquire) {
                    std::thread::park_timeout(SIGNAL_POLL);
                }
                finished.load(Ordering::Acquire)
            });
            if over {
                break;
            }
            if raised.is_none()
                && let Err(e) = py.check_signals()
            {
                stop.store(Signal::Interrupt.number(), Ordering::Relaxed);
                raised = Some(e);
            }
        }
        py.detach(|| worker.join())
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let report = result
        .map_err(|_| PyRuntimeError::new_err("the sweep's thread panicked"))?
        .map_err(|e| match e {
            // The same limit as `dfmav sweep -j`.
            e @ engine::SweepError::Jobs { .. } => PyValueError::new_err(e.to_string()),
            e => PyRuntimeError::new_err(e.to_string()),
        })?;
    Ok(report.rows)
}

/// A NumPy array of dtype `object` holding `values` (text, lists, dicts).
fn text_column<'py>(py: Python<'py>, values: Vec<Bound<'py, PyAny>>) -> PyResult<Py<PyAny>> {
    let options = PyDict::new(py);
    options.set_item("dtype", "object")?;
    let objects = py
        .import("numpy")?
        .getattr("empty")?
        .call((values.len(),), Some(&options))?;
    for (i, value) in values.into_iter().enumerate() {
        objects.set_item(i, value)?;
    }
    Ok(objects.unbind())
}

/// One outcome column of `rows` as a NumPy array of its kind: flags `bool`, counts `int64`,
/// numbers `float64`, text `object` (of `str`). An empty CSV cell is `False`, 0, NaN or `""`.
fn outcome_column(
    py: Python<'_>,
    kind: CellKind,
    cells: impl Iterator<Item = Cell>,
) -> PyResult<Py<PyAny>> {
    Ok(match kind {
        CellKind::Flag => {
            let v: Vec<bool> = cells.map(|c| matches!(c, Cell::Flag(true))).collect();
            PyArray1::from_vec(py, v).into_any().unbind()
        }
        CellKind::Count => {
            let v: Vec<i64> = cells
                .map(|c| match c {
                    Cell::Count(n) => i64::try_from(n).unwrap_or(i64::MAX),
                    _ => 0,
                })
                .collect();
            PyArray1::from_vec(py, v).into_any().unbind()
        }
        CellKind::Number => {
            let v: Vec<f64> = cells
                .map(|c| match c {
                    Cell::Number(x) => x,
                    _ => f64::NAN,
                })
                .collect();
            PyArray1::from_vec(py, v).into_any().unbind()
        }
        _ => {
            let v = cells
                .map(|c| PyString::new(py, &c.csv()).into_any())
                .collect();
            text_column(py, v)?
        }
    })
}

/// A varied key's column: `bool`, `int64` or `float64` when every value is of that type (ints
/// and floats together are `float64`), otherwise `object` (of `str`, lists, dicts).
fn value_column(py: Python<'_>, values: &[&toml::Value]) -> PyResult<Py<PyAny>> {
    use toml::Value::{Boolean, Float, Integer};
    if let Some(v) = values
        .iter()
        .map(|v| match v {
            Boolean(b) => Some(*b),
            _ => None,
        })
        .collect::<Option<Vec<bool>>>()
    {
        return Ok(PyArray1::from_vec(py, v).into_any().unbind());
    }
    if let Some(v) = values
        .iter()
        .map(|v| match v {
            Integer(i) => Some(*i),
            _ => None,
        })
        .collect::<Option<Vec<i64>>>()
    {
        return Ok(PyArray1::from_vec(py, v).into_any().unbind());
    }
    if let Some(v) = values
        .iter()
        .map(|v| match v {
            Float(x) => Some(*x),
            Integer(i) => Some(*i as f64),
            _ => None,
        })
        .collect::<Option<Vec<f64>>>()
    {
        return Ok(PyArray1::from_vec(py, v).into_any().unbind());
    }
    let objects = values
        .iter()
        .map(|v| match v {
            toml::Value::String(s) => Ok(PyString::new(py, s).into_any()),
            other => to_python(py, other),
        })
        .collect::<PyResult<Vec<_>>>()?;
    text_column(py, objects)
}

/// The rows as columns named by the CLI's CSV header.
fn columns<'py>(py: Python<'py>, sweep: &Sweep, rows: &[Row]) -> PyResult<Bound<'py, PyDict>> {
    let header = engine::header(sweep);
    let table = PyDict::new(py);
    let index: Vec<i64> = rows
        .iter()
        .map(|r| i64::try_from(r.point.index).unwrap_or(i64::MAX))
        .collect();
    let seeds: Vec<i64> = rows
        .iter()
        .map(|r| i64::try_from(r.point.seed).unwrap_or(i64::MAX))
        .collect();
    let mut names = header.iter();
    let mut next = || {
        names
            .next()
            .ok_or_else(|| PyRuntimeError::new_err("the sweep's header is short"))
    };
    table.set_item(next()?, PyArray1::from_vec(py, index))?;
    table.set_item(next()?, PyArray1::from_vec(py, seeds))?;
    for n in 0..sweep.variations.len() {
        let values: Vec<&toml::Value> = rows.iter().filter_map(|r| r.point.values.get(n)).collect();
        table.set_item(next()?, value_column(py, &values)?)?;
    }
    let cells: Vec<Vec<Cell>> = rows.iter().map(|r| r.outcome.cells()).collect();
    for (n, kind) in OUTCOME_KINDS.iter().enumerate() {
        let column = cells
            .iter()
            .map(|c| c.get(n).cloned().unwrap_or(Cell::Empty));
        table.set_item(next()?, outcome_column(py, *kind, column)?)?;
    }
    // The sweep's id, as in every row of the CLI's CSV.
    let id = PyString::new(py, &sweep.id()).into_any();
    table.set_item(next()?, text_column(py, vec![id; rows.len()])?)?;
    Ok(table)
}

/// Runs a sweep of `base` with the CLI's engine (`dfmav sweep`, `docs/sweeps.md`) and returns
/// one row per run, in run order, with the columns of the CLI's CSV: `run`, `seed`, one column
/// per varied key, then the outcome columns. A pandas DataFrame when pandas can be imported,
/// otherwise a dict of NumPy arrays by column name.
///
/// `variations` mirrors the sweep file's `[[vary]]` tables: a dict from the dotted key (the
/// CLI's `--set` paths) to exactly one of
/// `{"grid": [v1, v2, ...]}` (every value in turn; the sweep is the product of the grids),
/// `{"uniform": (low, high)}`, `{"normal": (mean, std)}` or `{"choice": [v1, v2, ...]}`
/// (seeded draws). The dict's order is the column order, and the first grid varies slowest.
/// `n` is the number of draws per grid point (the file's `draws`; `None` is 1), `seed` the
/// seed of the draws and of each run's `run.seed`, `jobs` the worker threads (`None`: one per
/// core), `shard=(index, count)` runs only the runs `i` with `i % count == index` (the CLI's
/// `--shard index+1/count`, for fanning a study out over processes or machines).
///
/// The rows do not depend on `jobs` or on sharding. Columns: flags are `bool`, counts
/// `int64`, numbers `float64`, text `object`; where the CSV has an empty cell (an `invalid`
/// or `error` row, a contact time without contact) a number is NaN, a count 0, a flag
/// `False` and a text `""`. Varied keys are `bool`, `int64` or `float64` when all their
/// values are, otherwise `object`.
///
/// Every value a variation can take is checked before anything runs: a key the scenario does
/// not have or a value out of range raises `ScenarioError`; a malformed variation, `n < 1`,
/// `jobs < 1` or a bad `shard` raises `ValueError`; a value of the wrong type `TypeError`.
/// The GIL is released while the runs go on; Ctrl-C stops the sweep (the runs under way are
/// stopped) and raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (base, variations, n = None, seed = 0, jobs = None, *, shard = None))]
pub(crate) fn sweep<'py>(
    py: Python<'py>,
    base: &Bound<'py, Scenario>,
    variations: &Bound<'py, PyAny>,
    n: Option<&Bound<'py, PyAny>>,
    seed: i128,
    jobs: Option<&Bound<'py, PyAny>>,
    shard: Option<(i64, i64)>,
) -> PyResult<Bound<'py, PyAny>> {
    let draws = at_least_one("n", n, 1)?;
    let jobs = usize::try_from(at_least_one("jobs", jobs, 0)?)
        .map_err(|e| PyValueError::new_err(format!("jobs: {e}")))?;
    let seed = u64::try_from(seed)
        .map_err(|_| PyValueError::new_err(format!("seed must be in 0..2**64, not {seed}")))?;
    let shard = match shard {
        None => Shard::default(),
        Some((index, count)) if count >= 1 && (0..count).contains(&index) => Shard {
            index: index.unsigned_abs(),
            count: count.unsigned_abs(),
        },
        Some((index, count)) => {
            return Err(PyValueError::new_err(format!(
                "shard = ({index}, {count}): expected (index, count) with 0 <= index < count"
            )));
        }
    };
    let sweep = build(py, base.get(), variations, draws, seed)?;
    let options = SweepOptions {
        jobs,
        shard,
        keep_rows: true,
        ..SweepOptions::default()
    };
    let rows = run(py, &sweep, options)?;
    let table = columns(py, &sweep, &rows)?;
    match py.import("pandas") {
        Ok(pandas) => pandas.getattr("DataFrame")?.call1((table,)),
        Err(e) if e.is_instance_of::<PyImportError>(py) => Ok(table.into_any()),
        Err(e) => Err(e),
    }
}
