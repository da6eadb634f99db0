//! pyo3 bindings: thin conversions between numpy/Python values and the Rust core.
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::error::Error;

mod physics;
mod planning;
mod swarm;

/// The one conversion of core errors into Python exceptions: a bad input is a `ValueError`
/// naming the field, a file problem an `OSError`.
pub(crate) fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Invalid { .. } => PyValueError::new_err(e.to_string()),
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    physics::register(m)?;
    planning::register(m)?;
    swarm::register(m)?;
    Ok(())
}
