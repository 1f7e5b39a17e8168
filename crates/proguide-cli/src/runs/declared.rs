//! `train --task-file TASK.toml --demos DATASET.json`: the self-improvement
//! loop on a task declared in a file.

use crate::common::output::{self, f, g};
use crate::common::progress::LoopProgress;
use crate::common::run_files;
use crate::plot;
use anyhow::{Context, Result};
use proguide::selfimprove::Task;
use proguide::tasks::declared::DeclaredTask;
use proguide::trainer::declared::{self as exp, DeclaredOutput};
use std::path::Path;

/// Settings of a `train --task-file` run (from the command line).
pub struct Run<'a> {
    /// The task file.
    pub task_file: &'a Path,
    /// The dataset.
    pub demos: &'a Path,
    /// Iterations.
    pub iterations: usize,
    /// Seed.
    pub seed: u64,
    /// Output folder.
    pub out_dir: &'a Path,
    /// No progress bar.
    pub quiet: bool,
    /// Fit overrides: basis, width, ridge, steps.
    pub basis: Option<usize>,
    /// Basis width override.
    pub width: Option<f64>,
    /// Ridge override.
    pub ridge: Option<f64>,
    /// Steps override.
    pub steps: Option<usize>,
    /// Phase rule override.
    pub phase: Option<proguide::PhaseRule>,
    /// Variance floor for single-demonstration environments.
    pub init_var: Option<f64>,
    /// PRO's covariance override (`--cov`).
    pub cov: Option<proguide::optimizer::CovChoice>,
    /// The kernel's `alpha` override (`--alpha`).
    pub alpha: Option<proguide::mapping::AlphaSetting>,
    /// One GP per mode or the single GP (`--modes`).
    pub modes: proguide::selfimprove::ModeSetting,
    /// Environments per batch of the loop (`--batch`).
    pub batch: usize,
}

/// Read the task file and apply the command line's fit overrides.
fn load_task(r: &Run<'_>) -> Result<DeclaredTask> {
    let mut task = DeclaredTask::read(r.task_file)?;
    if r.basis.is_some() || r.width.is_some() {
        if let Some(n) = r.basis {
            task.fit.basis = n;
            // A new number of basis functions gets its default width.
            task.fit.width = None;
        }
        if r.width.is_some() {
            task.fit.width = r.width;
        }
        task.fit.basis_functions().map_err(|e| {
            anyhow::anyhow!(
                "--{}: {e}",
                if r.width.is_some() { "width" } else { "basis" }
            )
        })?;
    }
    if let Some(ridge) = r.ridge {
        if !(ridge.is_finite() && ridge >= 0.0) {
            anyhow::bail!("--ridge: must be a non-negative number, got {ridge}");
        }
        task.fit.ridge = ridge;
    }
    if let Some(steps) = r.steps {
        if steps < 2 {
            anyhow::bail!("--steps: need at least 2 time steps, got {steps}");
        }
        task.fit.steps = steps;
    }
    if let Some(phase) = r.phase {
        task.fit.phase = phase;
    }
    if let Some(cov) = r.cov {
        task.pro.cov = cov;
    }
    if let Some(a) = r.alpha {
        (task.gp.alpha, task.auto_alpha) = a.split(task.gp.alpha);
    }
    Ok(task)
}

/// `train --task-file`.
pub fn train(r: Run<'_>) -> Result<()> {
    let task = load_task(&r)?;
    let set = proguide::io::read_env_dataset(r.demos)?;
    let cfg = proguide::selfimprove::LoopConfig {
        modes: r.modes,
        batch: r.batch,
        ..exp::loop_config(&task, r.seed, r.iterations)
    };
    let mut progress = LoopProgress::new(r.iterations, r.quiet);
    let source = r.demos.display().to_string();
    let data = proguide::trainer::UserData {
        set: &set.envs,
        source: &source,
        merged_entries: set.merged,
        init_var: r.init_var,
    };
    let out = exp::run(task, data, &cfg, &mut progress)
        .map_err(|e| anyhow::anyhow!("{}: {e}", r.demos.display()))?;
    progress.finish();
    output::write_dir(r.out_dir, |d| write_files(d, &out))?;
    let s = &out.summary;
    crate::common::output::note(format!(
        "trained {} in {:.1} s: {} solved, {} unsolved; held-out success GPR+PRO {} vs GPR only {}; model {}",
        s.task,
        s.seconds,
        s.solved,
        s.unsolved,
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        r.out_dir.join("model.json").display()
    ));
    Ok(())
}

fn write_files(dir: &Path, out: &DeclaredOutput) -> Result<()> {
    output::write_json(&dir.join("summary.json"), &out.summary)?;
    run_files::write_models(dir, &out.task, &out.result, true)?;
    write_learning_curves(dir, out)?;
    write_held_out(dir, out)?;
    if out.task.dofs >= 2 {
        let drawn = super::held_out_draws(&out.task, &out.result, 4, 5, "declared-plot-samples")?;
        plot::declared::held_out(&dir.join("held_out.png"), out, &drawn)?;
    }
    write_report(dir, out)
}

/// Per objective with a `success_max`: its value on both methods'
/// pre-optimization means, per inference, with running means.
fn write_learning_curves(dir: &Path, out: &DeclaredOutput) -> Result<()> {
    let r = &out.result.records;
    let names = out.task.objective_names();
    let mut header: Vec<String> = vec!["inference".into()];
    header.extend(out.task.env_names.iter().cloned());
    header.extend(["solved", "pro_iterations", "dataset_size"].map(String::from));
    let mut cols: Vec<Vec<f64>> = Vec::new();
    let mut col_names: Vec<String> = Vec::new();
    for method in ["gpr_pro", "gpr_only"] {
        for (k, n) in names.iter().enumerate() {
            col_names.push(format!("{method}_{n}"));
            cols.push(
                r.iter()
                    .map(|e| {
                        let m = if method == "gpr_pro" {
                            &e.gpr_pro
                        } else {
                            &e.gpr_only
                        };
                        m.values.get(k).copied().unwrap_or(f64::NAN)
                    })
                    .collect(),
            );
        }
    }
    let means: Vec<Vec<f64>> = cols
        .iter()
        .map(|c| proguide::selfimprove::running_mean(c, 50))
        .collect();
    header.extend(col_names.iter().cloned());
    header.extend(col_names.iter().map(|n| format!("{n}_running_mean")));
    let header_ref: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let rows = r.iter().enumerate().map(|(i, e)| {
        let mut row = vec![i.to_string()];
        row.extend(e.env.iter().map(|v| f(*v)));
        row.push((e.solved as u8).to_string());
        row.push(e.pro_iterations.to_string());
        row.push(e.dataset_size.to_string());
        row.extend(cols.iter().map(|c| f(c[i])));
        row.extend(means.iter().map(|c| f(c[i])));
        row
    });
    output::write_csv(&dir.join("learning_curves.csv"), &header_ref, rows)?;
    plot::declared::learning_curves(&dir.join("learning_curves.png"), out, &cols, &means)
}

fn write_held_out(dir: &Path, out: &DeclaredOutput) -> Result<()> {
    let r = &out.result;
    let names = out.task.objective_names();
    let mut header: Vec<String> = out.task.env_names.clone();
    for method in ["gpr_pro", "gpr_only"] {
        header.extend(names.iter().map(|n| format!("{method}_{n}")));
        header.push(format!("{method}_solved"));
    }
    // With modes: the one GPR+PRO chose (bit i set: obstacle i passed on
    // the left).
    let modal = !r.mapping.obstacles().is_empty();
    if modal {
        header.push("gpr_pro_mode".into());
    }
    let header_ref: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let rows = r.held_out_envs.iter().enumerate().map(|(i, e)| {
        let mut row: Vec<String> = e.iter().map(|v| f(*v)).collect();
        for m in [&r.held_out_gpr_pro[i], &r.held_out_gpr_only[i]] {
            row.extend(m.values.iter().map(|v| f(*v)));
            row.push((out.task.solved(m) as u8).to_string());
        }
        if modal {
            row.push(r.held_out_modes[i].0.to_string());
        }
        row
    });
    output::write_csv(&dir.join("held_out.csv"), &header_ref, rows)
}

fn write_report(dir: &Path, out: &DeclaredOutput) -> Result<()> {
    let s = &out.summary;
    let t = &out.task;
    let mut r = String::new();
    r.push_str(&format!("# Task `{}` (declared in a file)\n\n", s.task));
    r.push_str(&format!(
        "{} DoFs, `T = {}`, `N = {}` basis functions per DoF; environment `({})`. The GP mapping \
(one GP per weight, {}) starts from **{}**{}; the self-improvement loop ran **{} iterations** \
(PRO: `beta = {}`, {} samples, at most {} iterations): {} solved, {} unsolved. An environment is solved \
when every objective with a `success_max` is at most it on the mean trajectory.\n\n",
        t.dofs,
        t.fit.steps,
        t.fit.basis,
        t.env_names.join(", "),
        output::alpha_text(s.kernel.as_ref(), &out.result.mapping),
        s.data.describe(),
        if s.data.far_from_start > 0 {
            format!(
                " ({} demonstrations start farther from their start than its `success_max`)",
                s.data.far_from_start
            )
        } else {
            String::new()
        },
        s.iterations,
        g(t.pro.beta),
        t.pro.samples,
        t.pro.max_iterations,
        s.solved,
        s.unsolved
    ));
    r.push_str(&format!(
        "## Held-out test set\n\n{} environments from seed {}, inferred without optimization.\n\n",
        s.held_out, s.held_out_seed
    ));
    let names = t.objective_names();
    let columns: Vec<String> = std::iter::once("success rate".to_string())
        .chain(names.iter().map(|n| format!("{n} (mean)")))
        .collect();
    let row = |h: &exp::DeclaredHeldOut| -> Vec<f64> {
        std::iter::once(h.success_rate)
            .chain(h.objectives.0.iter().map(|(_, v)| *v))
            .collect()
    };
    r.push_str(&run_files::methods_table(
        &columns.iter().map(|c| c.as_str()).collect::<Vec<_>>(),
        &[
            ("GPR + PRO (self-improved)", row(&s.gpr_pro)),
            ("GPR only (demonstrations)", row(&s.gpr_only)),
        ],
    ));
    if !t.obstacles().is_empty() {
        if s.modes.len() == 1 && s.modes[0].name == "single" {
            r.push_str(&format!(
                "\nOne GP for every way past the obstacles ({}; `--modes 1`).\n",
                t.obstacles().join(", ")
            ));
        } else {
            r.push_str(&format!(
                "\nModes (which side of each obstacle, {}): one GP each; entries from the \
demonstrations -> after the loop, and the held-out environments where the mode was the best:\n\n",
                t.obstacles().join(", ")
            ));
            for m in &s.modes {
                r.push_str(&format!(
                    "- `{}`: {} -> {} entries, best on {}\n",
                    m.name, m.initial_entries, m.entries, m.held_out
                ));
            }
            if s.initial_through > 0 {
                r.push_str(&format!(
                    "\n{} demonstrated environments were kept out: their mean goes through an obstacle.\n",
                    s.initial_through
                ));
            }
        }
    }
    r.push_str(&format!(
        "\nWall time {:.2} s (PRO {:.2} s). PRO: {:.1} iterations on average.\n\n",
        s.seconds, s.timing.pro, s.pro_iterations_mean
    ));
    r.push_str(&output::alpha_history_table(s.kernel.as_ref()));
    r.push_str("![learning curves](learning_curves.png)\n\n");
    if t.dofs >= 2 {
        r.push_str("![held-out environments](held_out.png)\n\n");
    }
    r.push_str(
        "Files: `summary.json`, `model.json` (the GPR+PRO mapping; also `model.npz`), \
`model_gpr_only.json`, `learning_curves.csv`, `held_out.csv`. Formats: `docs/formats.md`.\n",
    );
    output::write(&dir.join("report.md"), r.as_bytes()).context("writing report.md")
}
