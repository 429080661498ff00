//! Python bindings of dfmav (built with maturin; see the crate's `pyproject.toml`).
use pyo3::prelude::*;

/// The dfmav Python module.
#[pymodule]
mod dfmav {
    use pyo3::prelude::*;

    /// The version of the Rust crates behind this module.
    #[pyfunction]
    fn version() -> &'static str {
        env!("CARGO_PKG_VERSION")
    }
}
