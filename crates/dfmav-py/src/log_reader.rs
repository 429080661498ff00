//! `dfmav.read_log`: a log written by the CLI or by Python read back into a `Run`. The
//! protobuf messages are decoded by a small wire-format reader whose field numbers come from
//! the schemas embedded in the log itself (looked up by field name), so the reader follows
//! the schema rather than a copy of it.

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::path::PathBuf;

use dfmav_scenario::{self as scenario, Override};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::run::{Columns, MAX_TICKS, Run};

/// Largest log read: 4 GiB.
const MAX_LOG_BYTES: u64 = 4 << 30;

/// One field of a protobuf message on the wire.
#[derive(Clone, Copy, Debug)]
enum Wire<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

impl Wire<'_> {
    fn double(self) -> f64 {
        match self {
            Self::Fixed64(bits) => f64::from_bits(bits),
            Self::Fixed32(bits) => f64::from(f32::from_bits(bits)),
            Self::Varint(v) => v as f64,
            Self::Bytes(_) => f64::NAN,
        }
    }

    fn varint(self) -> u64 {
        match self {
            Self::Varint(v) => v,
            _ => 0,
        }
    }

    fn text(self) -> String {
        match self {
            Self::Bytes(b) => String::from_utf8_lossy(b).into_owned(),
            _ => String::new(),
        }
    }
}

fn malformed() -> PyErr {
    PyValueError::new_err("malformed protobuf message in the log")
}

fn varint(data: &[u8], at: &mut usize) -> PyResult<u64> {
    let mut value = 0_u64;
    for shift in (0..64).step_by(7) {
        let byte = *data.get(*at).ok_or_else(malformed)?;
        *at += 1;
        value |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Ok(value);
        }
    }
    Err(malformed())
}

/// Every `(field number, value)` of a message, in wire order.
fn fields(data: &[u8]) -> PyResult<Vec<(u32, Wire<'_>)>> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let key = varint(data, &mut at)?;
        let number = u32::try_from(key >> 3).map_err(|_| malformed())?;
        let take = |at: &mut usize, n: usize| -> PyResult<&[u8]> {
            let end = at.checked_add(n).ok_or_else(malformed)?;
            let bytes = data.get(*at..end).ok_or_else(malformed)?;
            *at = end;
            Ok(bytes)
        };
        let value = match key & 7 {
            0 => Wire::Varint(varint(data, &mut at)?),
            1 => {
                let b = take(&mut at, 8)?;
                Wire::Fixed64(u64::from_le_bytes(b.try_into().map_err(|_| malformed())?))
            }
            2 => {
                let n = usize::try_from(varint(data, &mut at)?).map_err(|_| malformed())?;
                Wire::Bytes(take(&mut at, n)?)
            }
            5 => {
                let b = take(&mut at, 4)?;
                Wire::Fixed32(u32::from_le_bytes(b.try_into().map_err(|_| malformed())?))
            }
            _ => return Err(malformed()),
        };
        out.push((number, value));
    }
    Ok(out)
}

/// Field names by number of every message type of a `FileDescriptorSet`, and enum value names
/// by number of every enum type.
#[derive(Debug, Default)]
pub(crate) struct Descriptors {
    pub(crate) messages: HashMap<String, HashMap<u32, String>>,
    pub(crate) enums: HashMap<String, HashMap<u64, String>>,
}

impl Descriptors {
    pub(crate) fn parse(set: &[u8]) -> PyResult<Self> {
        let mut out = Self::default();
        // FileDescriptorSet.file = 1; FileDescriptorProto.message_type = 4, enum_type = 5.
        for (n, file) in fields(set)? {
            if n != 1 {
                continue;
            }
            let Wire::Bytes(file) = file else { continue };
            for (n, item) in fields(file)? {
                match (n, item) {
                    (4, Wire::Bytes(message)) => out.message(message)?,
                    (5, Wire::Bytes(e)) => out.enumeration(e)?,
                    _ => {}
                }
            }
        }
        Ok(out)
    }

    /// DescriptorProto: name = 1, field = 2 (FieldDescriptorProto: name = 1, number = 3),
    /// nested_type = 3, enum_type = 4.
    fn message(&mut self, data: &[u8]) -> PyResult<()> {
        let mut name = String::new();
        let mut numbers = HashMap::new();
        for (n, item) in fields(data)? {
            match (n, item) {
                (1, item) => name = item.text(),
                (2, Wire::Bytes(field)) => {
                    let mut field_name = String::new();
                    let mut number = 0;
                    for (n, item) in fields(field)? {
                        match n {
                            1 => field_name = item.text(),
                            3 => number = u32::try_from(item.varint()).unwrap_or(0),
                            _ => {}
                        }
                    }
                    numbers.insert(number, field_name);
                }
                (3, Wire::Bytes(nested)) => self.message(nested)?,
                (4, Wire::Bytes(e)) => self.enumeration(e)?,
                _ => {}
            }
        }
        self.messages.insert(name, numbers);
        Ok(())
    }

    /// EnumDescriptorProto: name = 1, value = 2 (EnumValueDescriptorProto: name = 1,
    /// number = 2).
    fn enumeration(&mut self, data: &[u8]) -> PyResult<()> {
        let mut name = String::new();
        let mut values = HashMap::new();
        for (n, item) in fields(data)? {
            match (n, item) {
                (1, item) => name = item.text(),
                (2, Wire::Bytes(value)) => {
                    let mut value_name = String::new();
                    let mut number = 0;
                    for (n, item) in fields(value)? {
                        match n {
                            1 => value_name = item.text(),
                            2 => number = item.varint(),
                            _ => {}
                        }
                    }
                    values.insert(number, value_name);
                }
                _ => {}
            }
        }
        self.enums.insert(name, values);
        Ok(())
    }

    fn message_fields(&self, name: &str) -> PyResult<&HashMap<u32, String>> {
        self.messages.get(name).ok_or_else(|| {
            PyValueError::new_err(format!("the log's schema has no message `{name}`"))
        })
    }
}

/// The field numbers of a message type of a schema, by name (for the tests, which compare
/// them with what the official decoder reads).
#[pyfunction]
pub(crate) fn _schema_fields(schema: &[u8], message: &str) -> PyResult<HashMap<String, u32>> {
    let descriptors = Descriptors::parse(schema)?;
    Ok(descriptors
        .message_fields(message)?
        .iter()
        .map(|(n, name)| (name.clone(), *n))
        .collect())
}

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

const SIX: [&str; 6] = ["x", "xdot", "z", "zdot", "theta", "thetadot"];

impl Slot {
    fn of(name: &str) -> Option<Self> {
        let six = |suffix: &str| {
            SIX.iter()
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
                } else if let Some(i) = SIX.iter().position(|k| *k == name) {
                    Self::State(i)
                } else {
                    return None;
                }
            }
        })
    }
}

/// The slot of every field number of the `State` message.
fn state_slots(names: &HashMap<u32, String>) -> HashMap<u32, Slot> {
    names
        .iter()
        .filter_map(|(n, name)| Slot::of(name).map(|slot| (*n, slot)))
        .collect()
}

/// Decodes one `/dfmav/state` message into the columns (absent fields are proto3 defaults:
/// zero; an absent normal force is NaN, free flight).
fn push_state(columns: &mut Columns, slots: &HashMap<u32, Slot>, data: &[u8]) -> PyResult<()> {
    let mut t = 0.0;
    let (mut mode, mut phase, mut impact_count) = (0_u64, 0_u64, 0_u64);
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
    for (n, item) in fields(data)? {
        let Some(slot) = slots.get(&n) else { continue };
        match *slot {
            Slot::Time => t = item.double(),
            Slot::Mode => mode = item.varint(),
            Slot::Phase => phase = item.varint(),
            Slot::ImpactCount => impact_count = item.varint(),
            Slot::State(i) => set(&mut state, i, item.double()),
            Slot::Measured(i) => set(&mut measured, i, item.double()),
            Slot::Reference(i) => set(&mut reference, i, item.double()),
            Slot::Command(i) => set(&mut command, i, item.double()),
            Slot::Applied(i) => set(&mut applied, i, item.double()),
            Slot::Contact(i) => set(&mut contact, i, item.double()),
        }
    }
    columns.t.push(t);
    columns.state.extend(state);
    columns.measured.extend(measured);
    columns.reference.extend(reference);
    columns.mode.push(u8::try_from(mode).unwrap_or(u8::MAX));
    columns.phase.push(u8::try_from(phase).unwrap_or(u8::MAX));
    columns.command.extend(command);
    columns.applied.extend(applied);
    columns.contact.extend(contact);
    columns
        .impact_count
        .push(u32::try_from(impact_count).unwrap_or(u32::MAX));
    Ok(())
}

/// `PhaseChange` or `PHASE_CHANGE` as `phase_change`.
fn snake(name: &str) -> String {
    if !name.chars().any(|c| c.is_ascii_lowercase()) {
        return name.to_ascii_lowercase();
    }
    let mut out = String::with_capacity(name.len() + 4);
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// Decodes one `/dfmav/events` message as the dict `Run.events` holds.
fn event<'py>(
    py: Python<'py>,
    descriptors: &Descriptors,
    data: &[u8],
) -> PyResult<Bound<'py, PyDict>> {
    let names = descriptors.message_fields("Event")?;
    let kinds = descriptors.enums.get("EventKind");
    let six = descriptors.message_fields("Six")?;
    let d = PyDict::new(py);
    // Defaults of the fields every event has.
    d.set_item("t", 0.0)?;
    d.set_item("kind", kinds.and_then(|k| k.get(&0)).map(|k| snake(k)))?;
    d.set_item("name", "")?;
    d.set_item("description", "")?;
    for (n, item) in fields(data)? {
        let Some(name) = names.get(&n) else { continue };
        match (name.as_str(), item) {
            ("kind", item) => {
                let kind = kinds
                    .and_then(|k| k.get(&item.varint()))
                    .map_or_else(|| item.varint().to_string(), |k| snake(k));
                d.set_item("kind", kind)?;
            }
            ("name" | "description" | "from" | "to", item) => d.set_item(name, item.text())?,
            ("before" | "after", Wire::Bytes(state)) => {
                let inner = PyDict::new(py);
                for k in ["x", "xdot", "z", "zdot", "theta", "thetadot"] {
                    inner.set_item(k, 0.0)?;
                }
                for (n, item) in fields(state)? {
                    if let Some(k) = six.get(&n) {
                        inner.set_item(k, item.double())?;
                    }
                }
                d.set_item(name, inner)?;
            }
            (_, item) => d.set_item(name, item.double())?,
        }
    }
    Ok(d)
}

/// The phase names of the log's scenario (from its metadata), if it still parses.
fn phase_names(metadata: &std::collections::BTreeMap<String, String>) -> Vec<String> {
    let (Some(text), Some(file)) = (metadata.get("scenario"), metadata.get("file")) else {
        return Vec::new();
    };
    let overrides: Option<Vec<Override>> = metadata
        .get("overrides")
        .map(|o| {
            o.lines()
                .filter(|l| !l.is_empty())
                .map(|l| Override::parse(l).ok())
                .collect()
        })
        .unwrap_or_else(|| Some(Vec::new()));
    overrides
        .and_then(|o| scenario::parse_with(text, file.as_ref(), &o).ok())
        .map(|s| s.phase_names)
        .unwrap_or_default()
}

/// Reads a log written by the CLI or by `dfmav.run(..., log=...)` into a `Run`: every
/// `/dfmav/state` message (single precision, as logged; with `run.log_every` > 1 only the
/// logged ticks) and every event. `summary` is `None` (the log does not hold it); the phase
/// names come from the scenario in the log's metadata. The file is read and decoded without
/// holding the GIL.
///
/// Raises `OSError` if the file cannot be read, `ValueError` if it is not a dfmav log.
#[pyfunction]
pub(crate) fn read_log(py: Python<'_>, path: PathBuf) -> PyResult<Run> {
    let decoded = py.detach(|| decode(&path))?;
    let events = PyList::empty(py);
    for (channel, data) in &decoded.events {
        if let Some((descriptors, _)) = decoded.schemas.get(channel) {
            events.append(event(py, descriptors, data)?)?;
        }
    }
    Run::from_parts(
        py,
        decoded.columns,
        events.into_any().unbind(),
        &decoded.names,
        None,
        Some(path),
    )
}

/// A log decoded without the GIL: the state columns, the phase names, and the event messages
/// with the schemas to decode them (as dicts, with the GIL).
struct Decoded {
    columns: Columns,
    names: Vec<String>,
    events: Vec<(u16, Vec<u8>)>,
    schemas: HashMap<u16, (Descriptors, HashMap<u32, Slot>)>,
}

fn decode(path: &std::path::Path) -> PyResult<Decoded> {
    let size = std::fs::metadata(path)
        .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?
        .len();
    if size > MAX_LOG_BYTES {
        return Err(PyValueError::new_err(format!(
            "{}: {size} bytes is larger than the {} GiB a log may be",
            path.display(),
            MAX_LOG_BYTES >> 30
        )));
    }
    let bytes =
        std::fs::read(path).map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
    let invalid = |e: mcap::McapError| {
        PyValueError::new_err(format!("{}: not a readable MCAP log: {e}", path.display()))
    };
    let summary = mcap::Summary::read(&bytes)
        .map_err(invalid)?
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "{}: the log has no summary (a killed run's? `dfmav log recover` it first)",
                path.display()
            ))
        })?;
    let mut names = Vec::new();
    for index in &summary.metadata_indexes {
        let metadata = mcap::read::metadata(&bytes, index).map_err(invalid)?;
        if metadata.name == "dfmav" {
            names = phase_names(&metadata.metadata);
        }
    }
    let ticks = summary
        .stats
        .as_ref()
        .map_or(0, |s| s.message_count)
        .min(MAX_TICKS);
    let mut columns = Columns::with_capacity(usize::try_from(ticks).unwrap_or(0));
    let mut events = Vec::new();
    let mut schemas: HashMap<u16, (Descriptors, HashMap<u32, Slot>)> = HashMap::new();
    let topic_state = dfmav_log::Channel::State.topic();
    let topic_events = dfmav_log::Channel::Events.topic();
    for message in mcap::MessageStream::new(&bytes).map_err(invalid)? {
        let message = message.map_err(invalid)?;
        let channel = &message.channel;
        if channel.topic != topic_state && channel.topic != topic_events {
            continue;
        }
        let (descriptors, slots) = match schemas.entry(channel.id) {
            Entry::Occupied(known) => &*known.into_mut(),
            Entry::Vacant(slot) => {
                let schema = channel.schema.as_ref().ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "{}: `{}` has no schema",
                        path.display(),
                        channel.topic
                    ))
                })?;
                let descriptors = Descriptors::parse(&schema.data)?;
                let slots = match descriptors.messages.get("State") {
                    Some(names) => state_slots(names),
                    None => HashMap::new(),
                };
                &*slot.insert((descriptors, slots))
            }
        };
        if channel.topic == topic_state {
            if columns.t.len() as u64 >= MAX_TICKS {
                return Err(PyValueError::new_err(format!(
                    "{}: more than {MAX_TICKS} state messages",
                    path.display()
                )));
            }
            if slots.is_empty() {
                descriptors.message_fields("State")?;
            }
            push_state(&mut columns, slots, &message.data)?;
        } else {
            descriptors.message_fields("Event")?;
            events.push((channel.id, message.data.into_owned()));
        }
    }
    Ok(Decoded {
        columns,
        names,
        events,
        schemas,
    })
}
