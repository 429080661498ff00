//! Python bindings of the dfmav simulator, built with maturin (`pyproject.toml` beside this
//! crate; `scripts/setup-python.sh` builds them into the project's virtualenv).
//!
//! ```python
//! import dfmav
//! summary = dfmav.run_scenario("scenarios/paper_dock_undock.toml", log="out/paper.mcap")
//! print(summary["impacts"][0]["t"], summary["releases"][0]["theta"])
//! ```

use pyo3::prelude::*;

/// The `dfmav` Python module.
#[pymodule]
mod dfmav {
    use std::path::PathBuf;

    use pyo3::exceptions::{PyRuntimeError, PyValueError};
    use pyo3::prelude::*;

    fn load(path: Option<PathBuf>, text: Option<String>) -> PyResult<dfmav_sim::Scenario> {
        let parsed = match (path, text) {
            (Some(path), None) => dfmav_sim::scenario::load(&path),
            (None, Some(text)) => dfmav_sim::scenario::parse(&text, "<text>".as_ref()),
            _ => {
                return Err(PyValueError::new_err(
                    "give exactly one of `path` and `text`",
                ));
            }
        };
        parsed.map_err(|e| PyValueError::new_err(e.to_string()))
    }

    fn to_python<'py>(
        py: Python<'py>,
        value: &impl serde::Serialize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(value)
            .map_err(|e| PyRuntimeError::new_err(format!("cannot encode the summary: {e}")))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The version of the Rust crates behind this module.
    #[pyfunction]
    fn version() -> &'static str {
        env!("CARGO_PKG_VERSION")
    }

    /// Parses and validates a scenario (a file `path`, or TOML `text`); returns its phase names.
    ///
    /// Raises `ValueError` with `file:line:column: `key`: message` for invalid input.
    #[pyfunction]
    #[pyo3(signature = (path = None, *, text = None))]
    fn check_scenario(path: Option<PathBuf>, text: Option<String>) -> PyResult<Vec<String>> {
        Ok(load(path, text)?.phase_names)
    }

    /// Runs a scenario (a file `path`, or TOML `text`) and returns the summary as a dict (the
    /// `--summary-json` format). With `log`, writes the MCAP log there (a failed run's log goes
    /// to `<stem>.failed.mcap`). The simulation runs without holding the GIL.
    #[pyfunction]
    #[pyo3(signature = (path = None, *, text = None, log = None))]
    fn run_scenario<'py>(
        py: Python<'py>,
        path: Option<PathBuf>,
        text: Option<String>,
        log: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let scenario = load(path, text)?;
        let report = py
            .detach(|| dfmav_sim::run(&scenario, log.as_deref()))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let summary = to_python(py, &report.summary)?;
        if let Some(written) = report.log {
            summary.set_item("log", written.to_string_lossy().into_owned())?;
        }
        Ok(summary)
    }
}
