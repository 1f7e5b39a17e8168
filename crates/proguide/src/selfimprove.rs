//! The self-improvement loop (docs/math.md, paper §4 and Fig. 5), written once for
//! any [`Task`].
//!
//! 1. The dataset starts with the demonstrated environments (and prior
//!    knowledge): their per-environment weight means and variances.
//! 2. `iterations` times: draw an environment from `stream(seed, "env", i)`,
//!    infer its ProMP with the GP (Eqs. 6–7, exact mean and diagonal
//!    variance), record the **pre-optimization metrics** of the inferred mean,
//!    run PRO (paper Algorithm 2, `z_rel` as the task sets it, default 0) from
//!    `N(mean, diag(var))` with `stream(seed, "pro", i)`, and if the task's
//!    success test passes on PRO's mean trajectory, add
//!    `(e, mu, sigma^2)` to the dataset, `sigma^2` being PRO's variance state
//!    after its last iteration (Eq. 5, not `sigma^2 * f`) capped at the
//!    inferred variance ([`StoredVariance`] says why), floored at
//!    `var_floor`. Unsolved environments are counted, not added.
//! 3. GPR-only baseline: the same environment sequence, the dataset fixed to
//!    the demonstrations, no PRO: the pre-optimization metrics per
//!    environment (one mean query each).
//! 4. Held-out set: `held_out` environments from
//!    `stream(held_out_seed, "held-out", i)` (shared by both methods and by
//!    quick and full runs); each final mapping infers the mean, the task's
//!    success test is applied to it (no optimization) and the metrics are
//!    aggregated ([`HeldOut`]).
//! 5. Learning curves: [`running_mean`] (window 50, trailing) of the
//!    per-inference metrics.
//!
//! # Choices where docs/math.md is silent
//! - A PRO run that fails numerically (every reward weight 0 or not
//!   finite, docs/formats.md) makes its environment unsolved; the message is kept
//!   in [`EnvRecord::pro_error`] and the loop goes on. Other errors (bad
//!   settings, bad data) stop the loop.
//! - PRO's per-iteration trace (`trace_mean`) is switched off in the loop;
//!   it changes no result.
//! - The GPR-only baseline's metrics come from [`Mapping::query_mean`](crate::mapping::Mapping::query_mean)
//!   (the mean is all the metrics need); GPR+PRO's inference uses
//!   [`Mapping::infer`](crate::mapping::Mapping::infer), whose mean equals Eq. 6 up to rounding.
//! - `solved` is applied to PRO's optimized mean trajectory (recorded as
//!   [`EnvRecord::optimized`]); the learning curves use the
//!   pre-optimization metrics ([`EnvRecord::gpr_pro`],
//!   [`EnvRecord::gpr_only`]).
//!
//! # Determinism
//! Every random draw comes from [`crate::rng::stream`]. The PRO runs are
//! sequential (each depends on the dataset so far); the baseline and the
//! held-out evaluation run in parallel with rayon, one item per environment,
//! collected in order, and the GP itself splits work by weight only. So the
//! same seed gives the same result whatever the number of threads.
//!
//! # Cost
//! Each iteration needs the exact inference (one forward substitution per
//! weight, `O(M^2 W)`), one PRO run and, if solved, one
//! [`Mapping::add_inferred`](crate::mapping::Mapping::add_inferred), which reuses the inference's forward solves
//! (`O(M W)`); the mean weights `alpha_n` are never refreshed inside the
//! loop. The forward substitutions are done for batches of 16 upcoming
//! environments at once (each factor row is read from memory once per
//! batch instead of once per environment), spread over the PRO runs of the
//! previous batch and run beside them on another core
//! ([`Mapping::advance_inferences`](crate::mapping::Mapping::advance_inferences)); just before use, each inference is
//! extended by the rows appended since ([`Mapping::update_inference`](crate::mapping::Mapping::update_inference),
//! `O(M)` per row), which makes it bit-identical to inferring on the
//! current mapping.
//!
//! On the particle task (1000 environments, docs/tasks.md) the whole run takes
//! about 10 s on the 2-core test machine, almost all of it in PRO; see
//! [`crate::trainer::particle`] for the measured results.

use crate::error::{Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::mapping::select::{fit_modal, KernelReport, KernelSelection, KernelTracker};
use crate::mapping::{
    GpConfig, ModalInference, ModalMapping, Mode, ModeInference, PrompShape, StoredInference,
};
use crate::modes::{within_margin, ScoreSettings, Scorer};
use crate::objective::TrajectoryCost;
use crate::optimizer::{optimize, Algo, NoObserver, OptimConfig, Stopped};
use crate::promp::trajectory_from_design;
use crate::rng::stream;
pub use crate::task::{HeldOut, Metrics, Task};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// `(envs, means, vars)`: a GP dataset (per-environment weight means and
/// variances, `M x E`, `M x W`, `M x W`).
pub type Dataset = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Environments per inference batch in [`run_loop`] (see its source).
const INFER_BATCH: usize = 16;

/// Relative trace tolerance of the fast paths that give the variances for
/// scoring the modes of the baseline and in the held-out evaluation.
pub const SCORE_FAST_TOL: f64 = 1e-8;

/// Which modes the loop's mapping keeps (docs/math.md, "Modes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeSetting {
    /// One GP per mode of the task ([`Task::mode`]; the default). For a task
    /// without obstacles this is the single GP.
    #[default]
    Task,
    /// The paper's single GP, whatever the task's obstacles (`--modes 1`).
    Single,
}

/// Settings of [`run_loop`] (docs/math.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LoopConfig {
    /// Self-improvement iterations (environments), default 1000.
    pub iterations: usize,
    /// Seed of the environment sequence and of the PRO runs.
    pub seed: u64,
    /// Number of held-out test environments (default 200).
    pub held_out: usize,
    /// Seed of the held-out set (default 12345, docs/math.md).
    pub held_out_seed: u64,
    /// GP settings (`alpha`, `var_floor`).
    pub gp: GpConfig,
    /// Which variances a solved environment stores in the dataset.
    pub stored_variance: StoredVariance,
    /// One GP per mode of the task, or the paper's single GP.
    pub modes: ModeSetting,
    /// PRO also runs from the second-best mode when the two best score
    /// within this reward ratio: both solved or both not, and
    /// `exp(-beta (cost_2 - cost_1)) >= mode_margin` ([`crate::modes::within_margin`];
    /// default 0.1, in `(0, 1]`). The better result is kept.
    pub mode_margin: f64,
    /// How modes are scored ([`crate::modes`]).
    pub score: ScoreSettings,
    /// Bending PRO's start into its mode (`0`: off; default 1.3): a start
    /// whose mean goes through an obstacle, or passes it on the other side
    /// than its mode, is conditioned onto a via point this many times the
    /// obstacle's required clearance from it, on the mode's side, at the
    /// phase of the closest approach ([`crate::modes::bend_into_mode`]).
    /// PRO then runs from both the bent and the unbent start, and from the
    /// second-best mode; solved results in different modes are all stored.
    pub mode_start: f64,
    /// Environments per batch (default 1: the paper's sequential loop): `B`
    /// environments are inferred from one state of the mapping, their PRO
    /// runs go in parallel, then the solved results are added in
    /// environment order. Results depend on `batch` and the seed only.
    pub batch: usize,
    /// Choose the kernel's `alpha` per mode by leave-one-out at the start
    /// and every [`KernelSelection::every`] additions to a mode
    /// ([`KernelTracker`]; `gp.alpha` is then only the start of modes too
    /// small to choose for). `None` (the default): the fixed `gp.alpha`.
    pub auto_alpha: Option<KernelSelection>,
}

/// The variances stored for a solved environment (the `sigma^2_{w,m}` of
/// the GP, Eqs. 6–7: its noise and, averaged, its prior variance).
///
/// PRO's variance state can end far above anything demonstrated: Eq. 4
/// estimates `C_nn = sum R_i (w_i,n - mu^k_n)^2 / sum R_i` around the
/// **old** mean, which is the reward-weighted variance plus the squared
/// step of the mean, `(mu^{k+1}_n - mu^k_n)^2`. While an objective drags a
/// weight a long way (a start or goal far from where the inference put it),
/// every iteration adds its step to the variance, and Eq. 5 only mixes it in
/// by the relevance, so the variance grows with the distance travelled and
/// is not shrunk back once the mean settles (the convergence test looks at
/// the sampled objective values, which a well-placed mean keeps small).
/// Stored as GP noise, such a variance makes the environment's mean count
/// for little, and averaged into the prior it widens every inference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StoredVariance {
    /// `min(sigma^2_PRO, sigma^2_inferred)` per weight, floored at
    /// `var_floor`: never more uncertain than the GP was before PRO started
    /// (the default).
    #[default]
    CapAtInferred,
    /// PRO's variance state after its last iteration (Eq. 5), floored at
    /// `var_floor`.
    Pro,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            iterations: 1000,
            seed: 0,
            held_out: 200,
            held_out_seed: 12345,
            gp: GpConfig::default(),
            stored_variance: StoredVariance::CapAtInferred,
            modes: ModeSetting::Task,
            mode_margin: 0.1,
            score: ScoreSettings::default(),
            mode_start: 1.3,
            batch: 1,
            auto_alpha: None,
        }
    }
}

/// Most environments per batch ([`LoopConfig::batch`]).
pub const MAX_BATCH: usize = 4096;

impl LoopConfig {
    /// Check the GP settings, `held_out >= 1`, `1 <= batch <= MAX_BATCH` and
    /// `0 < mode_margin <= 1`.
    pub fn validate(&self) -> Result<()> {
        self.gp.validate()?;
        if let Some(k) = &self.auto_alpha {
            k.validate()?;
        }
        crate::limits::check_size(
            "iterations",
            self.iterations,
            crate::limits::MAX_LOOP_ITERATIONS,
            "MAX_LOOP_ITERATIONS",
        )?;
        if self.held_out == 0 {
            return Err(Error::invalid(
                "held_out",
                "need at least one held-out environment",
            ));
        }
        if self.batch == 0 || self.batch > MAX_BATCH {
            return Err(Error::invalid(
                "batch",
                format!(
                    "environments per batch must be between 1 and {MAX_BATCH}, got {}",
                    self.batch
                ),
            ));
        }
        if !(self.mode_margin > 0.0 && self.mode_margin <= 1.0) {
            return Err(Error::invalid(
                "mode_margin",
                format!(
                    "a reward ratio in (0, 1] is expected, got {}",
                    self.mode_margin
                ),
            ));
        }
        if !(self.mode_start.is_finite() && (self.mode_start == 0.0 || self.mode_start >= 1.0))
            || self.mode_start > 10.0
        {
            return Err(Error::invalid(
                "mode_start",
                format!(
                    "0 (off) or a factor between 1 and 10 of the obstacles' clearance is expected, got {}",
                    self.mode_start
                ),
            ));
        }
        crate::limits::check_size(
            "score.samples",
            self.score.samples,
            crate::limits::MAX_SAMPLES,
            "MAX_SAMPLES",
        )?;
        Ok(())
    }
}

/// What happened to one environment of the loop (one per iteration, given to
/// the [`LoopObserver`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvRecord {
    /// Iteration index `i` (the environment came from `stream(seed, "env", i)`).
    pub index: usize,
    /// The environment.
    pub env: Vec<f64>,
    /// Pre-optimization metrics of GPR+PRO's inferred mean (its best mode's).
    pub gpr_pro: Metrics,
    /// Metrics of the GPR-only baseline's inferred mean (demonstrations only).
    pub gpr_only: Metrics,
    /// Metrics of PRO's optimized mean (what `solved` was applied to).
    pub optimized: Metrics,
    /// Whether the success test passed on PRO's result (then it was added).
    pub solved: bool,
    /// PRO iterations run (by the kept run).
    pub pro_iterations: usize,
    /// Why PRO stopped.
    pub pro_stopped: Stopped,
    /// PRO's error, if it failed numerically (the environment is then unsolved).
    pub pro_error: Option<String>,
    /// Weights whose stored variance was capped at the inferred one
    /// ([`StoredVariance::CapAtInferred`]; 0 when unsolved).
    pub capped_weights: usize,
    /// Jitter on the GP diagonals after this environment (0 normally).
    pub jitter: f64,
    /// Number of environments in the GPR+PRO dataset after this environment.
    pub dataset_size: usize,
    /// The mode PRO's kept run started from.
    #[serde(default)]
    pub start_mode: Mode,
    /// The mode of PRO's kept result (where it was stored when solved).
    #[serde(default)]
    pub mode: Mode,
    /// PRO runs made for this environment (2 when the two best modes were
    /// within [`LoopConfig::mode_margin`]).
    #[serde(default = "one")]
    pub pro_runs: usize,
}

fn one() -> usize {
    1
}

/// Receives one [`EnvRecord`] per environment (progress bars, the browser UI).
pub trait LoopObserver {
    /// Called after environment `done - 1` of `total`.
    fn on_env(&mut self, rec: &EnvRecord, done: usize, total: usize);
}

/// A [`LoopObserver`] that does nothing.
pub struct NoLoopObserver;
impl LoopObserver for NoLoopObserver {
    fn on_env(&mut self, _: &EnvRecord, _: usize, _: usize) {}
}

impl<F: FnMut(&EnvRecord, usize, usize)> LoopObserver for F {
    fn on_env(&mut self, rec: &EnvRecord, done: usize, total: usize) {
        self(rec, done, total)
    }
}

/// Wall-clock seconds spent in the parts of [`run_loop`] (not deterministic).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopTiming {
    /// Fitting the initial mapping.
    pub fit: f64,
    /// The GPR-only baseline (all environments).
    pub baseline: f64,
    /// GP inference inside the loop.
    pub infer: f64,
    /// PRO runs (including building the objectives).
    pub pro: f64,
    /// Adding solved environments to the GP.
    pub add: f64,
    /// Held-out evaluation of both mappings.
    pub held_out: f64,
}

/// Everything [`run_loop`] produces.
#[derive(Debug, Clone)]
pub struct LoopResult {
    /// One record per environment, in order.
    pub records: Vec<EnvRecord>,
    /// Environments solved by PRO (added to the dataset).
    pub solved: usize,
    /// Environments not solved (not added).
    pub unsolved: usize,
    /// The final GPR+PRO mapping.
    pub mapping: ModalMapping,
    /// The GPR-only mapping (demonstrations only).
    pub baseline: ModalMapping,
    /// Held-out results of the GPR+PRO mapping.
    pub gpr_pro: HeldOut,
    /// Held-out results of the GPR-only mapping.
    pub gpr_only: HeldOut,
    /// The held-out environments.
    pub held_out_envs: Vec<Vec<f64>>,
    /// Per held-out environment: metrics of GPR+PRO's inferred mean.
    pub held_out_gpr_pro: Vec<Metrics>,
    /// Per held-out environment: metrics of GPR-only's inferred mean.
    pub held_out_gpr_only: Vec<Metrics>,
    /// Per held-out environment: the mode GPR+PRO chose.
    pub held_out_modes: Vec<Mode>,
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// Timing breakdown.
    pub timing: LoopTiming,
    /// Number of times the GP had to raise its jitter level (a refactorization).
    pub jitter_events: usize,
    /// What the automatic choice of `alpha` did ([`LoopConfig::auto_alpha`]).
    pub kernel: Option<KernelReport>,
}

/// Trailing running mean: `out[i]` is the mean of `v[i+1-window ..= i]`
/// (fewer at the start). Used for the learning curves (docs/math.md, window 50).
///
/// # Panics
/// If `window == 0`.
#[track_caller]
pub fn running_mean(v: &[f64], window: usize) -> Vec<f64> {
    assert!(window >= 1, "running_mean: window must be at least 1");
    let mut out = Vec::with_capacity(v.len());
    let mut sum = 0.0;
    for i in 0..v.len() {
        sum += v[i];
        if i >= window {
            sum -= v[i - window];
        }
        let n = (i + 1).min(window);
        // Recompute exactly now and then so rounding never accumulates.
        if i % 1024 == 1023 {
            sum = v[i + 1 - n..=i].iter().sum();
        }
        out.push(sum / n as f64);
    }
    out
}

/// Computes a ProMP's mean trajectory from weights (`T x D` row-major).
struct Trajectories {
    design: Vec<f64>,
    steps: usize,
    n: usize,
    dofs: usize,
}

impl Trajectories {
    fn new(shape: &PrompShape) -> Self {
        Trajectories {
            design: shape.basis.design(shape.steps),
            steps: shape.steps,
            n: shape.basis.n,
            dofs: shape.dofs,
        }
    }
    fn of(&self, w: &[f64]) -> Vec<f64> {
        trajectory_from_design(&self.design, self.steps, self.n, self.dofs, w)
    }
}

fn check_init(task: &dyn Task, shape: &PrompShape, init: &Dataset) -> Result<()> {
    let (envs, means, _) = init;
    if envs.is_empty() {
        return Err(Error::invalid(
            "init.envs",
            "the initial dataset has no environments",
        ));
    }
    if let Some(i) = envs.iter().position(|e| e.len() != task.env_dim()) {
        return Err(Error::invalid(
            format!("init.envs[{i}]"),
            format!(
                "has {} values, the {} task's environments have {}",
                envs[i].len(),
                task.name(),
                task.env_dim()
            ),
        ));
    }
    if let Some(i) = means.iter().position(|m| m.len() != shape.weights()) {
        return Err(Error::invalid(
            format!("init.means[{i}]"),
            format!(
                "has {} weights, the {} task's ProMPs have {} (dofs * basis)",
                means[i].len(),
                task.name(),
                shape.weights()
            ),
        ));
    }
    Ok(())
}

/// One PRO run of a [`Job`]: from `N(mean, diag(var))`, the inference of
/// `mode`, with the random stream `stream(job.seed, purpose, job.index)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRun {
    /// The mode the start distribution was inferred for.
    pub mode: Mode,
    /// Start mean (the inferred weight means).
    pub mean: Vec<f64>,
    /// Start variances (the inferred weight variances).
    pub var: Vec<f64>,
    /// The purpose of the random stream (`"pro"`, or `"pro-alt"` for the
    /// second mode's run).
    pub purpose: String,
}

/// The PRO work for one environment of the loop: pure data, so that it can
/// run anywhere ([`run_job`]; the Python package hands jobs to a
/// `concurrent.futures` executor or a Ray cluster).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Iteration index of the environment.
    pub index: usize,
    /// The loop's seed.
    pub seed: u64,
    /// The environment.
    pub env: Vec<f64>,
    /// One or two runs (the best mode, and the second when within the margin).
    pub runs: Vec<JobRun>,
}

/// What one [`JobRun`] produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// The mode the run started from.
    pub mode: Mode,
    /// PRO's final mean (empty when it failed).
    pub mean: Vec<f64>,
    /// PRO's final variances, the diagonal of its covariance (empty when it failed).
    pub var: Vec<f64>,
    /// Iterations run.
    pub iterations: usize,
    /// Why PRO stopped.
    pub stopped: Stopped,
    /// PRO's message when it failed numerically (every reward weight 0, ...).
    pub error: Option<String>,
}

/// The outcome of a [`Job`] ([`run_job`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobOutcome {
    /// The job's index.
    pub index: usize,
    /// One per run, in the job's order.
    pub runs: Vec<RunOutcome>,
}

/// Run a job's PRO runs (in parallel when there are two) with the task's
/// objectives at the job's environment and the PRO settings `optim`
/// (paper Algorithm 2). Deterministic: a run's result depends only on the
/// job and the settings. A numerical failure of PRO is recorded in the
/// outcome (the environment is then unsolved); other errors (bad settings)
/// are returned.
pub fn run_job(task: &dyn Task, optim: &OptimConfig, job: &Job) -> Result<JobOutcome> {
    run_job_with(task, optim, job, true)
}

/// [`run_job`], with the runs of a job in parallel (`parallel`, on rayon's
/// pool) or one after the other on the calling thread, with the same
/// result. The latter is for a process forked from one whose rayon pool
/// was already running (a `multiprocessing` worker started by fork), where
/// the pool's threads do not exist.
pub fn run_job_with(
    task: &dyn Task,
    optim: &OptimConfig,
    job: &Job,
    parallel: bool,
) -> Result<JobOutcome> {
    let shape = task.shape();
    let cost = TrajectoryCost::new(
        &shape.basis,
        shape.steps,
        shape.dofs,
        task.objectives(&job.env)?,
    )?;
    let one = |r: &JobRun| -> Result<RunOutcome> {
        let start = Gaussian::new(r.mean.clone(), Covariance::Diag(r.var.clone()))?;
        let mut rng = stream(job.seed, &r.purpose, job.index as u64);
        match optimize(&cost, &start, Algo::Pro, optim, &mut rng, &mut NoObserver) {
            Ok(res) => Ok(RunOutcome {
                mode: r.mode,
                var: res.distribution.variances(),
                mean: res.distribution.mean,
                iterations: res.iterations,
                stopped: res.stopped,
                error: None,
            }),
            Err(Error::Numerical(msg)) => Ok(RunOutcome {
                mode: r.mode,
                mean: Vec::new(),
                var: Vec::new(),
                iterations: 0,
                stopped: Stopped::MaxIterations,
                error: Some(msg),
            }),
            Err(e) => Err(e),
        }
    };
    let runs = match job.runs.as_slice() {
        [a] => vec![one(a)?],
        [a, b] if parallel => {
            let (x, y) = rayon::join(|| one(a), || one(b));
            vec![x?, y?]
        }
        more => more.iter().map(one).collect::<Result<_>>()?,
    };
    Ok(JobOutcome {
        index: job.index,
        runs,
    })
}

/// What PRO did with one environment ([`Setup::judge`]).
struct ProOutcome {
    /// Metrics of PRO's optimized mean (NaN when PRO failed numerically).
    optimized: Metrics,
    solved: bool,
    iterations: usize,
    stopped: Stopped,
    error: Option<String>,
    /// PRO's mean and the variances to store (capped and floored), when solved.
    store: Option<(Vec<f64>, Vec<f64>)>,
    capped_weights: usize,
    /// The mode PRO started from, and the mode of its result.
    start_mode: Mode,
    mode: Mode,
    /// Sum of the objectives on the optimized mean (to keep the better of two runs).
    cost: f64,
}

/// The task of a loop: borrowed from the caller, or shared (for a
/// [`LoopState`] that outlives the caller's frame, e.g. in the Python
/// package).
#[derive(Clone)]
pub enum TaskRef<'a> {
    /// A task the caller owns.
    Borrowed(&'a dyn Task),
    /// A task shared by reference counting.
    Shared(std::sync::Arc<dyn Task>),
}

impl TaskRef<'_> {
    /// The task.
    pub fn get(&self) -> &dyn Task {
        match self {
            TaskRef::Borrowed(t) => *t,
            TaskRef::Shared(t) => t.as_ref(),
        }
    }
}

impl<'a> From<&'a dyn Task> for TaskRef<'a> {
    fn from(t: &'a dyn Task) -> Self {
        TaskRef::Borrowed(t)
    }
}

impl From<std::sync::Arc<dyn Task>> for TaskRef<'static> {
    fn from(t: std::sync::Arc<dyn Task>) -> Self {
        TaskRef::Shared(t)
    }
}

/// The fixed parts of a loop run: the PRO settings, the mean-trajectory
/// computation, the mode scorer and the initial (GPR-only) mapping.
struct Setup<'a> {
    task: TaskRef<'a>,
    shape: PrompShape,
    optim: OptimConfig,
    traj: Trajectories,
    baseline: ModalMapping,
    /// Whether the mapping keeps modes (else everything is [`Mode::SINGLE`]).
    modal: bool,
    /// The mode of each initial entry, in dataset order; `None` for an entry
    /// whose mean goes through an obstacle ([`Task::through_obstacle`]),
    /// which is kept out of the mapping.
    labels: Vec<Option<Mode>>,
    scorer: Scorer,
    /// The automatic choice of `alpha` ([`LoopConfig::auto_alpha`]).
    kernel: Option<KernelTracker>,
}

fn setup<'a>(
    task_ref: TaskRef<'a>,
    init: Dataset,
    cfg: &LoopConfig,
    timing: &mut LoopTiming,
) -> Result<Setup<'a>> {
    let task = task_ref.get();
    cfg.validate()?;
    let shape = task.shape();
    shape.validate()?;
    check_init(task, &shape, &init)?;
    let mut optim = task.optim_config();
    // The trace is not used here; skipping it changes no result.
    optim.trace_mean = false;
    optim.validate()?;
    let traj = Trajectories::new(&shape);
    let obstacles = match cfg.modes {
        ModeSetting::Task => task.obstacles(),
        ModeSetting::Single => Vec::new(),
    };
    let modal = !obstacles.is_empty();
    let t = Instant::now();
    let (envs, means, vars) = init;
    let labels: Vec<Option<Mode>> = if modal {
        envs.par_iter()
            .zip(means.par_iter())
            .map(|(e, m)| {
                let traj = traj.of(m);
                (!task.through_obstacle(e, &traj)).then(|| task.mode(e, &traj))
            })
            .collect()
    } else {
        vec![Some(Mode::SINGLE); envs.len()]
    };
    let kept = labels.iter().filter(|l| l.is_some()).count();
    if kept == 0 {
        return Err(Error::invalid(
            "init",
            format!(
                "every one of the {} initial entries passes through an obstacle of the {} task: \
                 no mode has data",
                envs.len(),
                task.name()
            ),
        ));
    }
    let auto = cfg.auto_alpha.as_ref();
    let (baseline, kernel) = if kept == envs.len() {
        let modes = labels.iter().map(|l| l.expect("kept")).collect();
        fit_modal(auto, cfg.gp, obstacles, envs, means, vars, modes)?
    } else {
        let (mut e2, mut m2, mut v2, mut l2) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (((e, m), v), l) in envs.into_iter().zip(means).zip(vars).zip(&labels) {
            if let Some(l) = l {
                e2.push(e);
                m2.push(m);
                v2.push(v);
                l2.push(*l);
            }
        }
        fit_modal(auto, cfg.gp, obstacles, e2, m2, v2, l2)?
    };
    timing.fit = t.elapsed().as_secs_f64();
    let scorer = Scorer::new(&shape, cfg.score)?;
    Ok(Setup {
        task: task_ref.clone(),
        shape,
        optim,
        traj,
        baseline,
        modal,
        labels,
        scorer,
        kernel,
    })
}

impl Setup<'_> {
    /// The pre-optimization metrics of the best mode and the job for
    /// environment `i` from the inferred `(mode, mean, var)` of every mode:
    /// PRO from the best mode, and from the second too when the two are
    /// within the margin.
    fn job(
        &self,
        cfg: &LoopConfig,
        i: usize,
        env: &[f64],
        cands: &[(Mode, &[f64], &[f64])],
    ) -> Result<(Metrics, Job)> {
        let bend = |k: usize| -> Option<Vec<f64>> {
            (self.modal && cfg.mode_start > 0.0)
                .then(|| {
                    crate::modes::bend_into_mode(
                        self.task.get(),
                        &self.shape,
                        env,
                        cands[k].0,
                        cands[k].1,
                        cands[k].2,
                        cfg.mode_start,
                    )
                })
                .flatten()
        };
        let run = |k: usize, mean: Vec<f64>, purpose: &str| JobRun {
            mode: cands[k].0,
            mean,
            var: cands[k].2.to_vec(),
            purpose: purpose.into(),
        };
        let (pre, runs) = if cands.len() == 1 {
            let pre = self.task.get().metrics(env, &self.traj.of(cands[0].1));
            (pre, vec![run(0, cands[0].1.to_vec(), "pro")])
        } else {
            let scored = self.scorer.score(self.task.get(), env, cands)?;
            let at = |m: Mode| {
                cands
                    .iter()
                    .position(|c| c.0 == m)
                    .expect("a scored mode is a candidate")
            };
            let (b, s) = (at(scored[0].mode), at(scored[1].mode));
            let mut runs = Vec::with_capacity(3);
            // The best mode; a start that goes through an obstacle or
            // passes it on the wrong side is bent into its mode, and PRO
            // runs from the inference as it is too.
            let bent = bend(b);
            let best_bent = bent.is_some();
            match bent {
                Some(m) => {
                    runs.push(run(b, m, "pro"));
                    runs.push(run(b, cands[b].1.to_vec(), "pro-plain"));
                }
                None => runs.push(run(b, cands[b].1.to_vec(), "pro")),
            }
            // The second mode when it scores within the margin, or when the
            // best one had to be bent (the obstacle stands in the way: both
            // ways round are worth trying).
            if best_bent || within_margin(&scored[0], &scored[1], self.optim.beta, cfg.mode_margin)
            {
                let m = bend(s).unwrap_or_else(|| cands[s].1.to_vec());
                runs.push(run(s, m, "pro-alt"));
            }
            (scored[0].metrics.clone(), runs)
        };
        Ok((
            pre,
            Job {
                index: i,
                seed: cfg.seed,
                env: env.to_vec(),
                runs,
            },
        ))
    }

    /// Judge one run's outcome, started from `run.var`: the success test on
    /// its mean trajectory and, when solved, the entry to store (see
    /// [`StoredVariance`]) and its mode.
    fn judge_run(
        &self,
        cfg: &LoopConfig,
        env: &[f64],
        run: &JobRun,
        o: RunOutcome,
        with_cost: bool,
    ) -> Result<ProOutcome> {
        if o.error.is_some() || o.mean.len() != run.mean.len() {
            return Ok(ProOutcome {
                optimized: Metrics::nan(),
                solved: false,
                iterations: o.iterations,
                stopped: o.stopped,
                error: o
                    .error
                    .or_else(|| Some("PRO returned no distribution".into())),
                store: None,
                capped_weights: 0,
                start_mode: run.mode,
                mode: run.mode,
                cost: f64::INFINITY,
            });
        }
        let traj = self.traj.of(&o.mean);
        let post = self.task.get().metrics(env, &traj);
        let solved = self.task.get().solved(&post);
        let mode = if self.modal {
            self.task.get().mode(env, &traj)
        } else {
            Mode::SINGLE
        };
        let cost = if with_cost {
            self.scorer.cost(self.task.get(), env, &traj)?
        } else {
            f64::NAN
        };
        let mut capped_weights = 0;
        let store = solved.then(|| {
            let var: Vec<f64> = o
                .var
                .iter()
                .zip(&run.var)
                .map(|(&v, &vi)| match cfg.stored_variance {
                    StoredVariance::CapAtInferred if v > vi => {
                        capped_weights += 1;
                        vi
                    }
                    _ => v,
                })
                .map(|v| v.max(cfg.gp.var_floor))
                .collect();
            (o.mean.clone(), var)
        });
        Ok(ProOutcome {
            optimized: post,
            solved,
            iterations: o.iterations,
            stopped: o.stopped,
            error: None,
            store,
            capped_weights,
            start_mode: run.mode,
            mode,
            cost,
        })
    }

    /// Judge a job's outcome and keep the better run (solved first, then
    /// the lower sum of objectives on the optimized mean).
    fn judge(&self, cfg: &LoopConfig, job: &Job, out: JobOutcome) -> Result<(ProOutcome, usize)> {
        let (best, _, n) = self.judge_all(cfg, job, out)?;
        Ok((best, n))
    }

    /// [`Setup::judge`], also returning the other solved runs whose results
    /// lie in other modes than the kept one (one per mode, the better first).
    fn judge_all(
        &self,
        cfg: &LoopConfig,
        job: &Job,
        out: JobOutcome,
    ) -> Result<(ProOutcome, Vec<ProOutcome>, usize)> {
        if out.runs.len() != job.runs.len() || out.index != job.index {
            return Err(Error::invalid(
                "outcome",
                format!(
                    "the outcome of job {} has {} runs, the job {}",
                    out.index,
                    out.runs.len(),
                    job.runs.len()
                ),
            ));
        }
        let n = job.runs.len();
        let mut judged: Vec<ProOutcome> = job
            .runs
            .iter()
            .zip(out.runs)
            .map(|(r, o)| self.judge_run(cfg, &job.env, r, o, n > 1))
            .collect::<Result<_>>()?;
        if n == 1 {
            return Ok((judged.pop().expect("one run"), Vec::new(), 1));
        }
        let best = (0..n)
            .reduce(|a, b| {
                let (x, y) = (&judged[a], &judged[b]);
                let cx = if x.cost.is_finite() {
                    x.cost
                } else {
                    f64::INFINITY
                };
                let cy = if y.cost.is_finite() {
                    y.cost
                } else {
                    f64::INFINITY
                };
                if y.solved && !x.solved || (y.solved == x.solved && cy < cx) {
                    b
                } else {
                    a
                }
            })
            .expect("two runs");
        let kept = judged.swap_remove(best);
        let mut others: Vec<ProOutcome> = judged
            .into_iter()
            .filter(|j| j.solved && j.mode != kept.mode)
            .collect();
        let key = |c: f64| if c.is_finite() { c } else { f64::INFINITY };
        others.sort_by(|a, b| key(a.cost).total_cmp(&key(b.cost)));
        let mut seen = vec![kept.mode];
        others.retain(|o| {
            let fresh = !seen.contains(&o.mode);
            seen.push(o.mode);
            fresh
        });
        Ok((kept, others, n))
    }

    /// The best mode's metrics of a modal mapping at each environment of
    /// `seq`, and the chosen modes: for one mode, the mean's metrics (one
    /// mean query each); for several, every mode scored ([`Scorer`]) with
    /// the fast path's variances.
    fn best_metrics(
        &self,
        map: &ModalMapping,
        seq: &[Vec<f64>],
    ) -> Result<(Vec<Metrics>, Vec<Mode>)> {
        if let Some(single) = map.as_single() {
            let mode = map.modes()[0].0;
            let ms: Vec<Metrics> = seq
                .par_iter()
                .map(|e| {
                    Ok(self
                        .task
                        .get()
                        .metrics(e, &self.traj.of(&single.query_mean(e)?)))
                })
                .collect::<Result<_>>()?;
            return Ok((ms, vec![mode; seq.len()]));
        }
        let fast = map.fast_paths(SCORE_FAST_TOL)?;
        let per: Vec<(Metrics, Mode)> = seq
            .par_iter()
            .map(|e| {
                let q = fast.query(e)?;
                let cands: Vec<(Mode, &[f64], &[f64])> =
                    q.iter().map(|(m, mu, v)| (*m, &mu[..], &v[..])).collect();
                let best = self
                    .scorer
                    .score(self.task.get(), e, &cands)?
                    .swap_remove(0);
                Ok((best.metrics, best.mode))
            })
            .collect::<Result<_>>()?;
        Ok(per.into_iter().unzip())
    }

    /// Evaluate both mappings on the held-out set and assemble the result.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        self,
        cfg: &LoopConfig,
        records: Vec<EnvRecord>,
        mapping: ModalMapping,
        mut timing: LoopTiming,
        jitter_events: usize,
        t_start: Instant,
    ) -> Result<LoopResult> {
        let task_ref = self.task.clone();
        let task = task_ref.get();
        let kernel = self.kernel.as_ref().map(|k| k.report(&mapping));
        let t = Instant::now();
        let held_out_envs: Vec<Vec<f64>> = (0..cfg.held_out)
            .map(|i| task.sample_env(&mut stream(cfg.held_out_seed, "held-out", i as u64)))
            .collect();
        let (held_out_gpr_pro, held_out_modes) = self.best_metrics(&mapping, &held_out_envs)?;
        let (held_out_gpr_only, _) = self.best_metrics(&self.baseline, &held_out_envs)?;
        timing.held_out = t.elapsed().as_secs_f64();
        let solved_fn = |m: &Metrics| task.solved(m);
        let solved = records.iter().filter(|r| r.solved).count();
        Ok(LoopResult {
            solved,
            unsolved: records.len() - solved,
            records,
            gpr_pro: HeldOut::from_metrics(&held_out_gpr_pro, solved_fn),
            gpr_only: HeldOut::from_metrics(&held_out_gpr_only, solved_fn),
            mapping,
            baseline: self.baseline,
            held_out_envs,
            held_out_gpr_pro,
            held_out_gpr_only,
            held_out_modes,
            seconds: t_start.elapsed().as_secs_f64(),
            timing,
            jitter_events,
            kernel,
        })
    }

    /// After an entry of `mode` was added or replaced: the automatic choice
    /// of `alpha` counts it and re-chooses (refits) that mode when due.
    fn stored(&mut self, mapping: &mut ModalMapping, mode: Mode, i: usize) -> Result<()> {
        match self.kernel.as_mut() {
            Some(k) => k.changed(mapping, mode, i),
            None => Ok(()),
        }
    }
}

/// The record of environment `i` after PRO.
fn record(
    i: usize,
    env: &[f64],
    pre: Metrics,
    gpr_only: Metrics,
    o: ProOutcome,
    pro_runs: usize,
    mapping: &ModalMapping,
) -> EnvRecord {
    EnvRecord {
        index: i,
        env: env.to_vec(),
        gpr_pro: pre,
        gpr_only,
        optimized: o.optimized,
        solved: o.solved,
        pro_iterations: o.iterations,
        pro_stopped: o.stopped,
        pro_error: o.error,
        capped_weights: o.capped_weights,
        jitter: mapping.jitter(),
        dataset_size: mapping.len(),
        start_mode: o.start_mode,
        mode: o.mode,
        pro_runs,
    }
}

/// The `(mode, mean, var)` candidates of a modal inference.
fn candidates(inf: &ModalInference) -> Vec<(Mode, &[f64], &[f64])> {
    inf.modes
        .iter()
        .map(|(m, i)| (*m, &i.mean[..], &i.var[..]))
        .collect()
}

/// The state of [`run_loop`] between batches: the mapping, the environment
/// sequence, the pipelined inferences and the records so far. Drive it
/// with [`LoopState::take_jobs`], [`run_job`] and [`LoopState::commit`]
/// (what [`run_loop`] does, and what the Python package does with an
/// executor), then [`LoopState::finish`].
pub struct LoopState<'a> {
    su: Setup<'a>,
    cfg: LoopConfig,
    mapping: ModalMapping,
    seq: Vec<Vec<f64>>,
    gpr_only: Vec<Metrics>,
    /// Inferences of the environments from `pos` on, up to date or not.
    current: std::collections::VecDeque<ModalInference>,
    /// Start of the next inference batch, and its partial solves.
    next_begin: usize,
    next: Vec<ModalInference>,
    pos: usize,
    /// Jobs handed out and not committed: their inference and pre-optimization metrics.
    pending: Vec<(Job, ModalInference, Metrics)>,
    records: Vec<EnvRecord>,
    timing: LoopTiming,
    jitter_events: usize,
    t_start: Instant,
    /// When the pending jobs were handed out (their PRO time runs until
    /// they are committed).
    handed_out: Option<Instant>,
}

impl std::fmt::Debug for LoopState<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopState")
            .field("task", &self.su.task.get().name())
            .field("done", &self.records.len())
            .field("total", &self.seq.len())
            .finish_non_exhaustive()
    }
}

impl<'a> LoopState<'a> {
    /// Set up the loop of [`run_loop`]: validate, fit the initial mapping,
    /// draw the environment sequence and compute the GPR-only baseline.
    pub fn new(
        task: impl Into<TaskRef<'a>>,
        init: Dataset,
        cfg: &LoopConfig,
    ) -> Result<LoopState<'a>> {
        let t_start = Instant::now();
        let mut timing = LoopTiming::default();
        let su = setup(task.into(), init, cfg, &mut timing)?;
        let task = su.task.get();
        let mapping = su.baseline.clone();
        // The environment sequence, shared by both methods.
        let seq: Vec<Vec<f64>> = (0..cfg.iterations)
            .map(|i| task.sample_env(&mut stream(cfg.seed, "env", i as u64)))
            .collect();
        // GPR-only baseline: the dataset stays the demonstrations.
        let t = Instant::now();
        let (gpr_only, _) = su.best_metrics(&su.baseline, &seq)?;
        timing.baseline = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let n_env = seq.len();
        let batch_end = INFER_BATCH.min(n_env);
        let current = mapping.infer_many(&seq[..batch_end])?.into();
        let next =
            mapping.start_inferences(&seq[batch_end..(batch_end + INFER_BATCH).min(n_env)])?;
        timing.infer += t.elapsed().as_secs_f64();
        Ok(LoopState {
            su,
            cfg: cfg.clone(),
            mapping,
            seq,
            gpr_only,
            current,
            next_begin: batch_end,
            next,
            pos: 0,
            pending: Vec::new(),
            records: Vec::with_capacity(cfg.iterations),
            timing,
            jitter_events: 0,
            t_start,
            handed_out: None,
        })
    }

    /// Environments not yet handed out as jobs.
    pub fn remaining(&self) -> usize {
        self.seq.len() - self.pos
    }

    /// The PRO settings jobs run with.
    pub fn optim(&self) -> &OptimConfig {
        &self.su.optim
    }

    /// The mapping as it is now.
    pub fn mapping(&self) -> &ModalMapping {
        &self.mapping
    }

    /// The next `n` environments' jobs (fewer at the end), all inferred from
    /// the mapping's current state (`1 <= n <= MAX_BATCH`). Commit them with [`LoopState::commit`]
    /// before asking for more.
    pub fn take_jobs(&mut self, n: usize) -> Result<Vec<Job>> {
        if n == 0 || n > MAX_BATCH {
            return Err(Error::invalid(
                "n",
                format!("jobs per batch must be between 1 and {MAX_BATCH}, got {n}"),
            ));
        }
        if !self.pending.is_empty() {
            return Err(Error::invalid(
                "jobs",
                "commit the outcomes of the jobs handed out before taking more",
            ));
        }
        let n = n.min(self.remaining());
        let mut jobs = Vec::with_capacity(n);
        for _ in 0..n {
            let i = self.pos;
            let t = Instant::now();
            if self.current.is_empty() {
                self.refill()?;
            }
            let mut inference = self
                .current
                .pop_front()
                .expect("one inference per environment");
            self.mapping.update_inference(&mut inference)?;
            self.timing.infer += t.elapsed().as_secs_f64();
            let env = self.seq[i].clone();
            let (pre, job) = self.su.job(&self.cfg, i, &env, &candidates(&inference))?;
            jobs.push(job.clone());
            self.pending.push((job, inference, pre));
            self.pos += 1;
        }
        self.handed_out = Some(Instant::now());
        Ok(jobs)
    }

    /// Move the next inference batch in (its solves are brought up to date
    /// when used) and start the one after it.
    fn refill(&mut self) -> Result<()> {
        let n_env = self.seq.len();
        self.current = std::mem::take(&mut self.next).into();
        self.next_begin = (self.next_begin + INFER_BATCH).min(n_env);
        self.next = self.mapping.start_inferences(
            &self.seq[self.next_begin..(self.next_begin + INFER_BATCH).min(n_env)],
        )?;
        Ok(())
    }

    /// Extend the next batch's solves by a share of the rows still to do
    /// (what [`run_loop`] does beside each PRO run).
    pub fn advance(&mut self) {
        let left = self.current.len() + 1;
        let (mapping, next) = (&self.mapping, &mut self.next);
        mapping.advance_inferences(next, |gp, done| {
            gp.len().saturating_sub(done).div_ceil(left)
        });
    }

    /// Judge the outcomes of the jobs handed out (any order; matched by
    /// index) and add the solved results to the mapping in environment
    /// order, each to the GP of its mean's mode. The time since the jobs
    /// were handed out counts as PRO time ([`LoopTiming::pro`]).
    pub fn commit(
        &mut self,
        mut outcomes: Vec<JobOutcome>,
        observer: &mut dyn LoopObserver,
    ) -> Result<()> {
        if outcomes.len() != self.pending.len() {
            return Err(Error::invalid(
                "outcomes",
                format!(
                    "{} outcomes for {} jobs handed out",
                    outcomes.len(),
                    self.pending.len()
                ),
            ));
        }
        if let Some(t) = self.handed_out.take() {
            self.timing.pro += t.elapsed().as_secs_f64();
        }
        outcomes.sort_by_key(|o| o.index);
        let pending = std::mem::take(&mut self.pending);
        for ((job, mut inference, pre), out) in pending.into_iter().zip(outcomes) {
            let i = job.index;
            let (mut o, runs) = self.su.judge(&self.cfg, &job, out)?;
            if let Some((mean, var)) = o.store.take() {
                let t = Instant::now();
                let level = self.mapping.jitter();
                match inference.take(o.mode) {
                    Some(inf) => self.mapping.add_inferred(o.mode, Some(inf), mean, var)?,
                    None => self.mapping.add(o.mode, job.env.clone(), mean, var)?,
                }
                if self.mapping.jitter() > level {
                    self.jitter_events += 1;
                }
                self.timing.add += t.elapsed().as_secs_f64();
                self.su.stored(&mut self.mapping, o.mode, i)?;
            }
            let rec = record(
                i,
                &job.env,
                pre,
                self.gpr_only[i].clone(),
                o,
                runs,
                &self.mapping,
            );
            observer.on_env(&rec, i + 1, self.seq.len());
            self.records.push(rec);
        }
        Ok(())
    }

    /// Evaluate both mappings on the held-out set and return everything.
    pub fn finish(self) -> Result<LoopResult> {
        if !self.pending.is_empty() || self.pos < self.seq.len() {
            return Err(Error::invalid(
                "jobs",
                format!(
                    "{} of {} environments are not committed",
                    self.seq.len() - self.records.len(),
                    self.seq.len()
                ),
            ));
        }
        self.su.finish(
            &self.cfg,
            self.records,
            self.mapping,
            self.timing,
            self.jitter_events,
            self.t_start,
        )
    }
}

/// Run the self-improvement loop (docs/math.md) for `task`, starting from the
/// dataset `init = (envs, means, vars)` (demonstrations plus prior
/// knowledge; per-environment weight means and variances), and evaluate
/// both methods on the held-out set. See the [module documentation](self).
pub fn run_loop(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<LoopResult> {
    let mut state = LoopState::new(task, init, cfg)?;
    let optim = state.su.optim.clone();
    while state.remaining() > 0 {
        let jobs = state.take_jobs(cfg.batch)?;
        let outcomes = if jobs.len() == 1 {
            // One environment: its PRO run(s) beside the next batch's solves
            // (rayon::join), which are brought up to date just before use.
            let (out, ()) = rayon::join(|| run_job(task, &optim, &jobs[0]), || state.advance());
            vec![out?]
        } else {
            jobs.par_iter()
                .map(|j| run_job(task, &optim, j))
                .collect::<Result<Vec<_>>>()?
        };
        state.commit(outcomes, observer)?;
    }
    state.finish()
}

/// Where an entry of the initial dataset now lives: its mode and its index
/// in that mode's GP (`None`: in no GP, see [`Task::through_obstacle`]).
type Location = Option<(Mode, usize)>;

/// The refinement loop of the arm experiment (paper §5.3): one inference per
/// environment **of the initial dataset**, in a seeded random order
/// (a permutation from `stream(seed, "refine-order", pass)`, a new one for
/// every pass over the dataset when `cfg.iterations` exceeds its size), PRO
/// from each inference (`stream(seed, "pro", i)`), and, when the task's
/// success test passes, the result **replaces** that environment's entry
/// (mean, variance capped as [`StoredVariance`] says) without refitting
/// ([`crate::mapping::Mapping::replace_inferred`]). With modes, every mode
/// is inferred at the entry's environment (its own mode at the stored
/// entry, the others as at any environment), PRO starts from the best (and
/// the second within the margin), and a result whose mean is in another
/// mode moves the entry to that mode's GP
/// ([`crate::mapping::Mapping::remove`], then an add). The GPR-only baseline
/// (metrics of the initial mapping's inference for the same environments)
/// and the held-out evaluation are those of [`run_loop`].
/// `EnvRecord::dataset_size` stays the dataset's size. With
/// [`LoopConfig::batch`] `B > 1`, `B` entries are inferred from one state,
/// their PRO runs go in parallel and the replacements follow in order.
///
/// Each inference at a stored environment costs a forward substitution over
/// the factors' trailing rows and each replacement a structured rewrite of
/// them (see [`StoredInference`]); deterministic for any number of threads.
pub fn run_refine_loop(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<LoopResult> {
    let t_start = Instant::now();
    let mut timing = LoopTiming::default();
    let init_envs = init.0.clone();
    let mut su = setup(task.into(), init, cfg, &mut timing)?;
    let mut mapping = su.baseline.clone();
    let m = init_envs.len();
    // Where each initial entry lives: the modal fit keeps each mode's
    // entries in dataset order.
    let mut loc: Vec<Location> = Vec::with_capacity(m);
    {
        let mut counts: std::collections::BTreeMap<Mode, usize> = Default::default();
        for label in &su.labels {
            loc.push(label.map(|mode| {
                let c = counts.entry(mode).or_insert(0);
                *c += 1;
                (mode, *c - 1)
            }));
        }
    }

    // The order: seeded permutations of the stored environments.
    let mut order = Vec::with_capacity(cfg.iterations);
    let mut pass = 0u64;
    while order.len() < cfg.iterations {
        let mut perm: Vec<usize> = (0..m).collect();
        let mut rng = stream(cfg.seed, "refine-order", pass);
        for i in (1..m).rev() {
            let j = rand::RngExt::random_range(&mut rng, 0..=i);
            perm.swap(i, j);
        }
        order.extend(perm.into_iter().take(cfg.iterations - order.len()));
        pass += 1;
    }
    let seq: Vec<Vec<f64>> = order.iter().map(|&j| init_envs[j].clone()).collect();

    let t = Instant::now();
    let (gpr_only, _) = su.best_metrics(&su.baseline, &seq)?;
    timing.baseline = t.elapsed().as_secs_f64();

    let mut records = Vec::with_capacity(cfg.iterations);
    let mut jitter_events = 0;
    let mut i = 0;
    while i < order.len() {
        let end = (i + cfg.batch).min(order.len());
        // Infer every entry of the batch from the current state.
        let t = Instant::now();
        let mut batch = Vec::with_capacity(end - i);
        for (k, &j) in order.iter().enumerate().take(end).skip(i) {
            let infs = match loc[j] {
                Some((mode, q)) => {
                    debug_assert_eq!(
                        mapping.get(mode).map(|g| g.envs()[q].as_slice()),
                        Some(init_envs[j].as_slice()),
                        "entry {j} is not where the loop thinks"
                    );
                    mapping.infer_at_stored(mode, q)?
                }
                None => mapping
                    .infer(&seq[k])?
                    .modes
                    .into_iter()
                    .map(|(m, i)| (m, ModeInference::Plain(i)))
                    .collect(),
            };
            let cands: Vec<(Mode, &[f64], &[f64])> =
                infs.iter().map(|(m, x)| (*m, x.mean(), x.var())).collect();
            let (pre, job) = su.job(cfg, k, &seq[k], &cands)?;
            batch.push((j, job, infs, pre));
        }
        timing.infer += t.elapsed().as_secs_f64();

        let t = Instant::now();
        let outcomes: Vec<JobOutcome> = if batch.len() == 1 {
            vec![run_job(task, &su.optim, &batch[0].1)?]
        } else {
            batch
                .par_iter()
                .map(|(_, job, _, _)| run_job(task, &su.optim, job))
                .collect::<Result<_>>()?
        };
        timing.pro += t.elapsed().as_secs_f64();

        for ((j, job, infs, pre), out) in batch.into_iter().zip(outcomes) {
            let k = job.index;
            let (mut o, extras, runs) = su.judge_all(cfg, &job, out)?;
            // Solutions in other modes than the kept one join their modes' GPs.
            for mut x in extras {
                if let Some((mean, var)) = x.store.take() {
                    mapping.add(x.mode, seq[k].clone(), mean, var)?;
                    su.stored(&mut mapping, x.mode, k)?;
                }
            }
            if let Some((mean, var)) = o.store.take() {
                let t = Instant::now();
                let level = mapping.jitter();
                match loc[j] {
                    Some((from, q)) if o.mode == from => {
                        let stored = infs.into_iter().find_map(|(m, x)| match x {
                            ModeInference::Stored(s) if m == from && s.index == q => Some(s),
                            _ => None,
                        });
                        let stored: StoredInference = match stored {
                            Some(s) => s,
                            None => mapping
                                .get(from)
                                .expect("the entry's mode exists")
                                .infer_stored(q)?,
                        };
                        mapping.replace_inferred(from, stored, mean, var)?;
                    }
                    other => {
                        if let Some((from, q)) = other {
                            mapping.remove(from, q)?;
                            for l in loc.iter_mut().flatten() {
                                if l.0 == from && l.1 > q {
                                    l.1 -= 1;
                                }
                            }
                        }
                        let to_len = mapping.get(o.mode).map_or(0, |g| g.len());
                        let plain = infs.into_iter().find_map(|(m, x)| match x {
                            ModeInference::Plain(p) if m == o.mode => Some(p),
                            _ => None,
                        });
                        match plain {
                            Some(p) => mapping.add_inferred(o.mode, Some(p), mean, var)?,
                            None => mapping.add(o.mode, seq[k].clone(), mean, var)?,
                        }
                        loc[j] = Some((o.mode, to_len));
                    }
                }
                if mapping.jitter() > level {
                    jitter_events += 1;
                }
                timing.add += t.elapsed().as_secs_f64();
                su.stored(&mut mapping, o.mode, k)?;
            }
            let rec = record(k, &seq[k], pre, gpr_only[k].clone(), o, runs, &mapping);
            observer.on_env(&rec, k + 1, cfg.iterations);
            records.push(rec);
        }
        i = end;
    }
    su.finish(cfg, records, mapping, timing, jitter_events, t_start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_mean_is_trailing() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(running_mean(&v, 2), vec![1.0, 1.5, 2.5, 3.5, 4.5]);
        assert_eq!(running_mean(&v, 3), vec![1.0, 1.5, 2.0, 3.0, 4.0]);
        assert_eq!(running_mean(&v, 50), vec![1.0, 1.5, 2.0, 2.5, 3.0]);
        assert_eq!(running_mean(&v, 1), v.to_vec());
        assert!(running_mean(&[], 50).is_empty());
        let long: Vec<f64> = (0..3000).map(|i| (i % 7) as f64 * 0.1).collect();
        let r = running_mean(&long, 50);
        let want: f64 = long[2950..3000].iter().sum::<f64>() / 50.0;
        assert!((r[2999] - want).abs() < 1e-12);
    }

    #[test]
    fn held_out_aggregates() {
        let ms = [
            Metrics {
                start_error: 0.0,
                end_error: 0.1,
                clearance: 0.5,
                ..Metrics::default()
            },
            Metrics {
                start_error: 0.2,
                end_error: 0.3,
                clearance: -0.5,
                ..Metrics::default()
            },
        ];
        let h = HeldOut::from_metrics(&ms, |m| m.clearance >= 0.0);
        assert_eq!(h.success_rate, 0.5);
        assert!((h.start_error - 0.1).abs() < 1e-15 && (h.end_error - 0.2).abs() < 1e-15);
        assert_eq!((h.clearance_mean, h.clearance_min), (0.0, -0.5));
        assert_eq!(h.collision_rate, 0.5);
    }
}
