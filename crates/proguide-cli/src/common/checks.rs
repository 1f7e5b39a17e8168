//! Checks shared by the commands that read ProMPs and task files.

use anyhow::{bail, Result};
use proguide::io::{self, TaskFile};
use proguide::objective::TrajectoryCost;
use proguide::ProMp;
use serde_json::Value;
use std::path::Path;

/// Check an output path before any work (its folder exists and accepts files).
pub fn check_out(path: &Path) -> Result<()> {
    io::check_output(path).map_err(anyhow::Error::from)
}

/// Refuse to write a result with a missing or non-finite number (serde_json
/// writes NaN and infinity as `null`); names the field.
pub fn check_no_null(v: &Value, at: &str) -> Result<()> {
    match v {
        Value::Null => bail!("{at}: a value is not finite (it would be written as null)"),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, x)| check_no_null(x, &format!("{at}[{i}]"))),
        Value::Object(o) => o.iter().try_for_each(|(k, x)| {
            check_no_null(
                x,
                &if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                },
            )
        }),
        _ => Ok(()),
    }
}

/// Load a task file and check it against a ProMP.
pub fn load_task(task: &std::path::Path, p: &ProMp) -> Result<(TaskFile, TrajectoryCost)> {
    let t = TaskFile::read(task)?;
    if t.steps != p.steps() {
        bail!(
            "{}: steps = {} but the ProMP has {} steps (fit it with --steps {})",
            task.display(),
            t.steps,
            p.steps(),
            t.steps
        );
    }
    let objs = t.objectives().map_err(|e| e.in_file(task))?;
    let cost = TrajectoryCost::new(p.basis(), p.steps(), p.dofs(), objs)
        .map_err(|e| anyhow::anyhow!("{}: {e}", task.display()))?;
    Ok((t, cost))
}

pub fn check_positive(name: &str, v: Option<f64>) -> Result<()> {
    if let Some(v) = v {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name}: must be a positive number, got {v}");
        }
        if v > proguide::limits::MAX_ABS_VALUE {
            bail!(
                "{name}: {v:e} is too large (at most {:e}, proguide::limits::MAX_ABS_VALUE)",
                proguide::limits::MAX_ABS_VALUE
            );
        }
    }
    Ok(())
}

/// An `OptimConfig` error with the flag that set the field, when a flag did.
pub fn config_error(e: proguide::Error, flags: &[(&str, &str, bool)]) -> anyhow::Error {
    if let proguide::Error::Invalid { field, message } = &e {
        if let Some((_, flag, _)) = flags.iter().find(|(f, _, given)| *given && f == field) {
            return anyhow::anyhow!("{flag}: {message}");
        }
        return anyhow::anyhow!("{field}: {message}");
    }
    e.into()
}
