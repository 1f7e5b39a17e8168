//! The paper's experiments as library functions: they compute results;
//! the command line writes files, plots and reports around them.

use crate::error::{Error, Result};
use crate::promp::{environment_statistics_with_floor, Demo, FitConfig};
use crate::selfimprove::Dataset;
use serde::{Deserialize, Serialize};

pub mod arm;
pub mod beam;
pub mod declared;
pub mod fig3;
pub mod fig4;
pub mod particle;
pub mod teleop;

/// Where the initial dataset came from (reported in `summary.json`,
/// `report.md` and the plot titles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// `"simulated demonstrator"` or the dataset file's path.
    pub source: String,
    /// Environments of the initial dataset (after merging identical ones).
    pub environments: usize,
    /// Demonstrations in all.
    pub demonstrations: usize,
    /// Dataset entries merged into an earlier entry with the same environment vector.
    pub merged_entries: usize,
    /// Demonstrations whose first point lies farther than the success
    /// tolerance from the environment's start.
    pub far_from_start: usize,
}

impl DataInfo {
    /// One line for titles and reports, e.g. `"simulated demonstrator: 30
    /// environments, 90 demonstrations"`.
    pub fn describe(&self) -> String {
        format!(
            "{}: {} environments, {} demonstrations",
            self.source, self.environments, self.demonstrations
        )
    }
}

/// A user's environment-tagged demonstrations as a run uses them.
#[derive(Debug, Clone, Copy)]
pub struct UserData<'a> {
    /// Per environment: its vector and its demonstrations (identical
    /// environments already merged by the reader).
    pub set: &'a [(Vec<f64>, Vec<Demo>)],
    /// What to call the data in reports (the file's path).
    pub source: &'a str,
    /// Entries the reader merged into an earlier one with the same environment.
    pub merged_entries: usize,
    /// Variance floor that lets an environment have a single demonstration
    /// (`train --init-var V`); without it such an environment is an error.
    pub init_var: Option<f64>,
}

/// Per-environment weight means and variances (paper §4) of an
/// environment-tagged dataset, checked against a task: every environment
/// has `env_dim` values, every demonstration `dofs` DoFs, and at least two
/// demonstrations unless `init_var` floors the variances
/// ([`environment_statistics_with_floor`]); errors name the environment
/// (`environments[i].env`, `environments[i].demos[j]`). `describe_env`
/// says what the task expects (e.g. `"4 values [xc, yc, xg, yg]"`).
pub fn task_dataset(
    set: &[(Vec<f64>, Vec<Demo>)],
    fit: &FitConfig,
    init_var: Option<f64>,
    env_dim: usize,
    dofs: usize,
    describe_env: &dyn Fn(usize) -> String,
) -> Result<Dataset> {
    if set.is_empty() {
        return Err(Error::invalid(
            "environments",
            "the dataset has no environments",
        ));
    }
    for (i, (env, demos)) in set.iter().enumerate() {
        if env.len() != env_dim {
            return Err(Error::invalid(
                format!("environments[{i}].env"),
                describe_env(env.len()),
            ));
        }
        if demos.is_empty() {
            return Err(Error::invalid(
                format!("environments[{i}].demos"),
                "no demonstrations",
            ));
        }
        if let Some(j) = demos.iter().position(|d| d.dofs != dofs) {
            return Err(Error::invalid(
                format!("environments[{i}].demos[{j}]"),
                format!("the task needs {dofs} DoFs, got {}", demos[j].dofs),
            ));
        }
    }
    let stats = environment_statistics_with_floor(set, fit, init_var)?;
    let mut out: Dataset = (Vec::new(), Vec::new(), Vec::new());
    for (e, m, v) in stats {
        out.0.push(e);
        out.1.push(m);
        out.2.push(v);
    }
    Ok(out)
}

/// Median of a slice (NaN-free input; the mean of the two middle values for even lengths).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn median_odd_even() {
        assert_eq!(super::median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(super::median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
