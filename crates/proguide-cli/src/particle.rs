//! `train --task particle`, `query`, and `reproduce particle`: the
//! self-improvement loop on the particle task (paper §5.2).

use crate::output::{self, f, g};
use crate::plot;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use proguide::mapping::AlphaSetting;
use proguide::mapping::MappingModel;
use proguide::selfimprove::{EnvRecord, LoopObserver};
use proguide::tasks::particle::{ParticleObjective, ParticleTask, StartLayout};
use proguide::trainer::particle::{self as exp, ParticleOutput, ParticleSummary};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Progress bar with ETA over the self-improvement loop; hidden with `--quiet`
/// or when stderr is not a terminal.
pub struct LoopProgress {
    bar: ProgressBar,
    solved: usize,
}

impl LoopProgress {
    pub fn new(total: usize, quiet: bool) -> Self {
        let bar = if quiet || !std::io::stderr().is_terminal() {
            ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden())
        } else {
            ProgressBar::new(total as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} envs, {msg} ({elapsed} elapsed, ETA {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix("self-improvement");
        LoopProgress { bar, solved: 0 }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl LoopObserver for LoopProgress {
    fn on_env(&mut self, rec: &EnvRecord, done: usize, _total: usize) {
        self.solved += rec.solved as usize;
        self.bar.set_position(done as u64);
        if done.is_multiple_of(10) || rec.solved {
            self.bar.set_message(format!(
                "{} solved, dataset {}",
                self.solved, rec.dataset_size
            ));
        }
    }
}

/// Apply `--alpha` to a loop configuration: a fixed value replaces
/// `gp.alpha`, `auto` turns on the choice by leave-one-out (default
/// settings; `gp.alpha` stays the start of modes too small to choose for).
pub fn set_alpha(cfg: &mut proguide::selfimprove::LoopConfig, alpha: Option<AlphaSetting>) {
    if let Some(a) = alpha {
        (cfg.gp.alpha, cfg.auto_alpha) = a.split(cfg.gp.alpha);
    }
}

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
            if task.phase == proguide::PhaseRule::Time {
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
    let set = proguide::io::EnvDemoSet {
        dof_names: vec!["x".into(), "y".into()],
        merged: 0,
        envs: out
            .demos
            .iter()
            .map(|(e, ds)| {
                (
                    e.to_layout(out.task.start),
                    ds.iter()
                        .map(|d| proguide::promp::Demo::from_points2(d))
                        .collect(),
                )
            })
            .collect(),
    };
    proguide::io::write_env_dataset(&dir.join("demonstrations.json"), &set)?;
    let model = MappingModel::of_task(&out.task, out.result.mapping.clone())?;
    model.save(&dir.join("model.json"))?;
    model.save_npz(&dir.join("model.npz"))?;
    MappingModel::of_task(&out.task, out.result.baseline.clone())?
        .save(&dir.join("model_gpr_only.json"))?;
    write_learning_curves(dir, out)?;
    write_held_out(dir, out)?;
    plot::particle::held_out(&dir.join("held_out.png"), out)?;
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

/// The learning curves of a self-improvement loop: `(name, values)` of
/// GPR+PRO start error, end error and clearance, then GPR-only, and their
/// running means over 50.
pub(crate) type LoopCurves = (Vec<(&'static str, Vec<f64>)>, Vec<Vec<f64>>);

/// Write `learning_curves.csv` for the records of a loop (one row per
/// inference: the environment, `solved`, `pro_iterations`, `dataset_size`
/// when asked, the metrics, their running means) and return the curves to
/// plot ([`LoopCurves`]).
pub(crate) fn write_loop_curves_csv(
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

/// The ProMP a mapping infers for an environment (mean and diagonal variance).
fn method_row(name: &str, h: &proguide::selfimprove::HeldOut) -> String {
    format!(
        "| {name} | {} | {} | {} | {} | {} | {} |\n",
        g(h.success_rate),
        g(h.start_error),
        g(h.end_error),
        g(h.clearance_mean),
        g(h.clearance_min),
        g(h.collision_rate)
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
    r.push_str("| method | success rate | start error | end error | clearance mean | clearance min | collision rate |\n|---|---|---|---|---|---|---|\n");
    r.push_str(&method_row("GPR + PRO (self-improved)", &s.gpr_pro));
    r.push_str(&method_row("GPR only (demonstrations)", &s.gpr_only));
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
    pub phase: Option<crate::commands::PhaseArg>,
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
    pub cov: Option<crate::commands::CovArg>,
    /// The GP kernel's `alpha`: a positive number (default: the paper's,
    /// 1e-3 for the particle task, 1 for the arm; a task file's own value) or
    /// `auto`: chosen per mode by leave-one-out at the start and every 200
    /// additions (docs/math.md). Overrides a task file's `alpha`.
    #[arg(long, value_name = "A|auto", value_parser = crate::output::parse_alpha, allow_hyphen_values = true)]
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

/// The loop's batch size from `--batch`.
pub fn check_batch(b: usize) -> Result<usize> {
    let max = proguide::selfimprove::MAX_BATCH;
    if b == 0 || b > max {
        bail!("--batch: environments per batch must be between 1 and {max}, got {b}");
    }
    Ok(b)
}

/// `--modes`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModesArg {
    /// The paper's single GP.
    #[value(name = "1")]
    One,
    /// One GP per mode of the task (each way past each obstacle).
    All,
}

impl From<ModesArg> for proguide::selfimprove::ModeSetting {
    fn from(m: ModesArg) -> Self {
        match m {
            ModesArg::One => proguide::selfimprove::ModeSetting::Single,
            ModesArg::All => proguide::selfimprove::ModeSetting::Task,
        }
    }
}

/// `--start`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StartArg {
    /// Start fixed at (0.5, 5); environment xc,yc,xg,yg.
    Fixed,
    /// Start drawn with the environment; environment xs,ys,xc,yc,xg,yg.
    Free,
}

impl From<StartArg> for StartLayout {
    fn from(s: StartArg) -> Self {
        match s {
            StartArg::Fixed => StartLayout::Fixed,
            StartArg::Free => StartLayout::Free,
        }
    }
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
        basis: a.basis.unwrap_or(d.basis),
        width: a.width.or(d.width),
        ridge: a.ridge.unwrap_or(d.ridge),
        steps: a.steps.unwrap_or(d.steps),
        phase: a.phase.map_or(d.phase, Into::into),
        cov: a.cov.map_or(d.cov, Into::into),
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
    crate::output::set_quiet(a.quiet);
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
        return crate::declared::train(crate::declared::Run {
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
        "arm" => return crate::arm::train(&a),
        other => bail!("--task: unknown task {other:?}; supported: particle, arm (or --task-file)"),
    }
    let task = particle_task(&a)?;
    let mut cfg = proguide::selfimprove::LoopConfig {
        modes: a.modes.into(),
        batch: a.batch,
        ..exp::loop_config(a.seed, a.iterations.unwrap_or(1000))
    };
    set_alpha(&mut cfg, a.alpha);
    let out = run_experiment(task, &cfg, a.demos.as_deref(), a.init_var, a.quiet)?;
    write_outputs(&a.out_dir, &out, "Training the particle mapping")?;
    let s = &out.summary;
    crate::output::note(format!(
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

/// `proguide query`
#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    /// Mapping model (`proguide.mapping.v1` JSON).
    pub model: PathBuf,
    /// Environment vector, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub env: Vec<f64>,
    /// Output ProMP JSON (mean and `var`) of the best mode; printed to
    /// stdout when omitted (and no --all-modes).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Also write every mode of a multimodal model, best first, with its
    /// score (`proguide.modes.v1` JSON: docs/formats.md).
    #[arg(long, value_name = "FILE")]
    pub all_modes: Option<PathBuf>,
}

pub fn query(a: QueryArgs) -> Result<()> {
    let model = MappingModel::load(&a.model)?;
    if a.env.len() != model.mapping.env_dim() {
        let what = match &model.task {
            Some(t) => format!(
                " ({}{}: {})",
                t.name,
                t.layout
                    .as_ref()
                    .map(|l| format!(", {l} start"))
                    .unwrap_or_default(),
                t.env_names.join(", ")
            ),
            None => String::new(),
        };
        bail!(
            "--env: the model {}{what} expects {} values, got {}",
            a.model.display(),
            model.mapping.env_dim(),
            a.env.len()
        );
    }
    let alts = model
        .alternatives(&a.env)
        .with_context(|| format!("querying {}", a.model.display()))?;
    let promps = alts
        .iter()
        .map(|x| model.shape.promp(x.mean.clone(), x.var.clone()))
        .collect::<proguide::Result<Vec<_>>>()?;
    if let Some(path) = &a.all_modes {
        let single = model.mapping.as_single().is_some();
        let modes: Vec<serde_json::Value> = alts
            .iter()
            .zip(&promps)
            .map(|(x, p)| {
                serde_json::json!({
                    "mode": x.mode().0,
                    "name": x.name,
                    "solved": if single { serde_json::Value::Null } else { x.score.solved.into() },
                    "cost": if x.score.cost.is_finite() { serde_json::json!(x.score.cost) } else { serde_json::Value::Null },
                    "promp": proguide::io::promp_to_json(p),
                })
            })
            .collect();
        let doc = serde_json::json!({
            "format": "proguide.modes.v1",
            "env": a.env,
            "obstacles": model.mapping.obstacles(),
            "best": alts[0].name,
            "modes": modes,
        });
        output::write_json(path, &doc)?;
    }
    let best = &promps[0];
    match (&a.out, &a.all_modes) {
        (Some(path), _) => proguide::io::write_promp(path, best)?,
        (None, None) => println!(
            "{}",
            serde_json::to_string_pretty(&proguide::io::promp_to_json(best))?
        ),
        (None, Some(_)) => {}
    }
    Ok(())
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
    crate::output::note(format!(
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
    crate::output::note(format!(
        "{name}: held-out success GPR+PRO {} vs GPR only {} ({} solved / {} unsolved, {:.1} s)",
        g(s.gpr_pro.success_rate),
        g(s.gpr_only.success_rate),
        s.solved,
        s.unsolved,
        s.seconds
    ));
    Ok(())
}
