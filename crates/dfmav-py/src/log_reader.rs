//! `dfmav.read_log`: a log written by the CLI or by Python read back into a `Run`, through the
//! project's one reader of logs ([`dfmav_log::review::read_log`], the reader of `dfmav info` and
//! `dfmav plot`): streamed, bounded, decoded by the schemas embedded in the log itself, and read
//! up to the damage of a cut log.

use std::collections::HashMap;
use std::path::PathBuf;

use dfmav_log::Channel;
use dfmav_log::review::{self, LoggedMessage, ReviewError, Value};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::run::{
    Columns, ESTIMATE_VARIANCES, ESTIMATOR_COLUMNS, MAX_TICKS, Run, SENSOR_COLUMNS, status_code,
};

/// Where a `/dfmav/state` field goes in the columns.
#[derive(Clone, Copy, Debug)]
enum Slot {
    Time,
    Mode,
    Phase,
    State(usize),
    Measured(usize),
    Reference(usize),
    Command(usize),
    Applied(usize),
    Contact(usize),
    ImpactCount,
}

impl Slot {
    fn of(name: &str) -> Option<Self> {
        let six = |suffix: &str| {
            dfmav_log::messages::SIX
                .iter()
                .position(|k| name.strip_suffix(suffix) == Some(*k))
        };
        Some(match name {
            "t" => Self::Time,
            "mode" => Self::Mode,
            "phase" => Self::Phase,
            "thrust_cmd" => Self::Command(0),
            "flap_cmd" => Self::Command(1),
            "thrust" => Self::Applied(0),
            "flap" => Self::Applied(1),
            "f_x" => Self::Contact(0),
            "normal_force" => Self::Contact(1),
            "alpha_v" => Self::Contact(2),
            "impact_count" => Self::ImpactCount,
            _ => {
                if let Some(i) = six("_meas") {
                    Self::Measured(i)
                } else if let Some(i) = six("_ref") {
                    Self::Reference(i)
                } else if let Some(i) = dfmav_log::messages::SIX.iter().position(|k| *k == name) {
                    Self::State(i)
                } else {
                    return None;
                }
            }
        })
    }
}

/// A numeric value as `f64` (booleans as 0 and 1, enum numbers as their number).
fn real(value: &Value) -> f64 {
    match value {
        Value::F32(v) => f64::from(*v),
        Value::F64(v) => *v,
        Value::U32(v) => f64::from(*v),
        Value::I32(v) | Value::EnumNumber(v) => f64::from(*v),
        Value::U64(v) => *v as f64,
        Value::I64(v) => *v as f64,
        Value::Bool(v) => f64::from(u8::from(*v)),
        _ => f64::NAN,
    }
}

/// Decodes one `/dfmav/state` message into the columns (absent fields are proto3 defaults:
/// zero; an absent normal force is NaN, free flight).
fn push_state(columns: &mut Columns, message: &LoggedMessage) {
    let mut t = 0.0;
    let (mut mode, mut phase, mut impact_count) = (0.0, 0.0, 0.0);
    let mut state = [0.0; 6];
    let mut measured = [0.0; 6];
    let mut reference = [0.0; 6];
    let mut command = [0.0; 2];
    let mut applied = [0.0; 2];
    let mut contact = [0.0, f64::NAN, 0.0];
    let set = |array: &mut [f64], i: usize, value: f64| {
        if let Some(slot) = array.get_mut(i) {
            *slot = value;
        }
    };
    for (field, value) in message.fields() {
        let Some(slot) = Slot::of(field.name()) else {
            continue;
        };
        let value = real(value);
        match slot {
            Slot::Time => t = value,
            Slot::Mode => mode = value,
            Slot::Phase => phase = value,
            Slot::ImpactCount => impact_count = value,
            Slot::State(i) => set(&mut state, i, value),
            Slot::Measured(i) => set(&mut measured, i, value),
            Slot::Reference(i) => set(&mut reference, i, value),
            Slot::Command(i) => set(&mut command, i, value),
            Slot::Applied(i) => set(&mut applied, i, value),
            Slot::Contact(i) => set(&mut contact, i, value),
        }
    }
    columns.t.push(t);
    columns.state.extend(state);
    columns.measured.extend(measured);
    columns.reference.extend(reference);
    columns.mode.push(mode as u8);
    columns.phase.push(phase as u8);
    columns.command.extend(command);
    columns.applied.extend(applied);
    columns.contact.extend(contact);
    columns.impact_count.push(impact_count as u32);
    // Filled by the tick's `/dfmav/estimate`, if the log has one.
    columns.estimate.extend([f64::NAN; 6]);
    columns.estimate_var.extend([f64::NAN; ESTIMATE_VARIANCES]);
    columns.estimator.extend([f64::NAN; ESTIMATOR_COLUMNS]);
    columns.sensors.extend([f64::NAN; SENSOR_COLUMNS]);
}

/// A `/dfmav/estimate` message into the columns of the state of the same time (the last one
/// read: the log writes it right after its state); ignored otherwise.
fn push_estimate(columns: &mut Columns, message: &LoggedMessage) {
    let get = |name: &str| review::number(message, name).unwrap_or(f64::NAN);
    // The sample fields are optional: absent means none (a proto3 field at zero is absent
    // from the bytes too, but decodes as zero).
    let sample = |name: &str| {
        if message.has_field_by_name(name) {
            get(name)
        } else {
            f64::NAN
        }
    };
    if columns.t.last() != Some(&get("t")) {
        return;
    }
    let status = status_code(&review::text(message, "status"));
    let fill = |column: &mut Vec<f64>, width: usize, values: &[f64]| {
        let start = column.len().saturating_sub(width);
        if let Some(row) = column.get_mut(start..) {
            for (slot, value) in row.iter_mut().zip(values) {
                *slot = *value;
            }
        }
    };
    if status == 1.0 {
        let state = dfmav_log::messages::SIX.map(get);
        fill(&mut columns.estimate, 6, &state);
    }
    let variances = [
        "var_x",
        "var_z",
        "var_xdot",
        "var_zdot",
        "var_theta",
        "var_bias_gyro",
        "var_bias_accel_x",
        "var_bias_accel_z",
        "var_wall",
    ]
    .map(get);
    fill(&mut columns.estimate_var, ESTIMATE_VARIANCES, &variances);
    let estimator = [
        status,
        get("wall"),
        get("bias_gyro"),
        get("bias_accel_x"),
        get("bias_accel_z"),
        get("innovation_x"),
        get("innovation_z"),
        get("innovation_theta"),
    ];
    fill(&mut columns.estimator, ESTIMATOR_COLUMNS, &estimator);
    let sensors = [
        "imu_gyro",
        "imu_accel_x",
        "imu_accel_z",
        "fix_taken",
        "fix_x",
        "fix_z",
        "fix_theta",
    ]
    .map(sample);
    fill(&mut columns.sensors, SENSOR_COLUMNS, &sensors);
}

/// One field of an event, decoded without the GIL.
enum Item {
    Number(f64),
    Text(String),
    State(Vec<(String, f64)>),
}

/// One `/dfmav/events` message as the entries of the dict `Run.events` holds.
fn event(message: &LoggedMessage) -> Vec<(String, Item)> {
    // The fields every event has, at their defaults.
    let mut out = vec![
        ("t".to_owned(), Item::Number(0.0)),
        ("kind".to_owned(), Item::Text(review::text(message, "kind"))),
        ("name".to_owned(), Item::Text(String::new())),
        ("description".to_owned(), Item::Text(String::new())),
    ];
    for (field, value) in message.fields() {
        let name = field.name();
        let item = match value {
            _ if name == "kind" => continue,
            Value::String(s) => Item::Text(s.clone()),
            Value::Message(state) => {
                let mut six: Vec<(String, f64)> = dfmav_log::messages::SIX
                    .iter()
                    .map(|k| ((*k).to_owned(), 0.0))
                    .collect();
                for (inner, v) in state.fields() {
                    if let Some(slot) = six.iter_mut().find(|(k, _)| k == inner.name()) {
                        slot.1 = real(v);
                    }
                }
                Item::State(six)
            }
            other => Item::Number(real(other)),
        };
        match out.iter_mut().find(|(k, _)| k == name) {
            Some(slot) => slot.1 = item,
            None => out.push((name.to_owned(), item)),
        }
    }
    out
}

fn event_dict<'py>(py: Python<'py>, entries: Vec<(String, Item)>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, item) in entries {
        match item {
            Item::Number(v) => d.set_item(key, v)?,
            Item::Text(s) => d.set_item(key, s)?,
            Item::State(six) => {
                let inner = PyDict::new(py);
                for (k, v) in six {
                    inner.set_item(k, v)?;
                }
                d.set_item(key, inner)?;
            }
        }
    }
    Ok(d)
}

/// Reads a log written by the CLI or by `dfmav.run(..., log=...)` into a `Run`: every
/// `/dfmav/state` message (single precision, as logged; with `run.log_every` > 1 only the
/// logged ticks) and every event. `summary` is `None` (the log does not hold it); the phase
/// names come from the scenario in the log's metadata. A log cut short (a killed run's) is read
/// up to the damage, as `dfmav info` reads it. The file is read and decoded without holding the
/// GIL.
///
/// Raises `OSError` if the file cannot be read, `ValueError` if it is not a dfmav log.
#[pyfunction]
pub(crate) fn read_log(py: Python<'_>, path: PathBuf) -> PyResult<Run> {
    let (columns, events, names) = py.detach(|| decode(&path))?;
    let list = PyList::empty(py);
    for entries in events {
        list.append(event_dict(py, entries)?)?;
    }
    Run::from_parts(
        py,
        columns,
        list.into_any().unbind(),
        &names,
        None,
        Some(path),
    )
}

type Decoded = (Columns, Vec<Vec<(String, Item)>>, Vec<String>);

fn decode(path: &std::path::Path) -> PyResult<Decoded> {
    let mut columns = Columns::with_capacity(0, false);
    let mut events = Vec::new();
    let state = Channel::State.topic();
    let estimate = Channel::Estimate.topic();
    let mut too_many = false;
    let topics = [state, Channel::Events.topic(), estimate];
    let contents = review::read_log(path, &topics, |topic, message| {
        if topic == state {
            if columns.t.len() as u64 >= MAX_TICKS {
                too_many = true;
            } else {
                push_state(&mut columns, message);
            }
        } else if topic == estimate {
            push_estimate(&mut columns, message);
        } else {
            events.push(event(message));
        }
    })
    .map_err(|e| match e {
        ReviewError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(format!("not a readable MCAP log: {other}")),
    })?;
    if too_many {
        return Err(PyValueError::new_err(format!(
            "{}: more than {MAX_TICKS} state messages",
            path.display()
        )));
    }
    let names = dfmav_scenario::scenario_of(&contents.metadata)
        .map(|s| s.phase_names)
        .unwrap_or_default();
    Ok((columns, events, names))
}

/// The field numbers of a message type of a schema, by name (for the tests, which compare
/// them with what the official decoder reads). A schema that does not decode raises
/// `ValueError` ("malformed").
#[pyfunction]
pub(crate) fn _schema_fields(schema: &[u8], message: &str) -> PyResult<HashMap<String, u32>> {
    review::schema_fields(schema, message)
        .map(|fields| fields.into_iter().collect())
        .ok_or_else(|| {
            PyValueError::new_err(format!("malformed schema, or no message `{message}` in it"))
        })
}
