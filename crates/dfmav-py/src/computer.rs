//! `dfmav.FlightComputer`: the Rust flight computer on its own, against a plant written in
//! Python.

use dfmav_control::{SensorFrame, Telemetry};
use dfmav_sim::MAX_PHASES;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::state_from;
use crate::scenario::Scenario;

/// The flight computer of a scenario (its vehicle's nominal parameters, gains, limits, plan and
/// tick period), exactly as the simulator runs it, fed by the caller.
#[pyclass(module = "dfmav")]
pub struct FlightComputer {
    inner: dfmav_control::FlightComputer<f64, MAX_PHASES>,
    phase_names: Vec<String>,
}

/// `(x, xdot, z, zdot, theta, thetadot)` of a state as a dict.
pub(crate) fn state_dict<'py>(
    py: Python<'py>,
    s: &dfmav_model::State<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in dfmav_model::STATE_NAMES.into_iter().zip(s.to_array()) {
        d.set_item(name, value)?;
    }
    Ok(d)
}

fn contact_dict<'py>(
    py: Python<'py>,
    s: &dfmav_model::ContactState<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in [
        ("theta", s.theta),
        ("thetadot", s.thetadot),
        ("beta", s.beta),
        ("betadot", s.betadot),
    ] {
        d.set_item(name, value)?;
    }
    Ok(d)
}

/// The telemetry of the last evaluation as a dict.
pub(crate) fn telemetry_dict<'py>(
    py: Python<'py>,
    t: &Telemetry<f64>,
    phase_names: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time_nanos", t.time_nanos)?;
    d.set_item("ticks", t.ticks)?;
    d.set_item("interrupt", t.interrupt)?;
    d.set_item("mode", t.mode.name())?;
    d.set_item("phase", phase_names.get(usize::from(t.phase)))?;
    d.set_item("phase_index", t.phase)?;
    d.set_item("phase_entered_nanos", t.phase_entered_nanos)?;
    let law = PyDict::new(py);
    law.set_item("value", t.law.value)?;
    law.set_item("rate", t.law.rate)?;
    law.set_item("accel", t.law.accel)?;
    law.set_item("jerk", t.law.jerk)?;
    d.set_item("law", law)?;
    d.set_item("reference", state_dict(py, &t.reference)?)?;
    d.set_item("contact_reference", contact_dict(py, &t.contact_reference)?)?;
    d.set_item(
        "reference_input",
        (t.reference_input.thrust, t.reference_input.flap),
    )?;
    d.set_item("error", state_dict(py, &t.error)?)?;
    d.set_item("contact_error", contact_dict(py, &t.contact_error)?)?;
    d.set_item("command", (t.command.thrust, t.command.flap))?;
    d.set_item("lateral_force", t.lateral_force)?;
    d.set_item("safe_command", t.safe_command)?;
    let faults: Vec<&str> = t.faults.iter().map(|f| f.name()).collect();
    d.set_item("faults", faults)?;
    d.set_item("new_fault", t.new_fault.map(|f| f.name()))?;
    d.set_item("impacts", t.impacts)?;
    d.set_item("rebound", t.rebound)?;
    let count = usize::from(t.transitions).min(t.entered.len());
    let entered: Vec<Option<&String>> = t
        .entered
        .iter()
        .take(count)
        .map(|&p| phase_names.get(usize::from(p)))
        .collect();
    d.set_item("entered", entered)?;
    Ok(d)
}

impl FlightComputer {
    fn frame(
        t_ns: i64,
        state: &Bound<'_, PyAny>,
        contact: bool,
        impact_count: u32,
    ) -> PyResult<SensorFrame<f64>> {
        Ok(SensorFrame {
            time_nanos: t_ns,
            state: state_from("state", state)?,
            contact,
            impact_count,
            imu: None,
            fix: None,
        })
    }
}

#[pymethods]
impl FlightComputer {
    /// The flight computer of `scenario`.
    #[new]
    fn new(scenario: &Bound<'_, Scenario>) -> PyResult<Self> {
        let scenario = &scenario.get().inner;
        let inner = dfmav_control::FlightComputer::new(&scenario.config.controller_config())
            .map_err(|e| PyValueError::new_err(format!("the flight computer rejects it: {e}")))?;
        Ok(Self {
            inner,
            phase_names: scenario.phase_names.clone(),
        })
    }

    /// The periodic evaluation at `t_ns` (expected at `first + k * tick_ns`; off that grid it
    /// still runs but raises the `timing` fault): the measured state `(x, xdot, z, zdot,
    /// theta, thetadot)`, the contact sensor and the latched impact counter in, the command
    /// `(u_M, u_F)` in N and rad out, always finite and inside the input box. A non-finite or
    /// implausible state raises the `invalid_measurement` fault and gives the safe command.
    ///
    /// Raises `ValueError` or `TypeError` for a state that is not 6 numbers.
    fn tick(
        &mut self,
        t_ns: i64,
        state: &Bound<'_, PyAny>,
        contact: bool,
        impact_count: u32,
    ) -> PyResult<(f64, f64)> {
        let frame = Self::frame(t_ns, state, contact, impact_count)?;
        let command = self.inner.tick(&frame);
        Ok((command.thrust, command.flap))
    }

    /// The off-grid evaluation at a contact-sensor edge (a release between two ticks); the
    /// periodic schedule is left as it is. Arguments and result as for `tick`.
    fn interrupt(
        &mut self,
        t_ns: i64,
        state: &Bound<'_, PyAny>,
        contact: bool,
        impact_count: u32,
    ) -> PyResult<(f64, f64)> {
        let frame = Self::frame(t_ns, state, contact, impact_count)?;
        let command = self.inner.interrupt(&frame);
        Ok((command.thrust, command.flap))
    }

    /// What happened in the last evaluation: mode, phase, time law, references, errors,
    /// command, faults.
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        telemetry_dict(py, self.inner.telemetry(), &self.phase_names)
    }

    /// The current phase's name.
    #[getter]
    fn phase(&self) -> String {
        let index = self.inner.supervisor().phase();
        self.phase_names
            .get(usize::from(index))
            .cloned()
            .unwrap_or_else(|| format!("phase {index}"))
    }

    /// The current phase's index.
    #[getter]
    fn phase_index(&self) -> u8 {
        self.inner.supervisor().phase()
    }

    /// The names of every fault raised so far.
    #[getter]
    fn faults(&self) -> Vec<&'static str> {
        self.inner
            .supervisor()
            .faults()
            .iter()
            .map(|f| f.name())
            .collect()
    }

    /// The tick period, ns.
    #[getter]
    fn tick_ns(&self) -> i64 {
        self.inner.period_nanos()
    }

    /// The safe command `(u_M, u_F)`: hover thrust, flap neutral.
    fn safe_command(&self) -> (f64, f64) {
        let c = self.inner.safe_command();
        (c.thrust, c.flap)
    }
}
