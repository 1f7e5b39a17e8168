//! `proguide train`: the self-improvement loop (paper §4) for a built-in
//! task (`particle`, `arm`) or a task declared in a file.

use crate::common::args::{check_batch, set_alpha, ModesArg, StartArg};
use crate::common::output::{self, g};
use crate::runs;
use anyhow::{bail, Context, Result};
use proguide::mapping::AlphaSetting;
use proguide::tasks::arm::ArmSettings;
use proguide::tasks::particle::{ParticleObjective, ParticleTask};
use proguide::trainer::arm::ArmConfig;
use proguide::trainer::particle as exp;
use std::path::PathBuf;

/// `proguide train`
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Built-in task: `particle` or `arm`.
    #[arg(
        long,
        required_unless_present = "task_file",
        conflicts_with = "task_file"
    )]
    pub task: Option<String>,
    /// A task declared in a TOML file (see docs/formats.md); needs --demos.
    #[arg(long, requires = "demos")]
    pub task_file: Option<PathBuf>,
    /// Environment-tagged JSON dataset (see docs/formats.md) instead of the
    /// simulated demonstrator.
    #[arg(long)]
    pub demos: Option<PathBuf>,
    /// Particle task: `fixed` start (environment xc,yc,xg,yg) or `free` start
    /// (environment xs,ys,xc,yc,xg,yg, the authors' layout).
    #[arg(long, value_enum, default_value_t = StartArg::Fixed)]
    pub start: StartArg,
    /// Basis functions per DoF.
    #[arg(long)]
    pub basis: Option<usize>,
    /// Basis width in phase units (default 0.7 / (basis - 1)).
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<f64>,
    /// Ridge of the demonstration fit.
    #[arg(long, allow_hyphen_values = true)]
    pub ridge: Option<f64>,
    /// Time steps of a trajectory.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Phase of the demonstrations' samples: `index` (the paper's rule) or
    /// `time` (the dataset's "times").
    #[arg(long, value_enum)]
    pub phase: Option<crate::common::args::PhaseArg>,
    /// Variance floor that admits environments with a single demonstration
    /// (their weight variances are floored at V; without it such an
    /// environment is an error).
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub init_var: Option<f64>,
    /// Self-improvement iterations (particle and task files: default 1000;
    /// arm: inferences, default one per stored environment).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder: model.json, model.npz, summary.json, learning curves, report.md.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// The particle task's second objective: `walls` (minus the minimum signed
    /// distance, the authors' implementation; default) or `hole_center` (the
    /// distance to the hole center, the paper's text).
    #[arg(long, default_value = "walls")]
    pub objective: String,
    /// The covariance PRO learns in the loop: `diag` (the paper's, default)
    /// or `full` (the relevance of directions); particle task and task files
    /// (overrides the file's `cov`). The loop stores its diagonal.
    #[arg(long, value_enum)]
    pub cov: Option<crate::common::args::CovArg>,
    /// The GP kernel's `alpha`: a positive number (default: the paper's,
    /// 1e-3 for the particle task, 1 for the arm; a task file's own value) or
    /// `auto`: chosen per mode by leave-one-out at the start and every 200
    /// additions (docs/math.md). Overrides a task file's `alpha`.
    #[arg(long, value_name = "A|auto", value_parser = crate::common::output::parse_alpha, allow_hyphen_values = true)]
    pub alpha: Option<AlphaSetting>,
    /// `all` (default): one GP per way past each obstacle of the task (the
    /// arm's cylinder, a task file's clearance objectives); `1`: the paper's
    /// single GP. A task without obstacles has one mode either way.
    #[arg(long, value_enum, default_value_t = ModesArg::All)]
    pub modes: ModesArg,
    /// Environments per batch of the loop (default 1, the paper's loop):
    /// B environments are inferred from one state of the mapping, their PRO
    /// runs go in parallel, then the solved ones are added in order. The
    /// result depends on B and the seed, not on the number of threads.
    #[arg(long, default_value_t = 1, value_name = "B")]
    pub batch: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The particle task with the chosen second objective, layout and fit
/// settings, validated (errors name the flag).
fn particle_task(a: &TrainArgs) -> Result<ParticleTask> {
    let objective = match a.objective.as_str() {
        "walls" => ParticleObjective::Walls,
        "hole_center" | "hole-center" => ParticleObjective::HoleCenter,
        other => bail!("--objective: unknown value {other:?}; use walls or hole_center"),
    };
    let d = ParticleTask::default();
    let task = ParticleTask {
        objective,
        start: a.start.into(),
        fit: proguide::promp::FitConfig {
            basis: a.basis.unwrap_or(d.fit.basis),
            width: a.width.or(d.fit.width),
            ridge: a.ridge.unwrap_or(d.fit.ridge),
            steps: a.steps.unwrap_or(d.fit.steps),
            phase: a.phase.map_or(d.fit.phase, Into::into),
        },
        pro: proguide::settings::ProSettings {
            cov: a.cov.map_or(d.pro.cov, Into::into),
            ..d.pro.clone()
        },
        ..d
    };
    task.validate()
        .map_err(|e| anyhow::anyhow!("{}", flag_error(e)))?;
    Ok(task)
}

/// A task validation error with the field named as its command-line flag.
fn flag_error(e: proguide::Error) -> String {
    match e {
        proguide::Error::Invalid { field, message } => {
            format!("--{}: {message}", field.replace('_', "-"))
        }
        other => other.to_string(),
    }
}

pub fn train(a: TrainArgs) -> Result<()> {
    crate::common::output::set_quiet(a.quiet);
    if a.iterations == Some(0) {
        bail!("--iterations: must be at least 1");
    }
    check_batch(a.batch)?;
    if let Some(v) = a.init_var {
        if !(v.is_finite() && v > 0.0) {
            bail!("--init-var: must be a positive number, got {v}");
        }
    }
    if let Some(file) = &a.task_file {
        if a.start != StartArg::Fixed || a.objective != "walls" {
            bail!("--start and --objective belong to --task particle; a task file declares its own environment and objectives");
        }
        let demos = a.demos.as_deref().context("--task-file needs --demos")?;
        return runs::declared::train(runs::declared::Run {
            task_file: file,
            demos,
            iterations: a.iterations.unwrap_or(1000),
            seed: a.seed,
            out_dir: &a.out_dir,
            quiet: a.quiet,
            basis: a.basis,
            width: a.width,
            ridge: a.ridge,
            steps: a.steps,
            phase: a.phase.map(Into::into),
            init_var: a.init_var,
            cov: a.cov.map(Into::into),
            alpha: a.alpha,
            modes: a.modes.into(),
            batch: a.batch,
        });
    }
    match a.task.as_deref().unwrap_or_default() {
        "particle" => {}
        "arm" => return train_arm(&a),
        other => bail!("--task: unknown task {other:?}; supported: particle, arm (or --task-file)"),
    }
    let task = particle_task(&a)?;
    let mut cfg = proguide::selfimprove::LoopConfig {
        modes: a.modes.into(),
        batch: a.batch,
        ..exp::loop_config(a.seed, a.iterations.unwrap_or(1000))
    };
    set_alpha(&mut cfg, a.alpha);
    let out = runs::particle::run_experiment(task, &cfg, a.demos.as_deref(), a.init_var, a.quiet)?;
    runs::particle::write_outputs(&a.out_dir, &out, "Training the particle mapping")?;
    let s = &out.summary;
    crate::common::output::note(format!(
        "trained in {:.1} s: {} solved, {} unsolved; held-out success GPR+PRO {} vs GPR only {}; model {}",
        s.seconds,
        s.solved,
        s.unsolved,
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        a.out_dir.join("model.json").display()
    ));
    Ok(())
}

/// `train --task arm`: the settings from the flags the arm accepts.
fn train_arm(a: &TrainArgs) -> Result<()> {
    if a.start != StartArg::Fixed || a.objective != "walls" {
        bail!("--start and --objective belong to --task particle");
    }
    if a.cov.is_some() {
        bail!("--cov: not offered by --task arm (its PRO is diagonal); use it with --task particle or a task file");
    }
    let d = ArmSettings::default();
    let settings = ArmSettings {
        fit: proguide::promp::FitConfig {
            basis: a.basis.unwrap_or(d.fit.basis),
            width: a.width.or(d.fit.width),
            ridge: a.ridge.unwrap_or(d.fit.ridge),
            steps: a.steps.unwrap_or(d.fit.steps),
            phase: a.phase.map_or(d.fit.phase, Into::into),
        },
        ..d
    };
    settings.validate().map_err(|e| anyhow::anyhow!("--{e}"))?;
    if settings.fit.phase == proguide::PhaseRule::Time && a.demos.is_none() {
        bail!("--phase time: the simulated demonstrations have no time stamps; give --demos with \"times\"");
    }
    let d = ArmConfig::new(a.seed, false);
    let cfg = ArmConfig {
        inferences: a.iterations,
        settings,
        alpha: a.alpha.unwrap_or(d.alpha),
        modes: a.modes.into(),
        batch: a.batch,
        ..d
    };
    let out = runs::arm::run_experiment(&cfg, a.demos.as_deref(), a.init_var, a.quiet)?;
    runs::arm::write_outputs(&a.out_dir, &out, "Training the arm mapping")?;
    let s = &out.summary;
    output::note(format!(
        "trained in {:.1} s: {} of {} inferences solved; held-out success GPR+PRO {} vs GPR only {}; model {}",
        s.seconds,
        s.solved,
        s.inferences,
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        a.out_dir.join("model.json").display()
    ));
    Ok(())
}
