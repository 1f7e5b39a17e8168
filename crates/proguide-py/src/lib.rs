//! Python bindings of proguide: the native module `proguide._native`, which
//! the pure-Python package `proguide` (python/proguide) wraps. See
//! docs/python.md.
//!
//! Every entry point runs inside [`convert::guard`], so a Rust panic becomes
//! a `RuntimeError` rather than crossing into Python; library errors become
//! `ValueError` (shapes, values, malformed files) or `OSError` (files) with
//! the library's message. Long computations release the GIL.

#![warn(missing_docs)]

use pyo3::prelude::*;

mod batch;
mod convert;
mod guide;
mod mapping;
mod model;
mod optimize;
mod promp;
mod robot;

/// Panic inside the guard (for the test that no panic reaches Python).
#[pyfunction]
fn _panic_for_test() -> PyResult<()> {
    convert::guard(|| -> PyResult<()> { panic!("a deliberate panic for the test suite") })
}

/// The id of the process that loaded the module.
static LOADED_BY: std::sync::OnceLock<u32> = std::sync::OnceLock::new();

/// Whether this process is a fork of the one that loaded the module (a
/// `multiprocessing` worker started by fork): there, rayon's pool may have
/// been started before the fork and has no threads, so nothing may use it.
pub(crate) fn forked() -> bool {
    LOADED_BY
        .get()
        .is_some_and(|&pid| pid != std::process::id())
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let _ = LOADED_BY.set(std::process::id());
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<promp::PyProMp>()?;
    m.add_class::<model::PyMapping>()?;
    m.add_class::<mapping::PyTrainer>()?;
    m.add_class::<robot::PyRobot>()?;
    m.add_class::<guide::PyGuide>()?;
    m.add_class::<guide::PyMappedGuide>()?;
    m.add_function(wrap_pyfunction!(promp::read_demos, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::optimize, m)?)?;
    m.add_function(wrap_pyfunction!(mapping::train_particle, m)?)?;
    m.add_function(wrap_pyfunction!(mapping::train_arm, m)?)?;
    m.add_function(wrap_pyfunction!(mapping::train_declared, m)?)?;
    m.add_function(wrap_pyfunction!(mapping::run_job, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add(
        "ObjectiveError",
        m.py().get_type::<optimize::ObjectiveError>(),
    )?;
    Ok(())
}
