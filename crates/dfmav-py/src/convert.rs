//! Values between Python and Rust: Python values as TOML values (overrides), JSON-shaped Rust
//! values as Python objects (summaries, `Scenario.get`), and states from array-likes.

use dfmav_model::State;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// Deepest nesting of lists and dicts accepted in an override value.
const MAX_DEPTH: usize = 16;

/// A Python value as a TOML value: `bool`, `int`, `float` (and NumPy scalars), `str`, lists or
/// tuples of these, dicts with `str` keys.
///
/// # Errors
/// `TypeError` naming `key` for anything else; `ValueError` for an integer outside `i64`.
pub(crate) fn toml_value(key: &str, value: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    toml_value_at(key, value, 0)
}

fn toml_value_at(key: &str, value: &Bound<'_, PyAny>, depth: usize) -> PyResult<toml::Value> {
    if depth > MAX_DEPTH {
        return Err(PyValueError::new_err(format!(
            "`{key}`: the value is nested more than {MAX_DEPTH} levels deep"
        )));
    }
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| {
                PyValueError::new_err(format!("`{key}`: {value} does not fit a 64-bit integer"))
            });
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(toml::Value::String(text.to_str()?.to_owned()));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for item in value.try_iter()? {
            items.push(toml_value_at(key, &item?, depth + 1)?);
        }
        return Ok(toml::Value::Array(items));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let Ok(name) = k.extract::<String>() else {
                return Err(PyTypeError::new_err(format!(
                    "`{key}`: table keys must be str, not {}",
                    k.get_type().name()?
                )));
            };
            let inner = toml_value_at(&format!("{key}.{name}"), &v, depth + 1)?;
            table.insert(name, inner);
        }
        return Ok(toml::Value::Table(table));
    }
    // NumPy scalars: booleans have dtype kind `b`, integers `__index__`, floats `__float__`.
    if value.hasattr("dtype")? {
        let kind: Option<String> = value.getattr("dtype")?.getattr("kind")?.extract().ok();
        if kind.as_deref() == Some("b") {
            return Ok(toml::Value::Boolean(value.is_truthy()?));
        }
        if let Ok(i) = value.call_method0("__index__") {
            return toml_value_at(key, &i, depth);
        }
        if let Ok(f) = value.call_method0("__float__") {
            return toml_value_at(key, &f, depth);
        }
    }
    Err(PyTypeError::new_err(format!(
        "`{key}`: cannot use a {} as a scenario value (expected bool, int, float, str, list or dict)",
        value.get_type().name()?
    )))
}

/// A serialisable Rust value as the Python object `json.loads` makes of it (non-finite floats
/// become `None`, as in the summary JSON).
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot encode the value: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Six numbers `(x, xdot, z, zdot, theta, thetadot)` from a sequence or a 1-D array; `what`
/// names the argument in messages. Non-finite values pass (the controller judges them).
///
/// # Errors
/// `ValueError` for another length or shape, `TypeError` for non-numbers.
pub(crate) fn state_from(what: &str, value: &Bound<'_, PyAny>) -> PyResult<State<f64>> {
    Ok(State::from_array(numbers::<6>(what, value)?))
}

/// `N` numbers from a sequence or a 1-D array.
pub(crate) fn numbers<const N: usize>(what: &str, value: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    if value.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{what} must be {N} numbers, not a str"
        )));
    }
    if value.hasattr("shape")? {
        let shape: Vec<usize> = value.getattr("shape")?.extract()?;
        if shape != [N] {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape ({N},), not {shape:?}"
            )));
        }
    }
    let items: Vec<f64> = value.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a sequence of {N} numbers, not {}",
            value
                .get_type()
                .name()
                .map_or_else(|_| "this".to_owned(), |n| n.to_string())
        ))
    })?;
    items.try_into().map_err(|items: Vec<f64>| {
        PyValueError::new_err(format!("{what} must have {N} entries, not {}", items.len()))
    })
}

/// `value` must be finite.
pub(crate) fn finite(what: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be finite, not {value}"
        )))
    }
}
