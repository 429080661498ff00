//! Rust errors as Python exceptions: [`ScenarioError`] (a `ValueError`) with the place of the
//! problem, and the simulator's other errors as `ValueError` or `OSError`.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    dfmav,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be used. `str(e)` is the CLI's message (`file:line:column: `key`: \
     message`); the attributes `path`, `line`, `column` (1-based, `None` when the problem has \
     no place in the file), `key` (the dotted key path, `None` for syntax errors), `message` \
     (what is wrong) and `argument` (the override that caused it, `None` for the file) say \
     where."
);

/// A [`dfmav_scenario::ScenarioError`] as a Python [`ScenarioError`].
pub(crate) fn scenario_error(py: Python<'_>, e: &dfmav_scenario::ScenarioError) -> PyErr {
    let err = ScenarioError::new_err(e.to_string());
    let place = |n: usize| (n > 0).then_some(n);
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("path", e.file.display().to_string())?;
        value.setattr("line", place(e.line))?;
        value.setattr("column", place(e.column))?;
        value.setattr("key", (!e.key.is_empty()).then_some(e.key.as_str()))?;
        value.setattr("message", e.message.as_str())?;
        value.setattr("argument", e.argument.as_deref())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(failed) => failed,
    }
}

/// A simulator error as the Python exception that fits it.
pub(crate) fn sim_error(_py: Python<'_>, e: &dfmav_sim::SimError) -> PyErr {
    use dfmav_sim::SimError;
    match e {
        SimError::Io { .. } | SimError::Log(_) => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A run's error as the Python exception that fits it.
pub(crate) fn run_error(py: Python<'_>, e: &dfmav_scenario::RunError) -> PyErr {
    use dfmav_scenario::RunError;
    match e {
        RunError::Scenario(e) => scenario_error(py, e),
        RunError::Sim(e) => sim_error(py, e),
        RunError::Output(_) => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}
