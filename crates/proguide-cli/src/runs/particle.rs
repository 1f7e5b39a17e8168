//! The particle task's training run (paper §5.2), shared by `train --task
//! particle` and `reproduce particle`: the loop with a progress bar, and its
//! files, figures and report.

use crate::common::args::set_alpha;
use crate::common::curves::write_loop_curves_csv;
use crate::common::output::{self, f, g};
use crate::common::progress::LoopProgress;
use crate::common::run_files;
use crate::plot;
use anyhow::{bail, Result};
use proguide::mapping::AlphaSetting;
use proguide::tasks::particle::{ParticleTask, StartLayout};
use proguide::trainer::particle::{self as exp, ParticleOutput, ParticleSummary};
use std::path::Path;

/// Run the particle experiment (demonstrations from the simulated demonstrator,
/// or a user's environment-tagged JSON dataset) with a progress bar.
/// `cfg` is the loop's configuration (`exp::loop_config` with the command
/// line's `--modes` and `--batch`).
pub fn run_experiment(
    task: ParticleTask,
    cfg: &proguide::selfimprove::LoopConfig,
    demos: Option<&Path>,
    init_var: Option<f64>,
    quiet: bool,
) -> Result<ParticleOutput> {
    let mut progress = LoopProgress::new(cfg.iterations, quiet);
    let out = match demos {
        None => {
            if task.fit.phase == proguide::PhaseRule::Time {
                bail!("--phase time: the simulated demonstrations have no time stamps; give --demos with \"times\"");
            }
            exp::run_config(task, cfg, &mut progress)?
        }
        Some(path) => {
            let set = proguide::io::read_env_dataset(path)?;
            let source = path.display().to_string();
            let data = proguide::trainer::UserData {
                set: &set.envs,
                source: &source,
                merged_entries: set.merged,
                init_var,
            };
            exp::run_with_dataset(task, data, cfg, &mut progress)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
    };
    progress.finish();
    Ok(out)
}

/// Write everything of a particle run into `dir` as a unit: the files go to
/// a staging folder beside it, which then replaces `dir`.
pub fn write_outputs(dir: &Path, out: &ParticleOutput, title: &str) -> Result<()> {
    output::write_dir(dir, |d| write_files(d, out, title))
}

fn write_files(dir: &Path, out: &ParticleOutput, title: &str) -> Result<()> {
    output::write_json(&dir.join("summary.json"), &out.summary)?;
    // The initial dataset as an environment-tagged JSON dataset, so that it
    // can be inspected and reused (e.g. with a task file).
    run_files::write_demonstrations(
        dir,
        out.demos
            .iter()
            .map(|(e, ds)| (e.to_layout(out.task.start), ds.as_slice())),
    )?;
    run_files::write_models(dir, &out.task, &out.result, true)?;
    write_learning_curves(dir, out)?;
    write_held_out(dir, out)?;
    let drawn = super::held_out_draws(&out.task, &out.result, 4, 5, "particle-plot-samples")?;
    plot::particle::held_out(&dir.join("held_out.png"), out, &drawn)?;
    plot::particle::demonstrations(&dir.join("demonstrations.png"), out)?;
    write_report(dir, out, title)
}

fn write_learning_curves(dir: &Path, out: &ParticleOutput) -> Result<()> {
    let env_names = out.task.start.env_names();
    let names: Vec<&str> = env_names.iter().map(|s| s.as_str()).collect();
    let (series, means) = write_loop_curves_csv(dir, &out.result.records, &names, true)?;
    plot::particle::learning_curves(
        &dir.join("learning_curves.png"),
        &out.summary.data.describe(),
        &series,
        &means,
    )
}

fn write_held_out(dir: &Path, out: &ParticleOutput) -> Result<()> {
    let r = &out.result;
    let rows = r.held_out_envs.iter().enumerate().map(|(i, e)| {
        let (a, b) = (&r.held_out_gpr_pro[i], &r.held_out_gpr_only[i]);
        let mut row: Vec<String> = e.iter().map(|v| f(*v)).collect();
        row.extend(
            [
                a.start_error,
                a.end_error,
                a.clearance,
                b.start_error,
                b.end_error,
                b.clearance,
            ]
            .iter()
            .map(|v| f(*v)),
        );
        row
    });
    let mut header: Vec<String> = out.task.start.env_names();
    header.extend(
        [
            "gpr_pro_start_error",
            "gpr_pro_end_error",
            "gpr_pro_clearance",
            "gpr_only_start_error",
            "gpr_only_end_error",
            "gpr_only_clearance",
        ]
        .map(String::from),
    );
    let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    output::write_csv(&dir.join("held_out.csv"), &header, rows)
}

/// The held-out row of a method in the report.
fn method_row(name: &'static str, h: &proguide::selfimprove::HeldOut) -> (&'static str, Vec<f64>) {
    (
        name,
        vec![
            h.success_rate,
            h.start_error,
            h.end_error,
            h.clearance_mean,
            h.clearance_min,
            h.collision_rate,
        ],
    )
}

fn write_report(dir: &Path, out: &ParticleOutput, title: &str) -> Result<()> {
    let s: &ParticleSummary = &out.summary;
    let mut r = String::new();
    r.push_str(&format!("# {title}\n\n"));
    let start = match out.task.start {
        StartLayout::Fixed => "start `(0.5, 5)`, environment `(x_c, y_c, x_g, y_g)`".to_string(),
        StartLayout::Free => {
            "a start drawn with the environment (`x_s in [0, x_c - 1.5]`, `y_s in [0, 10]`; \
environment `(x_s, y_s, x_c, y_c, x_g, y_g)`, the authors' layout)"
                .to_string()
        }
    };
    r.push_str(&format!(
        "Point particle in `[0,10]^2`, {start}, a wall of width 2 with a hole of height 2 \
at `(x_c, y_c)`, goal `(x_g, y_g)` (paper §5.2; see `docs/experiments.md`). The GP mapping (one GP per weight, \
{}, Eqs. 6-9) starts from **{}** (demonstration clip fraction {}; {} demonstrations start farther \
than {} from their start{}); the self-improvement loop then ran **{} iterations** (random environments, GP \
inference, PRO with objectives start / `{}` / end, `beta = 20`, 100 samples, at most 200 iterations, success \
test: start and end error <= 0.1 and clearance >= 0). Solved environments are added to the dataset (their \
variances capped at the inferred ones): {} solved, {} unsolved.\n\n",
        output::alpha_text(s.kernel.as_ref(), &out.result.mapping),
        s.data.describe(),
        g(s.demo_clip_fraction),
        s.data.far_from_start,
        g(out.task.tolerance),
        if s.data.merged_entries > 0 {
            format!("; {} dataset entries with a repeated environment were merged", s.data.merged_entries)
        } else {
            String::new()
        },
        s.iterations,
        s.objective,
        s.solved,
        s.unsolved
    ));
    r.push_str(&format!(
        "## Held-out test set\n\n{} environments from seed {} (the same for both methods and for quick and full runs); \
the success test is applied to the **inferred mean trajectory, without optimization**.\n\n",
        s.held_out, s.held_out_seed
    ));
    r.push_str(&run_files::methods_table(
        &[
            "success rate",
            "start error",
            "end error",
            "clearance mean",
            "clearance min",
            "collision rate",
        ],
        &[
            method_row("GPR + PRO (self-improved)", &s.gpr_pro),
            method_row("GPR only (demonstrations)", &s.gpr_only),
        ],
    ));
    r.push('\n');
    r.push_str(&format!(
        "Wall time {:.2} s (PRO {:.2} s, GP inference {:.2} s, GP additions {:.2} s, baseline {:.2} s, held-out {:.2} s). \
PRO: {:.1} iterations on average, {:.0} % converged before the limit. The authors' Python implementation \
needs about 61 s per environment (about 17 hours for 1000).\n\n",
        s.seconds,
        s.timing.pro,
        s.timing.infer,
        s.timing.add,
        s.timing.baseline,
        s.timing.held_out,
        s.pro_iterations_mean,
        100.0 * s.pro_converged_fraction
    ));
    if s.jitter_events > 0 {
        r.push_str(&format!(
            "The GP needed diagonal jitter {} times (final level {}).\n\n",
            s.jitter_events,
            g(s.final_jitter)
        ));
    }
    r.push_str(&output::alpha_history_table(s.kernel.as_ref()));
    r.push_str(
        "![learning curves](learning_curves.png)\n\n\
Pre-optimization metrics of the inferred mean for every environment of the loop, both methods on \
the same environment sequence, with a running mean over 50 (like the paper's Fig. 8).\n\n\
![held-out environments](held_out.png)\n\n\
![demonstrations](demonstrations.png)\n\n\
Files: `summary.json`, `model.json` (the GPR+PRO mapping, `proguide.mapping.v1`; also `model.npz`), \
`model_gpr_only.json`, `demonstrations.json` (the initial dataset), `learning_curves.csv`, `held_out.csv`. \
Formats: `docs/formats.md`.\n",
    );
    output::write(&dir.join("report.md"), r.as_bytes())
}

/// `reproduce particle`
pub fn reproduce(
    dir: &Path,
    start: StartLayout,
    seed: u64,
    quick: bool,
    quiet: bool,
    alpha: Option<AlphaSetting>,
    batch: usize,
) -> Result<()> {
    let iterations = if quick { 200 } else { 1000 };
    let name = match start {
        StartLayout::Fixed => "particle",
        StartLayout::Free => "particle (free start)",
    };
    crate::common::output::note(format!(
        "{name}: self-improvement loop, {iterations} environments, then 200 held-out ..."
    ));
    let task = ParticleTask {
        start,
        ..ParticleTask::default()
    };
    let mut cfg = proguide::selfimprove::LoopConfig {
        batch,
        ..exp::loop_config(seed, iterations)
    };
    set_alpha(&mut cfg, alpha);
    let out = run_experiment(task, &cfg, None, None, quiet)?;
    let title = format!(
        "Point particle, moving wall with a hole{} (paper §5.2, Figs. 7-8){}",
        if start == StartLayout::Free {
            ", free start"
        } else {
            ""
        },
        if quick { " -- quick run" } else { "" }
    );
    write_outputs(dir, &out, &title)?;
    let s = &out.summary;
    crate::common::output::note(format!(
        "{name}: held-out success GPR+PRO {} vs GPR only {} ({} solved / {} unsolved, {:.1} s)",
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        s.solved,
        s.unsolved,
        s.seconds
    ));
    Ok(())
}
