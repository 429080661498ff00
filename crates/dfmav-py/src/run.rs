//! `dfmav.run` and `dfmav.Run`: a whole run with its trajectory as NumPy arrays, collected in
//! Rust by a [`Columns`] recorder while the GIL is released.

use std::path::PathBuf;

use dfmav_log::messages::{Event, EventKind, Six};
use dfmav_scenario::RunOptions;
use dfmav_sim::TickSample;
use dfmav_sim::{Recorder, SimError, SimEvent, Summary};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::to_python;
use crate::errors::run_error;
use crate::scenario::Scenario;

/// Most ticks one `Run` holds (as many as one log may hold: about 1 GB of arrays).
pub(crate) const MAX_TICKS: u64 = dfmav_scenario::run::MAX_LOGGED_TICKS;

/// Every tick of a run as columns (row-major `n x k` blocks), and every event.
#[derive(Clone, Debug, Default)]
pub(crate) struct Columns {
    pub(crate) t: Vec<f64>,
    pub(crate) state: Vec<f64>,
    pub(crate) measured: Vec<f64>,
    pub(crate) mode: Vec<u8>,
    pub(crate) phase: Vec<u8>,
    pub(crate) command: Vec<f64>,
    pub(crate) applied: Vec<f64>,
    pub(crate) reference: Vec<f64>,
    pub(crate) contact: Vec<f64>,
    pub(crate) impact_count: Vec<u32>,
    /// The computer estimates its state (`[sensors] kind = "imu"`): the next four are filled.
    pub(crate) estimates: bool,
    /// The estimate, 6 per tick (NaN without an estimator or a valid estimate).
    pub(crate) estimate: Vec<f64>,
    /// The covariance's diagonal, [`ESTIMATE_VARIANCES`] per tick.
    pub(crate) estimate_var: Vec<f64>,
    /// [`ESTIMATOR_COLUMNS`] per tick.
    pub(crate) estimator: Vec<f64>,
    /// [`SENSOR_COLUMNS`] per tick.
    pub(crate) sensors: Vec<f64>,
    pub(crate) events: Vec<SimEvent>,
}

/// Columns of `Run.estimate_var`.
pub(crate) const ESTIMATE_VARIANCES: usize = 9;
/// Columns of `Run.estimator`: status (0 initialising, 1 valid, 2 diverged), the wall used,
/// the three biases, the last fix's three innovations.
pub(crate) const ESTIMATOR_COLUMNS: usize = 8;
/// Columns of `Run.sensors`: the IMU's gyro and accelerometer `x`, `z`; the fix that arrived:
/// when it was taken, its `x`, `z`, `theta` (NaN when absent).
pub(crate) const SENSOR_COLUMNS: usize = 7;

/// The `Run.estimator` status code of a status name of the log.
pub(crate) fn status_code(name: &str) -> f64 {
    match name {
        "initialising" => 0.0,
        "valid" => 1.0,
        "diverged" => 2.0,
        _ => f64::NAN,
    }
}

impl Columns {
    pub(crate) fn with_capacity(ticks: usize, estimates: bool) -> Self {
        Self {
            estimates,
            estimate: Vec::with_capacity(6 * ticks),
            estimate_var: Vec::with_capacity(ESTIMATE_VARIANCES * ticks),
            estimator: Vec::with_capacity(ESTIMATOR_COLUMNS * ticks),
            sensors: Vec::with_capacity(SENSOR_COLUMNS * ticks),
            t: Vec::with_capacity(ticks),
            state: Vec::with_capacity(6 * ticks),
            measured: Vec::with_capacity(6 * ticks),
            mode: Vec::with_capacity(ticks),
            phase: Vec::with_capacity(ticks),
            command: Vec::with_capacity(2 * ticks),
            applied: Vec::with_capacity(2 * ticks),
            reference: Vec::with_capacity(6 * ticks),
            contact: Vec::with_capacity(3 * ticks),
            impact_count: Vec::with_capacity(ticks),
            events: Vec::new(),
        }
    }
}

impl Recorder for Columns {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), SimError> {
        let telemetry = sample.telemetry;
        self.t.push(sample.time_nanos as f64 * 1e-9);
        self.state.extend(sample.truth.to_array());
        self.measured.extend(sample.measured.to_array());
        self.mode.push(u8::from(sample.in_contact));
        self.phase.push(telemetry.phase);
        self.command
            .extend([telemetry.command.thrust, telemetry.command.flap]);
        self.applied
            .extend([sample.applied.thrust, sample.applied.flap]);
        self.reference.extend(telemetry.reference.to_array());
        self.contact.extend([
            sample.lateral_force,
            sample.normal_force.unwrap_or(f64::NAN),
            sample.contact_point_x,
        ]);
        self.impact_count.push(sample.impact_count);
        self.push_estimate(sample);
        Ok(())
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        self.events.push(*event);
        Ok(())
    }
}

impl Columns {
    /// A tick's estimate columns, at the log's precision (`/dfmav/estimate`, f32 but for the
    /// times), so that a run and its log read back agree; NaN without an estimator.
    fn push_estimate(&mut self, sample: &TickSample<'_>) {
        let report = sample.estimate.filter(|_| self.estimates);
        let nan = f64::NAN;
        let f = |v: f64| f64::from(v as f32);
        let Some(r) = report else {
            self.estimate.extend([nan; 6]);
            self.estimate_var.extend([nan; ESTIMATE_VARIANCES]);
            self.estimator.extend([nan; ESTIMATOR_COLUMNS]);
            self.sensors.extend([nan; SENSOR_COLUMNS]);
            return;
        };
        let valid = r.status == dfmav_control::EstimateStatus::Valid;
        if valid {
            self.estimate.extend(r.state.to_array().map(f));
        } else {
            self.estimate.extend([nan; 6]);
        }
        let e = &r.estimator;
        self.estimate_var.extend(e.variances.map(f));
        let status = match r.status {
            dfmav_control::EstimateStatus::Initialising => 0.0,
            dfmav_control::EstimateStatus::Valid => 1.0,
            dfmav_control::EstimateStatus::Diverged => 2.0,
        };
        self.estimator.push(status);
        self.estimator.push(f(r.wall));
        self.estimator.extend(e.biases.map(f));
        self.estimator.extend(e.innovations.map(f));
        let imu = sample
            .imu
            .map_or([nan; 3], |i| [i.gyro, i.accel_x, i.accel_z].map(f));
        self.sensors.extend(imu);
        match sample.fix {
            Some(x) => {
                self.sensors
                    .extend([x.taken_nanos as f64 * 1e-9, f(x.x), f(x.z), f(x.theta)])
            }
            None => self.sensors.extend([nan; 4]),
        }
    }
}

/// The ticks a scenario's run will have, refused above [`MAX_TICKS`].
pub(crate) fn checked_ticks(scenario: &dfmav_scenario::Scenario) -> PyResult<usize> {
    let config = &scenario.config;
    let ticks = u64::try_from(config.duration_nanos / config.tick_nanos.max(1)).unwrap_or(0) + 1;
    if ticks > MAX_TICKS {
        return Err(PyValueError::new_err(format!(
            "the run has {ticks} controller ticks, more than the {MAX_TICKS} a Run holds: shorten `run.duration`"
        )));
    }
    usize::try_from(ticks).map_err(|e| PyValueError::new_err(e.to_string()))
}

fn kind_name(kind: EventKind) -> &'static str {
    match kind {
        EventKind::Impact => "impact",
        EventKind::Rest => "rest",
        EventKind::Release => "release",
        EventKind::ModeSwitch => "mode_switch",
        EventKind::PhaseChange => "phase_change",
        EventKind::Fault => "fault",
        EventKind::EnergyGain => "energy_gain",
        EventKind::Termination => "termination",
        EventKind::Link => "link",
        EventKind::Goal => "goal",
    }
}

fn six_dict<'py>(py: Python<'py>, s: &Six) -> PyResult<Bound<'py, PyDict>> {
    crate::computer::state_dict(py, &(*s).into())
}

/// An event as the dict `Run.events` holds: the fields of the log's `/dfmav/events` message
/// that apply to it.
pub(crate) fn event_dict<'py>(py: Python<'py>, event: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", event.t)?;
    d.set_item("kind", kind_name(event.kind))?;
    d.set_item("name", &event.name)?;
    d.set_item("description", &event.description)?;
    for (name, value) in [("from", &event.from), ("to", &event.to)] {
        if let Some(value) = value {
            d.set_item(name, value)?;
        }
    }
    for (name, value) in [
        ("f_x", event.f_x),
        ("contact_speed", event.contact_speed),
        ("restitution", event.restitution),
        ("energy_before", event.energy_before),
        ("energy_after", event.energy_after),
        ("theta", event.theta),
        ("normal_force", event.normal_force),
    ] {
        if let Some(value) = value {
            d.set_item(name, value)?;
        }
    }
    for (name, value) in [("before", &event.before), ("after", &event.after)] {
        if let Some(value) = value {
            d.set_item(name, six_dict(py, value)?)?;
        }
    }
    Ok(d)
}

/// A finished run: the trajectory at every controller tick as NumPy arrays (`n` ticks, 0 to
/// the end time), the events and the summary. Pickles as plain data.
#[pyclass(frozen, module = "dfmav")]
pub struct Run {
    /// Time of each tick, s, shape `(n,)`.
    #[pyo3(get)]
    t: Py<PyAny>,
    /// True state `(x, xdot, z, zdot, theta, thetadot)` in m, m/s, rad, rad/s, shape `(n, 6)`.
    #[pyo3(get)]
    state: Py<PyAny>,
    /// What the sensors reported, same columns as `state`.
    #[pyo3(get)]
    measured: Py<PyAny>,
    /// The plant's mode (the contact sensor): 0 free flight (FF), 1 wall contact (VI), `(n,)`.
    #[pyo3(get)]
    mode: Py<PyAny>,
    /// The supervisor's phase index, `(n,)`; names in `phase_names`.
    #[pyo3(get)]
    phase: Py<PyAny>,
    /// The phase names, by index.
    #[pyo3(get)]
    phase_names: Py<PyAny>,
    /// The controller's command `(u_M, u_F)`, N and rad, `(n, 2)`.
    #[pyo3(get)]
    command: Py<PyAny>,
    /// The applied input after saturation, lag and rate limit, `(n, 2)`.
    #[pyo3(get)]
    applied: Py<PyAny>,
    /// The reference `xi*` in free-flight coordinates, same columns as `state`, `(n, 6)`.
    #[pyo3(get)]
    reference: Py<PyAny>,
    /// `(F_X, N, alpha_V)`: the lateral force of the applied input (N), the wall's normal
    /// force (N; NaN in free flight), the contact point's horizontal position (m), `(n, 3)`.
    #[pyo3(get)]
    contact: Py<PyAny>,
    /// The latched impact counter the controller saw, `(n,)`.
    #[pyo3(get)]
    impact_count: Py<PyAny>,
    /// The flight computer's state estimate `(x, xdot, z, zdot, theta, thetadot)`, same
    /// columns as `state`, `(n, 6)`; NaN without an estimator (`[sensors] kind = "imu"`) and
    /// while it has no valid estimate. Single precision, as logged.
    #[pyo3(get)]
    estimate: Py<PyAny>,
    /// The estimator's covariance diagonal at its horizon `(x, z, xdot, zdot, theta, b_g, b_ax,
    /// b_az, wall)`, `(n, 9)` (NaN without an estimator).
    #[pyo3(get)]
    estimate_var: Py<PyAny>,
    /// The estimator's `(status, wall, b_g, b_ax, b_az, innovation_x, innovation_z,
    /// innovation_theta)`, `(n, 8)`: status 0 initialising, 1 valid, 2 diverged; the wall the
    /// computer used (m); the biases (rad/s, m/s^2); the last fix's innovations (m, m, rad).
    #[pyo3(get)]
    estimator: Py<PyAny>,
    /// What the estimator received: `(gyro, accel_x, accel_z, fix_taken, fix_x, fix_z,
    /// fix_theta)`, `(n, 7)`: the IMU sample (rad/s, m/s^2, NaN at the first tick) and the fix
    /// that arrived at the tick (when it was taken, s, and its pose; NaN at ticks without one).
    /// NaN without an estimator.
    #[pyo3(get)]
    sensors: Py<PyAny>,
    /// Every event in time order, as dicts (the fields of the log's `/dfmav/events`).
    #[pyo3(get)]
    events: Py<PyAny>,
    /// The run summary, the content of the CLI's `--summary-json` (`None` for a log read back).
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// Where the log was written (a failed run's goes to `<stem>.failed.mcap`), or `None`.
    #[pyo3(get)]
    log: Option<String>,
}

fn block(py: Python<'_>, flat: Vec<f64>, columns: usize) -> PyResult<Py<PyAny>> {
    let rows = flat.len() / columns;
    let array = Array2::from_shape_vec((rows, columns), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py).into_any().unbind())
}

fn column<T: numpy::Element>(py: Python<'_>, values: Vec<T>) -> Py<PyAny> {
    PyArray1::from_vec(py, values).into_any().unbind()
}

impl Run {
    /// Every attribute but `log`, by name.
    fn parts(&self) -> [(&'static str, &Py<PyAny>); 17] {
        [
            ("t", &self.t),
            ("state", &self.state),
            ("measured", &self.measured),
            ("mode", &self.mode),
            ("phase", &self.phase),
            ("phase_names", &self.phase_names),
            ("command", &self.command),
            ("applied", &self.applied),
            ("reference", &self.reference),
            ("contact", &self.contact),
            ("impact_count", &self.impact_count),
            ("estimate", &self.estimate),
            ("estimate_var", &self.estimate_var),
            ("estimator", &self.estimator),
            ("sensors", &self.sensors),
            ("events", &self.events),
            ("summary", &self.summary),
        ]
    }

    /// The `Run` of recorded columns, events converted, and a summary if there is one.
    pub(crate) fn build(
        py: Python<'_>,
        columns: Columns,
        phase_names: &[String],
        summary: Option<&Summary>,
        log: Option<PathBuf>,
    ) -> PyResult<Self> {
        let name = |i: u8| {
            phase_names
                .get(usize::from(i))
                .cloned()
                .unwrap_or_else(|| format!("phase {i}"))
        };
        let events = PyList::empty(py);
        for event in &columns.events {
            events.append(event_dict(py, &Event::of(event, &name))?)?;
        }
        let events = events.into_any().unbind();
        Self::from_parts(py, columns, events, phase_names, summary, log)
    }

    /// The `Run` of columns (whose events are ignored) and events already converted.
    pub(crate) fn from_parts(
        py: Python<'_>,
        columns: Columns,
        events: Py<PyAny>,
        phase_names: &[String],
        summary: Option<&Summary>,
        log: Option<PathBuf>,
    ) -> PyResult<Self> {
        let summary = match summary {
            Some(summary) => to_python(py, summary)?.unbind(),
            None => py.None(),
        };
        Ok(Self {
            t: column(py, columns.t),
            state: block(py, columns.state, 6)?,
            measured: block(py, columns.measured, 6)?,
            mode: column(py, columns.mode),
            phase: column(py, columns.phase),
            phase_names: PyList::new(py, phase_names)?.into_any().unbind(),
            command: block(py, columns.command, 2)?,
            applied: block(py, columns.applied, 2)?,
            reference: block(py, columns.reference, 6)?,
            contact: block(py, columns.contact, 3)?,
            impact_count: column(py, columns.impact_count),
            estimate: block(py, columns.estimate, 6)?,
            estimate_var: block(py, columns.estimate_var, ESTIMATE_VARIANCES)?,
            estimator: block(py, columns.estimator, ESTIMATOR_COLUMNS)?,
            sensors: block(py, columns.sensors, SENSOR_COLUMNS)?,
            events,
            summary,
            log: log.map(|p| p.display().to_string()),
        })
    }
}

#[pymethods]
impl Run {
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.t.bind(py).len()
    }

    /// Pickling: the arrays, events, summary and names as they are (plain data).
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let parts = PyDict::new(py);
        for (name, value) in self.parts() {
            parts.set_item(name, value.bind(py))?;
        }
        parts.set_item("log", &self.log)?;
        Ok((py.get_type::<Self>().getattr("_restore")?, (parts,)))
    }

    /// Rebuilds a pickled run.
    #[staticmethod]
    fn _restore(parts: &Bound<'_, PyDict>) -> PyResult<Self> {
        let get = |name: &str| -> PyResult<Py<PyAny>> {
            parts
                .get_item(name)?
                .map(Bound::unbind)
                .ok_or_else(|| PyValueError::new_err(format!("a pickled Run without `{name}`")))
        };
        let log: Option<String> = match parts.get_item("log")? {
            Some(log) => log.extract()?,
            None => None,
        };
        Ok(Self {
            t: get("t")?,
            state: get("state")?,
            measured: get("measured")?,
            mode: get("mode")?,
            phase: get("phase")?,
            phase_names: get("phase_names")?,
            command: get("command")?,
            applied: get("applied")?,
            reference: get("reference")?,
            contact: get("contact")?,
            impact_count: get("impact_count")?,
            estimate: get("estimate")?,
            estimate_var: get("estimate_var")?,
            estimator: get("estimator")?,
            sensors: get("sensors")?,
            events: get("events")?,
            summary: get("summary")?,
            log,
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let n = self.t.bind(py).len()?;
        let termination = match self.summary.bind(py).get_item("termination") {
            Ok(t) => t.str()?.to_string(),
            Err(_) => "unknown".to_owned(),
        };
        Ok(format!("Run({n} ticks, {termination})"))
    }
}

/// Runs a scenario to its end and returns the `Run` (every tick as NumPy arrays, the events,
/// the summary). With `log`, writes the MCAP log there (refusing to replace a file unless
/// `force`; a failed run's log goes to `<stem>.failed.mcap`, named by `Run.log`). The GIL is
/// released while the simulation runs.
#[pyfunction]
#[pyo3(signature = (scenario, log = None, *, force = false))]
pub(crate) fn run(
    py: Python<'_>,
    scenario: &Bound<'_, Scenario>,
    log: Option<PathBuf>,
    force: bool,
) -> PyResult<Run> {
    let scenario = &scenario.get().inner;
    let mut columns = Columns::with_capacity(
        checked_ticks(scenario)?,
        scenario.config.estimator.is_some(),
    );
    let options = RunOptions {
        log,
        force,
        ..RunOptions::default()
    };
    let report = py
        .detach(|| dfmav_scenario::run_recorded(scenario, options, &mut columns))
        .map_err(|e| run_error(py, &e))?;
    Run::build(
        py,
        columns,
        &scenario.phase_names,
        Some(&report.summary),
        report.log,
    )
}
