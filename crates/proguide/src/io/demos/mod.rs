//! Demonstration files (docs/formats.md, contract): CSV long format, the
//! environment-tagged JSON dataset, and NPY arrays.
//!
//! Every reader validates what it reads and reports problems as
//! [`Error::Parse`] naming the file and the line (CSV), the field (JSON, e.g.
//! `environments[3].demos[1][17]`) or the array element (NPY). Readers never
//! panic on malformed input.
//!
//! * **CSV**: header `demo,t,<dof names...>`; `demo` is an integer id, the
//!   rows of one demonstration are consecutive; `t` is any strictly increasing
//!   number within a demonstration (the time stamps, kept in [`Demo::times`]:
//!   with [`PhaseRule::Index`](crate::promp::PhaseRule) they only order the
//!   samples). Every demonstration needs at least 2 samples. Lines are
//!   1-based, the header is line 1. Blank lines are skipped.
//! * **JSON dataset**: `{"dof_names": [..], "environments": [{"env": [..],
//!   "demos": [[[x, y], ...], ...], "times": [[t, ...], ...]}, ...]}`.
//!   `dof_names` is optional (default `x0, x1, ...`, with the DoF count taken
//!   from the first point); `times` is optional (one strictly increasing
//!   array per demonstration). Entries with identical `env` vectors are
//!   merged into one environment ([`EnvDemoSet::merged`] counts them).
//!   Duplicate keys are errors; other keys are ignored, so writers may add
//!   metadata.
//! * **NPY**: a float64 (`<f8` or `>f8`) array of shape
//!   `(n_demos, n_steps, n_dofs)`, C or Fortran order; DoF names `x0, x1, ...`;
//!   no time stamps.
//!
//! Sizes are checked against [`crate::limits`] before anything of that size
//! is allocated; numbers must be finite and at most
//! [`MAX_ABS_VALUE`](crate::limits::MAX_ABS_VALUE) in magnitude.

mod csv;
mod json;
mod npy;

pub use csv::{parse_demos_csv, parse_demos_csv_bytes, read_demos_csv, write_demos_csv};
pub(crate) use json::number_array;
pub use json::{
    env_dataset_from_bytes, env_dataset_from_json, env_dataset_to_json, read_env_dataset,
    write_env_dataset,
};
pub use npy::{parse_demos_npy, read_demos_npy, write_demos_npy};

use crate::error::{Error, Result};
use crate::promp::Demo;
use std::path::Path;

/// Demonstrations that share DoF names (one task, no environment tags).
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSet {
    /// Names of the DoFs, one per column.
    pub dof_names: Vec<String>,
    /// The demonstrations, in file order.
    pub demos: Vec<Demo>,
}

/// Environment-tagged demonstrations (paper §4): for each environment its
/// vector `e_m` and its demonstrations.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvDemoSet {
    /// Names of the DoFs.
    pub dof_names: Vec<String>,
    /// `(environment vector, demonstrations)` per distinct environment, in
    /// the order of first appearance in the file.
    pub envs: Vec<(Vec<f64>, Vec<Demo>)>,
    /// How many entries of the file repeated an earlier entry's environment
    /// vector and were merged into it (their demonstrations appended).
    pub merged: usize,
}

impl EnvDemoSet {
    /// All demonstrations of all environments, flattened in file order.
    pub fn flatten(&self) -> DemoSet {
        DemoSet {
            dof_names: self.dof_names.clone(),
            demos: self
                .envs
                .iter()
                .flat_map(|(_, d)| d.iter().cloned())
                .collect(),
        }
    }
}

/// Read demonstrations, choosing the format by the file extension:
/// `.csv` (long format), `.json` (environment dataset; the demonstrations of
/// all environments are flattened) or `.npy`.
pub fn read_demos(path: &Path) -> Result<DemoSet> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "csv" => read_demos_csv(path),
        "json" => Ok(read_env_dataset(path)?.flatten()),
        "npy" => read_demos_npy(path),
        _ => Err(Error::parse(
            path,
            "file name",
            format!(
                "unknown demonstration format {:?}: expected a .csv, .json or .npy file",
                ext
            ),
        )),
    }
}

fn check_set(field: &str, dof_names: &[String], demos: &[Demo]) -> Result<()> {
    let d = dof_names.len();
    if d == 0 {
        return Err(Error::invalid(format!("{field}dof_names"), "no DoF names"));
    }
    for (i, demo) in demos.iter().enumerate() {
        if demo.dofs != d || demo.points.len() % d != 0 {
            return Err(Error::invalid(
                format!("{field}demos[{i}]"),
                format!(
                    "has {} DoFs ({} values), expected {d} (one per DoF name)",
                    demo.dofs,
                    demo.points.len()
                ),
            ));
        }
        if let Some(k) = demo.points.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("{field}demos[{i}][{}]", k / d),
                format!("value {} is not finite", demo.points[k]),
            ));
        }
        if let Some(ts) = &demo.times {
            if ts.len() != demo.len() || ts.windows(2).any(|w| !(w[1] > w[0])) {
                return Err(Error::invalid(
                    format!("{field}demos[{i}].times"),
                    "time stamps must be one per sample and strictly increasing",
                ));
            }
            crate::error::check_finite(&format!("{field}demos[{i}].times"), ts)?;
        }
    }
    Ok(())
}
