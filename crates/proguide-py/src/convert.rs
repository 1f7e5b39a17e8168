//! Errors, the panic guard and array conversions shared by every binding.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// A library error as a Python exception: file errors are `OSError`
/// (`FileNotFoundError`, `PermissionError`, `FileExistsError` where the
/// operating system says so), everything else (shapes, values, malformed
/// files, numerical failures) `ValueError`. The message is the library's.
pub(crate) fn err(e: proguide::Error) -> PyErr {
    let msg = e.to_string();
    match &e {
        proguide::Error::Io { source, .. } => match source.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            std::io::ErrorKind::AlreadyExists => PyFileExistsError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        proguide::Error::Network { .. } => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// [`err`] with the library's field names replaced by the Python parameter
/// names (`renames`: `(library field, Python name)`), e.g. `basis.n` ->
/// `n_basis`.
pub(crate) fn err_named(e: proguide::Error, renames: &[(&str, &str)]) -> PyErr {
    match e {
        proguide::Error::Invalid { field, message } => {
            let field = renames
                .iter()
                .find(|(lib, _)| *lib == field)
                .map(|(_, py)| py.to_string())
                .unwrap_or(field);
            PyValueError::new_err(format!("{field}: {message}"))
        }
        proguide::Error::Dimension {
            what,
            expected,
            found,
            unit,
            ..
        } => {
            let what = renames
                .iter()
                .find(|(lib, _)| *lib == what)
                .map(|(_, py)| py.to_string())
                .unwrap_or(what);
            PyValueError::new_err(format!("{what}: expected {expected} {unit}, got {found}"))
        }
        other => err(other),
    }
}

/// Run a binding's body so that no Rust panic reaches Python: a panic (a bug
/// in proguide) becomes a `RuntimeError` naming it, instead of PyO3's
/// `PanicException` (a `BaseException` that `except Exception` does not catch).
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(PyRuntimeError::new_err(format!(
                "internal error in proguide (please report it): {what}"
            )))
        }
    }
}

/// A value error naming a parameter.
pub(crate) fn value_error(field: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{field}: {message}"))
}

/// A 1-D array's values, in order.
pub(crate) fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// A 2-D array's values, row-major, with its shape.
pub(crate) fn vec2(a: &PyReadonlyArray2<'_, f64>) -> (Vec<f64>, usize, usize) {
    let v = a.as_array();
    let (r, c) = v.dim();
    (v.iter().copied().collect(), r, c)
}

/// A vector as a 1-D array (the buffer is moved, not copied).
pub(crate) fn arr1(py: Python<'_>, v: Vec<f64>) -> Bound<'_, PyArray1<f64>> {
    PyArray1::from_owned_array(py, Array1::from_vec(v))
}

/// A row-major buffer as a `rows x cols` array.
pub(crate) fn arr2(
    py: Python<'_>,
    v: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let a = Array2::from_shape_vec((rows, cols), v)
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: array shape: {e}")))?;
    Ok(PyArray2::from_owned_array(py, a))
}

/// A row-major buffer as an `a x b x c` array.
pub(crate) fn arr3(
    py: Python<'_>,
    v: Vec<f64>,
    a: usize,
    b: usize,
    c: usize,
) -> PyResult<Bound<'_, PyArray3<f64>>> {
    let x = Array3::from_shape_vec((a, b, c), v)
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: array shape: {e}")))?;
    Ok(PyArray3::from_owned_array(py, x))
}

/// A JSON value as a Python object (through the `json` module, so that
/// nested objects become dicts and lists).
pub(crate) fn json_to_py<'py>(
    py: Python<'py>,
    v: &serde_json::Value,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: JSON: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Check that every value is finite; the error names `field`.
pub(crate) fn finite(field: &str, v: &[f64]) -> PyResult<()> {
    proguide::error::check_finite(field, v).map_err(err)
}
