//! `dfmav.Simulator`: the simulation one controller period at a time, with the built-in
//! controller or a command from Python.

use dfmav_model::Input;
use dfmav_sim::Both;
use dfmav_sim::{Controller, Outcome, Simulation, SummaryBuilder};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Mutex, MutexGuard};

use crate::convert::{finite, to_python};
use crate::errors::sim_error;
use crate::run::{Columns, Run, checked_ticks};
use crate::scenario::Scenario;

/// Step-by-step access to a scenario's simulation: the same plant, sub-stepping, impacts,
/// resets, sensors and actuators as `dfmav.run`, one controller period per `step`.
///
/// With `controller="builtin"` the Rust flight computer computes each command (`step()`
/// without arguments reproduces `dfmav.run` exactly). With `controller="external"` each
/// `step(u_M, u_F)` applies the caller's command through the actuators (saturation, lag, rate
/// limit) and holds it over the period; there is no extra evaluation at a release.
#[pyclass(module = "dfmav")]
pub struct Simulator {
    /// In a mutex because a Python class must be `Sync` and the simulation is only `Send` (its
    /// progress callback); `&mut self` methods reach it without locking.
    simulation: Mutex<Simulation>,
    external: bool,
    summary: SummaryBuilder,
    columns: Columns,
    phase_names: Vec<String>,
}

fn poisoned<T>(_: T) -> PyErr {
    PyRuntimeError::new_err("the simulation failed in another thread")
}

impl Simulator {
    fn simulation(&self) -> PyResult<MutexGuard<'_, Simulation>> {
        self.simulation.lock().map_err(poisoned)
    }

    fn outcome(&self) -> PyResult<Outcome> {
        self.simulation()?.outcome().ok_or_else(|| {
            PyRuntimeError::new_err("the run has not ended yet: step() until `done`")
        })
    }
}

#[pymethods]
impl Simulator {
    /// A simulation of `scenario` at time 0; `controller` is `"builtin"` or `"external"`.
    #[new]
    #[pyo3(signature = (scenario, controller = "builtin"))]
    fn new(py: Python<'_>, scenario: &Bound<'_, Scenario>, controller: &str) -> PyResult<Self> {
        let external = match controller {
            "builtin" => false,
            "external" => true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "controller must be \"builtin\" or \"external\", not {other:?}"
                )));
            }
        };
        let scenario = &scenario.get().inner;
        let ticks = checked_ticks(scenario)?;
        let simulation = Simulation::new(scenario.config.clone()).map_err(|e| sim_error(py, &e))?;
        Ok(Self {
            simulation: Mutex::new(simulation),
            external,
            summary: SummaryBuilder::new(scenario.phase_names.clone()),
            columns: Columns::with_capacity(
                ticks.min(1 << 16),
                scenario.config.estimator.is_some(),
            ),
            phase_names: scenario.phase_names.clone(),
        })
    }

    /// The frame the flight computer sees at the next tick: `t_ns` (int, ns), `t` (s), `state`
    /// (the measured `(x, xdot, z, zdot, theta, thetadot)`, after delay, bias, noise and
    /// quantisation), `contact` (the contact sensor) and `impact_count` (the latched impact
    /// counter). Calling it twice before `step` gives the same frame. `None` once `done`.
    fn sensors<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(frame) = self.simulation.get_mut().map_err(poisoned)?.sense() else {
            return Ok(None);
        };
        let s = frame.state;
        let d = PyDict::new(py);
        d.set_item("t_ns", frame.time_nanos)?;
        d.set_item("t", frame.time_nanos as f64 * 1e-9)?;
        d.set_item("state", PyArray1::from_slice(py, &s.to_array()))?;
        d.set_item("contact", frame.contact)?;
        d.set_item("impact_count", frame.impact_count)?;
        Ok(Some(d))
    }

    /// Advances one controller period and returns `done`. The built-in controller takes no
    /// command; the external one needs both `u_M` (N) and `u_F` (rad), finite (they are
    /// saturated to the input box by the actuators). After the end it does nothing.
    ///
    /// Raises `TypeError` for a missing or unexpected command, `ValueError` for a non-finite
    /// one.
    #[pyo3(signature = (u_M = None, u_F = None))]
    #[allow(non_snake_case, reason = "the paper's symbols u_M and u_F")]
    fn step(&mut self, py: Python<'_>, u_M: Option<f64>, u_F: Option<f64>) -> PyResult<bool> {
        let controller = match (self.external, u_M, u_F) {
            (false, None, None) => Controller::Builtin,
            (false, _, _) => {
                return Err(PyTypeError::new_err(
                    "the built-in controller computes its own command: call step() without u_M and u_F",
                ));
            }
            (true, Some(thrust), Some(flap)) => Controller::External(Input {
                thrust: finite("u_M", thrust)?,
                flap: finite("u_F", flap)?,
            }),
            (true, _, _) => {
                return Err(PyTypeError::new_err(
                    "an external controller must give both u_M (N) and u_F (rad)",
                ));
            }
        };
        let simulation = self.simulation.get_mut().map_err(poisoned)?;
        let mut recorder = Both(&mut self.summary, &mut self.columns);
        let outcome = simulation
            .step(controller, &mut recorder)
            .map_err(|e| sim_error(py, &e))?;
        Ok(outcome.is_some())
    }

    /// `True` once the run has ended (its duration reached, or a plant failure).
    #[getter]
    fn done(&self) -> PyResult<bool> {
        Ok(self.simulation()?.outcome().is_some())
    }

    /// Time of the next tick, s (the end time once `done`).
    #[getter]
    fn t(&self) -> PyResult<f64> {
        Ok(self.simulation()?.time_nanos() as f64 * 1e-9)
    }

    /// Time of the next tick, ns.
    #[getter]
    fn t_ns(&self) -> PyResult<i64> {
        Ok(self.simulation()?.time_nanos())
    }

    /// The controller period, ns.
    #[getter]
    fn tick_ns(&self) -> PyResult<i64> {
        Ok(self.simulation()?.config().tick_nanos)
    }

    /// The built-in flight computer's telemetry of its last evaluation (meaningless with an
    /// external controller).
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::computer::telemetry_dict(py, &self.simulation()?.telemetry(), &self.phase_names)
    }

    /// The run summary (the CLI's `--summary-json`), once `done`.
    ///
    /// Raises `RuntimeError` before the end.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let outcome = self.outcome()?;
        to_python(py, &self.summary.clone().finish(&outcome))
    }

    /// The whole run as a `Run` (as `dfmav.run` returns it), once `done`.
    ///
    /// Raises `RuntimeError` before the end.
    fn result(&self, py: Python<'_>) -> PyResult<Run> {
        let outcome = self.outcome()?;
        let summary = self.summary.clone().finish(&outcome);
        Run::build(
            py,
            self.columns.clone(),
            &self.phase_names,
            Some(&summary),
            None,
        )
    }
}
