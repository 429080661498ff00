//! `dfmav.Scenario`: a parsed, validated scenario, with overrides by dotted path (the CLI's
//! `--set`), lookups, the effective TOML and pickling by TOML text.

use std::path::{Path, PathBuf};

use dfmav_scenario::{self as scenario, Override, PathPart};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{to_python, toml_value};
use crate::errors::scenario_error;

/// A validated scenario (`docs/scenario.md`). Immutable: `with_overrides` returns a new one.
/// Pickles by its TOML text and overrides, so it crosses process boundaries
/// (`concurrent.futures`, Dask, Ray).
#[pyclass(frozen, module = "dfmav")]
pub struct Scenario {
    pub(crate) inner: scenario::Scenario,
}

/// Overrides in the form pickling keeps them: `(key, TOML text of {value = ...})`.
type Parts = Vec<(String, String)>;

fn override_error(e: &scenario::OverrideError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl Scenario {
    fn parts(&self) -> PyResult<Parts> {
        self.inner
            .overrides
            .iter()
            .map(|o| {
                let mut table = toml::Table::new();
                table.insert("value".to_owned(), o.value.clone());
                toml::to_string(&table)
                    .map(|text| (o.key.clone(), text))
                    .map_err(|e| PyRuntimeError::new_err(format!("cannot write `{}`: {e}", o.key)))
            })
            .collect()
    }
}

#[pymethods]
impl Scenario {
    /// Reads and validates a scenario file.
    ///
    /// Raises `ScenarioError` (with `path`, `line`, `column`, `key`) if it cannot be used.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        scenario::load(&path)
            .map(|inner| Self { inner })
            .map_err(|e| scenario_error(py, &e))
    }

    /// Parses and validates scenario text; `name` stands for the file in messages and logs.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<text>"))]
    fn from_toml(py: Python<'_>, text: &str, name: &str) -> PyResult<Self> {
        scenario::parse(text, Path::new(name))
            .map(|inner| Self { inner })
            .map_err(|e| scenario_error(py, &e))
    }

    /// A new scenario with `overrides` applied on top of this one's, validated again. Keys are
    /// the dotted paths of the CLI's `--set` (`"vehicle.wall_position"`,
    /// `"plan.phase[2].law.accel"`); values are `bool`, `int`, `float`, `str`, lists or dicts.
    ///
    /// Raises `ScenarioError` naming the override that makes the scenario invalid, `ValueError`
    /// for a key that is not a dotted path, `TypeError` for a value of another type.
    fn with_overrides(&self, py: Python<'_>, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut more = Vec::with_capacity(overrides.len());
        for (key, value) in overrides.iter() {
            let key: String = key
                .extract()
                .map_err(|_| pyo3::exceptions::PyTypeError::new_err("override keys must be str"))?;
            let value = toml_value(&key, &value)?;
            more.push(Override::new(&key, value).map_err(|e| override_error(&e))?);
        }
        self.inner
            .with_overrides(&more)
            .map(|inner| Self { inner })
            .map_err(|e| scenario_error(py, &e))
    }

    /// The effective value of a dotted key after defaults and overrides (`"vehicle.mass"`,
    /// `"run.fidelity"`, `"plan.phase[1].name"`); tables come back as dicts. Vehicle keys give
    /// the values the run uses, derived ones (`flap_torque_gain`, `thrust_max`,
    /// `impact_window`) included.
    ///
    /// Raises `KeyError` for a key the scenario does not have.
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let path = Override::new(key, toml::Value::Boolean(false))
            .map_err(|e| PyValueError::new_err(e.message))?
            .path;
        let encode = |e: serde_json::Error| PyRuntimeError::new_err(e.to_string());
        let mut document = serde_json::to_value(&self.inner.spec).map_err(encode)?;
        // The converted sets (derived values filled in, the nominal one over the true one) and
        // the intervals' wall ends as they resolved.
        let config = &self.inner.config;
        if let Some(vehicle) = document.get_mut("vehicle") {
            *vehicle = serde_json::to_value(config.truth).map_err(encode)?;
        }
        if let Some(nominal) = document.get_mut("nominal") {
            *nominal = serde_json::to_value(config.nominal).map_err(encode)?;
        }
        if let Some(uncertainty) = document.get_mut("uncertainty") {
            let wall = config.intervals.wall_position;
            uncertainty["wall_lower"] = wall.lower.into();
            uncertainty["wall_upper"] = wall.upper.into();
        }
        let mut current = &document;
        for part in &path {
            let next = match part {
                PathPart::Key(name) => current.get(name),
                PathPart::Index(index) => current.get(index),
            };
            current = next
                .ok_or_else(|| PyKeyError::new_err(format!("the scenario has no key `{key}`")))?;
        }
        to_python(py, current)
    }

    /// The effective scenario document: the file's text when there are no overrides, otherwise
    /// the file's TOML with the overrides applied. `Scenario.from_toml(sc.to_toml())` runs
    /// exactly as `sc` does.
    fn to_toml(&self) -> PyResult<String> {
        if self.inner.overrides.is_empty() {
            return Ok(self.inner.text.clone());
        }
        let fail = |e: String| PyRuntimeError::new_err(e);
        let mut document: toml::Table =
            toml::from_str(&self.inner.text).map_err(|e| fail(e.to_string()))?;
        for o in &self.inner.overrides {
            o.apply(&mut document).map_err(|e| fail(e.to_string()))?;
        }
        toml::to_string(&document).map_err(|e| fail(e.to_string()))
    }

    /// The file the scenario came from (or the `name` given to `from_toml`).
    #[getter]
    fn path(&self) -> String {
        self.inner.file.display().to_string()
    }

    /// The scenario's text as in the file (without the overrides).
    #[getter]
    fn text(&self) -> &str {
        &self.inner.text
    }

    /// The overrides applied, as `KEY=VALUE` arguments, in order.
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.inner
            .overrides
            .iter()
            .map(|o| o.argument.clone())
            .collect()
    }

    /// The plan's phase names, by index.
    #[getter]
    fn phase_names(&self) -> Vec<String> {
        self.inner.phase_names.clone()
    }

    /// The hash of the text and overrides (as in the log's metadata), 16 hex digits.
    #[getter]
    fn hash(&self) -> String {
        self.inner.hash()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, overrides={:?})",
            self.path(),
            self.overrides()
        )
    }

    /// Pickling: the file name, the text and the overrides as TOML text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let restore = py.get_type::<Self>().getattr("_restore")?;
        let arguments = (self.path(), self.inner.text.clone(), self.parts()?);
        (restore, arguments).into_pyobject(py)
    }

    /// Rebuilds a pickled scenario.
    #[staticmethod]
    fn _restore(py: Python<'_>, path: PathBuf, text: &str, parts: Parts) -> PyResult<Self> {
        let mut overrides = Vec::with_capacity(parts.len());
        for (key, value) in parts {
            let mut table: toml::Table = toml::from_str(&value)
                .map_err(|e| PyValueError::new_err(format!("`{key}`: {e}")))?;
            let value = table
                .remove("value")
                .ok_or_else(|| PyValueError::new_err(format!("`{key}`: no value")))?;
            overrides.push(Override::new(&key, value).map_err(|e| override_error(&e))?);
        }
        scenario::parse_with(text, &path, &overrides)
            .map(|inner| Self { inner })
            .map_err(|e| scenario_error(py, &e))
    }
}
