//! The files every training run writes (`train`, `reproduce particle`,
//! `reproduce arm`): its mapping models, its initial demonstrations and the
//! held-out table of its report.

use crate::common::output::g;
use anyhow::Result;
use proguide::mapping::MappingModel;
use proguide::selfimprove::LoopResult;
use proguide::task::Task;
use std::path::Path;

/// `model.json` (and `model.npz` when `npz`) of the loop's GPR+PRO mapping,
/// and `model_gpr_only.json` of its baseline, both with the task's info.
pub fn write_models(dir: &Path, task: &dyn Task, result: &LoopResult, npz: bool) -> Result<()> {
    let model = MappingModel::of_task(task, result.mapping.clone())?;
    model.save(&dir.join("model.json"))?;
    if npz {
        model.save_npz(&dir.join("model.npz"))?;
    }
    MappingModel::of_task(task, result.baseline.clone())?.save(&dir.join("model_gpr_only.json"))?;
    Ok(())
}

/// `demonstrations.json`: a run's initial 2-D demonstrations as an
/// environment-tagged dataset (x, y), so that they can be inspected and
/// reused (e.g. with a task file).
pub fn write_demonstrations<'a>(
    dir: &Path,
    envs: impl Iterator<Item = (Vec<f64>, &'a [Vec<[f64; 2]>])>,
) -> Result<()> {
    let set = proguide::io::EnvDemoSet {
        dof_names: vec!["x".into(), "y".into()],
        merged: 0,
        envs: envs
            .map(|(e, ds)| {
                (
                    e,
                    ds.iter()
                        .map(|d| proguide::promp::Demo::from_points2(d))
                        .collect(),
                )
            })
            .collect(),
    };
    proguide::io::write_env_dataset(&dir.join("demonstrations.json"), &set)?;
    Ok(())
}

/// The Markdown table comparing the methods on the held-out set: a header
/// of `columns` after `method`, one row per `(name, values)`.
pub fn methods_table(columns: &[&str], rows: &[(&str, Vec<f64>)]) -> String {
    let mut t = format!("| method | {} |\n|---|", columns.join(" | "));
    t.push_str(&"---|".repeat(columns.len()));
    t.push('\n');
    for (name, values) in rows {
        let cells: Vec<String> = values.iter().map(|v| g(*v)).collect();
        t.push_str(&format!("| {name} | {} |\n", cells.join(" | ")));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_table_is_the_reports_markdown() {
        // Values as `g` prints them: four significant digits, 0 as "0".
        let t = methods_table(
            &["success rate", "end error"],
            &[("A", vec![0.5, 0.25]), ("B", vec![1.0, 0.0])],
        );
        assert_eq!(
            t,
            "| method | success rate | end error |\n|---|---|---|\n| A | 0.5000 | 0.2500 |\n| B | 1.000 | 0 |\n"
        );
    }
}
