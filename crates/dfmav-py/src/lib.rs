//! Python bindings of the dfmav simulator, built with maturin (`pyproject.toml` beside this
//! crate; `scripts/setup-python.sh` builds them into the project's virtualenv). `docs/python.md`
//! is the user's guide; `python/dfmav/__init__.pyi` holds the type stubs.
//!
//! ```python
//! import dfmav
//! sc = dfmav.Scenario.load("scenarios/paper_dock_undock.toml")
//! run = dfmav.run(sc.with_overrides({"vehicle.wall_position": 5.05}))
//! print(run.state[-1], run.summary["impacts"][0]["t"])
//! ```

mod computer;
mod convert;
mod errors;
mod log_reader;
mod run;
mod scenario;
mod simulator;
mod sweep;

use pyo3::prelude::*;

/// The version of the Rust crates behind this module.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The `dfmav` Python module.
#[pymodule]
fn dfmav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<errors::ScenarioError>())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<run::Run>()?;
    m.add_class::<computer::FlightComputer>()?;
    m.add_class::<simulator::Simulator>()?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(log_reader::read_log, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(log_reader::_schema_fields, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
