//! The learning curves every training run writes (`learning_curves.csv`).

use crate::common::output::{self, f};
use anyhow::Result;
use proguide::selfimprove::EnvRecord;
use std::path::Path;

/// The learning curves of a self-improvement loop: `(name, values)` of
/// GPR+PRO start error, end error and clearance, then GPR-only, and their
/// running means over 50.
pub type LoopCurves = (Vec<(&'static str, Vec<f64>)>, Vec<Vec<f64>>);

/// Write `learning_curves.csv` for the records of a loop (one row per
/// inference: the environment, `solved`, `pro_iterations`, `dataset_size`
/// when asked, the metrics, their running means) and return the curves to
/// plot ([`LoopCurves`]).
pub fn write_loop_curves_csv(
    dir: &Path,
    r: &[EnvRecord],
    env_names: &[&str],
    dataset_size: bool,
) -> Result<LoopCurves> {
    let col = |f: &dyn Fn(&EnvRecord) -> f64| -> Vec<f64> { r.iter().map(f).collect() };
    let series = vec![
        ("gpr_pro_start_error", col(&|e| e.gpr_pro.start_error)),
        ("gpr_pro_end_error", col(&|e| e.gpr_pro.end_error)),
        ("gpr_pro_clearance", col(&|e| e.gpr_pro.clearance)),
        ("gpr_only_start_error", col(&|e| e.gpr_only.start_error)),
        ("gpr_only_end_error", col(&|e| e.gpr_only.end_error)),
        ("gpr_only_clearance", col(&|e| e.gpr_only.clearance)),
    ];
    let means: Vec<Vec<f64>> = series
        .iter()
        .map(|(_, v)| proguide::selfimprove::running_mean(v, 50))
        .collect();
    let mut header = vec!["inference"];
    header.extend(env_names);
    header.extend(["solved", "pro_iterations"]);
    if dataset_size {
        header.push("dataset_size");
    }
    let mean_names: Vec<String> = series
        .iter()
        .map(|(n, _)| format!("{n}_running_mean"))
        .collect();
    header.extend(series.iter().map(|(n, _)| *n));
    header.extend(mean_names.iter().map(|s| s.as_str()));
    let rows = r.iter().enumerate().map(|(i, e)| {
        let mut row = vec![i.to_string()];
        row.extend(e.env.iter().map(|v| f(*v)));
        row.push((e.solved as u8).to_string());
        row.push(e.pro_iterations.to_string());
        if dataset_size {
            row.push(e.dataset_size.to_string());
        }
        row.extend(series.iter().map(|(_, v)| f(v[i])));
        row.extend(means.iter().map(|v| f(v[i])));
        row
    });
    output::write_csv(&dir.join("learning_curves.csv"), &header, rows)?;
    Ok((series, means))
}
