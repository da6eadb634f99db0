//! pyo3 bindings: thin conversions between numpy/Python values and the Rust core.
use pyo3::prelude::*;

mod swarm;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    swarm::register(m)?;
    Ok(())
}
