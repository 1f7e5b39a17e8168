//! Jobs of the loop: one PRO run per environment (`Job`, `run_job`, `TaskRef`).

use super::*;

/// Computes a ProMP's mean trajectory from weights (`T x D` row-major).
pub(super) struct Trajectories {
    pub(super) design: Vec<f64>,
    pub(super) steps: usize,
    pub(super) n: usize,
    pub(super) dofs: usize,
}

impl Trajectories {
    pub(super) fn new(shape: &PrompShape) -> Self {
        Trajectories {
            design: shape.basis.design(shape.steps),
            steps: shape.steps,
            n: shape.basis.n,
            dofs: shape.dofs,
        }
    }
    pub(super) fn of(&self, w: &[f64]) -> Vec<f64> {
        trajectory_from_design(&self.design, self.steps, self.n, self.dofs, w)
    }
}

pub(super) fn check_init(task: &dyn Task, shape: &PrompShape, init: &Dataset) -> Result<()> {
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
    /// PRO's final variances (empty when it failed): the diagonal PRO's
    /// variances; with a full covariance the conditional variances
    /// `1 / [Sigma^-1]_ii` ([`Gaussian::conditional_variances`]).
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
                // What the mapping stores as the entry's variances: PRO's
                // variances (the paper's diagonal PRO), or with a full
                // covariance each weight's variance given the others
                // (docs/math.md, "Full-covariance PRO in the loop").
                var: res.distribution.conditional_variances(optim.var_floor)?,
                mean: res.distribution.mean,
                iterations: res.iterations,
                stopped: res.stopped,
                error: None,
            }),
            Err(e) if e.is_numerical() => Ok(RunOutcome {
                mode: r.mode,
                mean: Vec::new(),
                var: Vec::new(),
                iterations: 0,
                stopped: Stopped::MaxIterations,
                error: e.numerical_message(),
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
pub(super) struct ProOutcome {
    /// Metrics of PRO's optimized mean (NaN when PRO failed numerically).
    pub(super) optimized: Metrics,
    pub(super) solved: bool,
    pub(super) iterations: usize,
    pub(super) stopped: Stopped,
    pub(super) error: Option<String>,
    /// PRO's mean and the variances to store (capped and floored), when solved.
    pub(super) store: Option<(Vec<f64>, Vec<f64>)>,
    pub(super) capped_weights: usize,
    /// The mode PRO started from, and the mode of its result.
    pub(super) start_mode: Mode,
    pub(super) mode: Mode,
    /// Sum of the objectives on the optimized mean (to keep the better of two runs).
    pub(super) cost: f64,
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
