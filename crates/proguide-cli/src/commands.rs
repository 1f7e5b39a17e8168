//! `fit`, `sample`, `condition`, `relevance`, `optimize`.

use crate::output;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use proguide::io::{self, DemoSet, TaskFile};
use proguide::objective::{CostModel, TrajectoryCost};
use proguide::optimizer::{Algo, Observer, OptimConfig, Stopped};
use proguide::relevance::Relevance;
use proguide::{Covariance, FitConfig, Gaussian, PhaseRule, ProMp};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Phase rule of `fit`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum PhaseArg {
    /// Sample i of n at phase i / (n - 1) (the paper's rule).
    Index,
    /// Samples at their normalized time stamps (t_i - t_0) / (t_{n-1} - t_0).
    Time,
}

impl From<PhaseArg> for PhaseRule {
    fn from(p: PhaseArg) -> Self {
        match p {
            PhaseArg::Index => PhaseRule::Index,
            PhaseArg::Time => PhaseRule::Time,
        }
    }
}

/// Check an output path before any work (its folder exists and accepts files).
fn check_out(path: &Path) -> Result<()> {
    io::check_output(path).map_err(anyhow::Error::from)
}

/// Refuse to write a result with a missing or non-finite number (serde_json
/// writes NaN and infinity as `null`); names the field.
fn check_no_null(v: &Value, at: &str) -> Result<()> {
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

/// The flag behind a `FitConfig` field.
fn fit_flag(e: proguide::Error) -> anyhow::Error {
    match e {
        proguide::Error::Invalid { field, message } => {
            let flag = match field.as_str() {
                "basis.n" => "--basis",
                "basis.width" => "--width",
                "ridge" => "--ridge",
                "steps" => "--steps",
                "phase" => "--phase",
                _ => return anyhow::anyhow!("{field}: {message}"),
            };
            anyhow::anyhow!("{flag}: {message}")
        }
        other => other.into(),
    }
}

/// `proguide fit`
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Demonstrations: CSV long format (`demo,t,<dofs>`), JSON dataset, or NPY (n_demos, n_steps, n_dofs).
    #[arg(long)]
    pub demos: PathBuf,
    /// Basis functions per DoF (N >= 2).
    #[arg(long, default_value_t = 10)]
    pub basis: usize,
    /// Basis width b in phase units (default 0.7 / (N - 1)).
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<f64>,
    /// Ridge regularization lambda.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub ridge: f64,
    /// Time steps T of the resampled trajectories.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Phase of the samples: `index` (i / (n - 1), the paper's rule) or `time`
    /// (normalized time stamps: the CSV `t` column or a dataset's `times`).
    #[arg(long, value_enum, default_value_t = PhaseArg::Index)]
    pub phase: PhaseArg,
    /// Output ProMP JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// No summary line.
    #[arg(long)]
    pub quiet: bool,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn fit(a: FitArgs) -> Result<()> {
    let cfg = FitConfig {
        basis: a.basis,
        width: a.width,
        ridge: a.ridge,
        steps: a.steps,
        phase: a.phase.into(),
    };
    cfg.validate().map_err(fit_flag)?;
    check_out(&a.out)?;
    let is_npy = a
        .demos
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if cfg.phase == PhaseRule::Time && is_npy {
        bail!(
            "--phase time: {} is an NPY array, which has no time stamps; use a CSV (its `t` column) \
             or a JSON dataset with \"times\", or --phase index",
            a.demos.display()
        );
    }
    let set: DemoSet = io::read_demos(&a.demos)?;
    if cfg.phase == PhaseRule::Time {
        if let Some(i) = set.demos.iter().position(|d| d.times.is_none()) {
            bail!(
                "--phase time: {}: demonstration {i} has no time stamps (a JSON dataset needs \"times\" beside \"demos\")",
                a.demos.display()
            );
        }
    }
    // Pose demonstrations (x, y, z, qw, qx, qy, qz): a 6-D ProMP over the
    // position and the rotation vector relative to the demonstrations' mean
    // start orientation, which the file records.
    let is_pose = set.dof_names == io::POSE_QUAT_NAMES;
    let (p, q_ref) = if is_pose {
        let (frame, p) = proguide::pose::fit_pose_promp(&set.demos, &cfg)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.demos.display()))?;
        let q = frame.q_ref;
        (p, Some([q.w, q.i, q.j, q.k]))
    } else {
        let p = ProMp::fit(&set.demos, Some(set.dof_names.clone()), &cfg)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.demos.display()))?;
        (p, None)
    };
    io::write_promp_with_ref(&a.out, &p, q_ref)?;
    if a.plot {
        crate::cmd::plot::plot_beside(&a.out, Some(&a.demos))?;
    }
    if a.quiet {
        return Ok(());
    }
    eprintln!(
        "fitted {} {}demonstrations ({} DoFs, {} basis functions, {} steps) -> {}",
        set.demos.len(),
        if is_pose {
            "pose (orientation as rotation vectors relative to the mean start orientation) "
        } else {
            ""
        },
        p.dofs,
        p.basis.n,
        p.steps,
        a.out.display()
    );
    Ok(())
}

/// `proguide sample`
#[derive(Args, Debug)]
pub struct SampleArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Number of trajectories.
    #[arg(long)]
    pub n: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output CSV (long format: demo,t,<dofs>; a pose ProMP gives
    /// demo,t,x,y,z,qw,qx,qy,qz).
    #[arg(short, long)]
    pub out: PathBuf,
}

pub fn sample(a: SampleArgs) -> Result<()> {
    if a.n == 0 {
        bail!("--n: must be at least 1");
    }
    proguide::limits::check_size("--n", a.n, proguide::limits::MAX_SAMPLES, "MAX_SAMPLES")?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    proguide::limits::checked_product(
        "--n",
        &[a.n, p.steps, p.dofs],
        proguide::limits::MAX_BATCH_VALUES,
        "MAX_BATCH_VALUES (samples x steps x DoFs)",
    )?;
    let mut rng = proguide::rng::stream(a.seed, "cli-sample", 0);
    let trajs = p
        .sample_trajectories(a.n, &mut rng)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.promp.display()))?;
    // A pose ProMP (with its reference orientation) gives quaternions back.
    let frame = match io::read_orientation_ref(&a.promp)? {
        Some(q) if p.dofs == 6 => Some(proguide::pose::PoseFrame::new(
            proguide::pose::quat_from_wxyz(q)?,
        )),
        Some(_) => bail!(
            "{}: \"orientation_ref\" needs a 6-DoF ProMP (x, y, z, rx, ry, rz), this one has {} DoFs",
            a.promp.display(),
            p.dofs
        ),
        None => None,
    };
    let (dof_names, demos) = match &frame {
        Some(f) => {
            let demos = trajs
                .iter()
                .map(|t| {
                    let rows = f.pose_rows(t)?;
                    Ok(proguide::Demo {
                        dofs: 7,
                        points: rows.iter().flatten().copied().collect(),
                        times: None,
                    })
                })
                .collect::<proguide::Result<Vec<_>>>()?;
            (io::POSE_QUAT_NAMES.map(String::from).to_vec(), demos)
        }
        None => (
            p.dof_names.clone(),
            trajs
                .into_iter()
                .map(|t| proguide::Demo {
                    dofs: p.dofs,
                    points: t,
                    times: None,
                })
                .collect(),
        ),
    };
    io::write_demos_csv(&a.out, &DemoSet { dof_names, demos })?;
    Ok(())
}

/// `proguide condition`
#[derive(Args, Debug)]
pub struct ConditionArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Phase z* in [0, 1].
    #[arg(long, allow_hyphen_values = true)]
    pub phase: f64,
    /// Via point, one coordinate per DoF: X,Y[,...].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub point: Vec<f64>,
    /// Observation variance (isotropic), default 1e-6.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub var: f64,
    /// Output ProMP JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn condition(a: ConditionArgs) -> Result<()> {
    if !(a.var.is_finite() && a.var > 0.0 && a.var <= proguide::limits::MAX_ABS_VALUE) {
        bail!(
            "--var: must be a positive number of at most 1e100, got {}",
            a.var
        );
    }
    if let Some(v) = a
        .point
        .iter()
        .find(|v| proguide::limits::check_value(**v).is_err())
    {
        bail!(
            "--point: {}",
            proguide::limits::check_value(*v).unwrap_err()
        );
    }
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let d = p.dofs;
    let sy: Vec<f64> = (0..d * d)
        .map(|k| if k / d == k % d { a.var } else { 0.0 })
        .collect();
    let c = p
        .condition(a.phase, &a.point, Some(&sy))
        .map_err(|e| match e {
            proguide::Error::Invalid { .. } => anyhow::anyhow!("--{e}"),
            other => anyhow::anyhow!("{}: {other}", a.promp.display()),
        })?;
    io::write_promp(&a.out, &c)?;
    if a.plot {
        crate::cmd::plot::plot_beside(&a.out, None)?;
    }
    Ok(())
}

/// Load a task file and check it against a ProMP.
fn load_task(task: &std::path::Path, p: &ProMp) -> Result<(TaskFile, TrajectoryCost)> {
    let t = TaskFile::read(task)?;
    if t.steps != p.steps {
        bail!(
            "{}: steps = {} but the ProMP has {} steps (fit it with --steps {})",
            task.display(),
            t.steps,
            p.steps,
            t.steps
        );
    }
    let objs = t.objectives().map_err(|e| e.in_file(task))?;
    let cost = TrajectoryCost::new(&p.basis, p.steps, p.dofs, objs)
        .map_err(|e| anyhow::anyhow!("{}: {e}", task.display()))?;
    Ok((t, cost))
}

fn check_positive(name: &str, v: Option<f64>) -> Result<()> {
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
fn config_error(e: proguide::Error, flags: &[(&str, &str, bool)]) -> anyhow::Error {
    if let proguide::Error::Invalid { field, message } = &e {
        if let Some((_, flag, _)) = flags.iter().find(|(f, _, given)| *given && f == field) {
            return anyhow::anyhow!("{flag}: {message}");
        }
        return anyhow::anyhow!("{field}: {message}");
    }
    e.into()
}

/// `proguide relevance`
#[derive(Args, Debug)]
pub struct RelevanceArgs {
    /// ProMP JSON.
    pub promp: PathBuf,
    /// Task TOML (steps, beta, [[objective]] ...).
    #[arg(long)]
    pub task: PathBuf,
    /// Relevance samples S_rel (default: task file, else 100).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Perturbation variance sigma_rel^2 (default: task file, else 1e-5).
    #[arg(long, allow_hyphen_values = true)]
    pub sigma2: Option<f64>,
    /// Chance-correlation threshold z_rel (0 = the paper's Algorithm 1).
    #[arg(long, allow_hyphen_values = true)]
    pub z_rel: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output relevance JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

pub fn relevance(a: RelevanceArgs) -> Result<()> {
    check_positive("--sigma2", a.sigma2)?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let (task, cost) = load_task(&a.task, &p)?;
    let mut cfg = task.optim_config();
    if let Some(s) = a.samples {
        cfg.relevance.samples = s;
    }
    if let Some(s) = a.sigma2 {
        cfg.relevance.sigma2 = s;
    }
    if let Some(z) = a.z_rel {
        cfg.relevance.z_rel = z;
    }
    cfg.validate().map_err(|e| {
        config_error(
            e,
            &[
                ("relevance_samples", "--samples", a.samples.is_some()),
                ("sigma_rel2", "--sigma2", a.sigma2.is_some()),
                ("z_rel", "--z-rel", a.z_rel.is_some()),
            ],
        )
    })?;
    proguide::optimizer::check_batch(&cost, &cfg).map_err(|e| {
        config_error(
            e,
            &[("relevance_samples", "--samples", a.samples.is_some())],
        )
    })?;
    let mut rng = proguide::rng::stream(a.seed, "cli-relevance", 0);
    let t0 = std::time::Instant::now();
    let rel: Vec<Vec<f64>> = (0..cost.objective_names().len())
        .map(|k| {
            proguide::relevance::try_relevance(&cost, k, &p.weights.mean, &cfg.relevance, &mut rng)
                .map(|r| match r {
                    Relevance::Weights(f) => f,
                    Relevance::Skipped(_) => vec![0.0; cost.dim()],
                })
        })
        .collect::<proguide::Result<_>>()
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.promp.display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    let out = json!({
        "objectives": cost.objective_names(),
        "relevance": rel,
        "samples": cfg.relevance.samples,
        "seconds": seconds,
    });
    check_no_null(&out, "")?;
    output::write_json(&a.out, &out)?;
    if a.plot {
        crate::cmd::plot::plot_beside(&a.out, None)?;
    }
    Ok(())
}

/// Covariance learned by PRO or RWR.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum CovArg {
    /// Diagonal covariance (the paper's PRO).
    Diag,
    /// Full covariance (PRO: the relevance of directions; RWR).
    Full,
}

impl From<CovArg> for proguide::optimizer::CovChoice {
    fn from(c: CovArg) -> Self {
        match c {
            CovArg::Diag => proguide::optimizer::CovChoice::Diag,
            CovArg::Full => proguide::optimizer::CovChoice::Full,
        }
    }
}

/// Optimizer choice.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum AlgoArg {
    /// PRO (paper §3).
    Pro,
    /// Reward-weighted regression.
    Rwr,
    /// RWPO (Ewerton et al. 2018).
    Rwpo,
}

/// `proguide optimize`
#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// ProMP JSON (the initial distribution).
    pub promp: PathBuf,
    /// Task TOML.
    #[arg(long)]
    pub task: PathBuf,
    /// Optimizer.
    #[arg(long, value_enum, default_value_t = AlgoArg::Pro)]
    pub algo: AlgoArg,
    /// Covariance learned by PRO or RWR (default: the task file's `cov`, else diag).
    #[arg(long, value_enum)]
    pub cov: Option<CovArg>,
    /// Maximum iterations (default: task file, else 200).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Samples per objective per iteration S (default: task file, else 100).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Relevance samples S_rel (default: task file, else 100).
    #[arg(long)]
    pub relevance_samples: Option<usize>,
    /// Chance-correlation threshold z_rel (0 = the paper's rule).
    #[arg(long, allow_hyphen_values = true)]
    pub z_rel: Option<f64>,
    /// Start from N(mean, V I) instead of the ProMP's covariance (needed for a single demonstration).
    #[arg(long, allow_hyphen_values = true)]
    pub init_var: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output result JSON.
    #[arg(short, long)]
    pub out: PathBuf,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Also draw the output into a PNG beside it (`OUT.json` -> `OUT.png`; see `proguide plot`).
    #[arg(long)]
    pub plot: bool,
}

struct Progress {
    quiet: bool,
    every: usize,
}

impl Observer for Progress {
    fn on_iteration(&mut self, r: &proguide::optimizer::IterationRecord<'_>) {
        if self.quiet || !(r.iteration + 1).is_multiple_of(self.every) {
            return;
        }
        let parts: Vec<String> = r
            .objectives
            .iter()
            .map(|o| format!("{}={}", o.name, output::g(o.mean_sampled)))
            .collect();
        eprintln!("iteration {:>4}: {}", r.iteration + 1, parts.join(" "));
    }
}

pub fn optimize(a: OptimizeArgs) -> Result<()> {
    check_positive("--init-var", a.init_var)?;
    check_out(&a.out)?;
    let p = io::read_promp(&a.promp)?;
    let (task, cost) = load_task(&a.task, &p)?;
    let mut cfg: OptimConfig = task.optim_config();
    if let Some(i) = a.iterations {
        cfg.max_iterations = i;
    }
    if let Some(s) = a.samples {
        cfg.samples = s;
    }
    if let Some(s) = a.relevance_samples {
        cfg.relevance.samples = s;
    }
    if let Some(z) = a.z_rel {
        cfg.relevance.z_rel = z;
    }
    let flags = [
        ("max_iterations", "--iterations", a.iterations.is_some()),
        ("samples", "--samples", a.samples.is_some()),
        (
            "relevance_samples",
            "--relevance-samples",
            a.relevance_samples.is_some(),
        ),
        ("z_rel", "--z-rel", a.z_rel.is_some()),
    ];
    cfg.validate().map_err(|e| config_error(e, &flags))?;
    proguide::optimizer::check_batch(&cost, &cfg).map_err(|e| config_error(e, &flags))?;
    let algo = match a.algo {
        AlgoArg::Pro => Algo::Pro,
        AlgoArg::Rwr => Algo::Rwr,
        AlgoArg::Rwpo => Algo::Rwpo,
    };
    if let Some(c) = a.cov {
        cfg.full_covariance = c == CovArg::Full;
    }
    if cfg.full_covariance && algo == Algo::Rwpo {
        if a.cov.is_some() {
            bail!("--cov full: RWPO learns a diagonal covariance only; use --algo pro or --algo rwr for a full covariance");
        }
        bail!(
            "{}: cov = \"full\": RWPO learns a diagonal covariance only; use --algo pro or --algo rwr, or --cov diag",
            a.task.display()
        );
    }
    let init = match a.init_var {
        Some(v) => Gaussian::new(
            p.weights.mean.clone(),
            Covariance::Diag(vec![v; p.num_weights()]),
        )?,
        None => p.weights.clone(),
    };
    let mut rng = proguide::rng::stream(a.seed, "cli-optimize", 0);
    let mut obs = Progress {
        quiet: a.quiet,
        every: 10,
    };
    let r = proguide::optimize(&cost, &init, algo, &cfg, &mut rng, &mut obs).map_err(|e| match e {
        proguide::Error::Invalid { ref field, ref message } if field == "relevance_samples" => {
            if a.relevance_samples.is_some() {
                anyhow::anyhow!("--relevance-samples: {message}")
            } else {
                anyhow::anyhow!("{}: relevance_samples: {message} (set relevance_samples or --relevance-samples)", a.task.display())
            }
        }
        e => anyhow::anyhow!("{}: {e}", a.promp.display()),
    })?;
    let mut out = p.clone();
    out.weights = r.distribution.clone();
    let trace: Vec<Value> = r
        .trace
        .iter()
        .map(|row| {
            let o: Map<String, Value> = row.objectives.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
            let m: Map<String, Value> = row
                .mean_trajectory_objectives
                .iter()
                .map(|(k, v)| (k.clone(), json!(v)))
                .collect();
            let mut e = json!({"iteration": row.iteration, "objectives": o, "mean_trajectory_objectives": m});
            if !row.skipped.is_empty() {
                e["skipped"] = json!(row.skipped);
            }
            e
        })
        .collect();
    let mut result = json!({
        "promp": io::promp_to_json(&out),
        "algo": algo.name(),
        "iterations": r.iterations,
        "stopped": match r.stopped { Stopped::Converged => "converged", Stopped::MaxIterations => "max_iterations" },
        "trace": trace,
    });
    // The distribution the optimizer started from (its diagonal unless it
    // learns a full covariance), for `proguide plot`.
    let mut start = p.clone();
    start.weights = if cfg.full_covariance {
        init
    } else {
        Gaussian::new(init.mean.clone(), Covariance::Diag(init.variances()))?
    };
    result["start"] = io::promp_to_json(&start);
    if let Some((_, secs)) = &r.rwpo_relevance {
        result["relevance_seconds"] = json!(secs);
    }
    check_no_null(&result, "")?;
    output::write_json(&a.out, &result).context("writing the result")?;
    if a.plot {
        crate::cmd::plot::plot_beside(&a.out, None)?;
    }
    if !a.quiet {
        let last = r.trace.last();
        let summary: Vec<String> = last
            .map(|l| {
                l.mean_trajectory_objectives
                    .iter()
                    .map(|(k, v)| format!("{k}={}", output::g(*v)))
                    .collect()
            })
            .unwrap_or_default();
        eprintln!(
            "{} stopped after {} iterations ({}); mean trajectory: {} -> {}",
            algo.name(),
            r.iterations,
            if r.stopped == Stopped::Converged {
                "converged"
            } else {
                "max iterations"
            },
            summary.join(" "),
            a.out.display()
        );
    }
    Ok(())
}
