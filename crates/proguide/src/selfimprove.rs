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
//! - The GPR-only baseline's metrics come from [`Mapping::query_mean`]
//!   (the mean is all the metrics need); GPR+PRO's inference uses
//!   [`Mapping::infer`], whose mean equals Eq. 6 up to rounding.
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
//! [`Mapping::add_inferred`], which reuses the inference's forward solves
//! (`O(M W)`); the mean weights `alpha_n` are never refreshed inside the
//! loop. The forward substitutions are done for batches of 16 upcoming
//! environments at once (each factor row is read from memory once per
//! batch instead of once per environment), spread over the PRO runs of the
//! previous batch and run beside them on another core
//! ([`Mapping::advance_inferences`]); just before use, each inference is
//! extended by the rows appended since ([`Mapping::update_inference`],
//! `O(M)` per row), which makes it bit-identical to inferring on the
//! current mapping.
//!
//! On the particle task (1000 environments, docs/tasks.md) the whole run takes
//! about 10 s on the 2-core test machine, almost all of it in PRO; see
//! [`crate::experiments::particle`] for the measured results.

use crate::error::{Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::mapping::{GpConfig, Mapping, PrompShape};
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
        }
    }
}

impl LoopConfig {
    /// Check the GP settings and `held_out >= 1`.
    pub fn validate(&self) -> Result<()> {
        self.gp.validate()?;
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
    /// Pre-optimization metrics of GPR+PRO's inferred mean.
    pub gpr_pro: Metrics,
    /// Metrics of the GPR-only baseline's inferred mean (demonstrations only).
    pub gpr_only: Metrics,
    /// Metrics of PRO's optimized mean (what `solved` was applied to).
    pub optimized: Metrics,
    /// Whether the success test passed on PRO's result (then it was added).
    pub solved: bool,
    /// PRO iterations run.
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
    pub mapping: Mapping,
    /// The GPR-only mapping (demonstrations only).
    pub baseline: Mapping,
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
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// Timing breakdown.
    pub timing: LoopTiming,
    /// Number of times the GP had to raise its jitter level (a refactorization).
    pub jitter_events: usize,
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

/// What PRO did with one environment ([`pro_step`]).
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
}

/// The fixed parts of a loop run: the PRO settings, the mean-trajectory
/// computation and the initial (GPR-only) mapping.
struct Setup {
    shape: PrompShape,
    optim: OptimConfig,
    traj: Trajectories,
    baseline: Mapping,
}

fn setup(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    timing: &mut LoopTiming,
) -> Result<Setup> {
    cfg.validate()?;
    let shape = task.shape();
    shape.validate()?;
    check_init(task, &shape, &init)?;
    let mut optim = task.optim_config();
    // The trace is not used here; skipping it changes no result.
    optim.trace_mean = false;
    optim.validate()?;
    let traj = Trajectories::new(&shape);
    let t = Instant::now();
    let (envs, means, vars) = init;
    let baseline = Mapping::fit(cfg.gp, envs, means, vars)?;
    timing.fit = t.elapsed().as_secs_f64();
    Ok(Setup {
        shape,
        optim,
        traj,
        baseline,
    })
}

impl Setup {
    /// The PRO objectives of `env` as a cost model.
    fn cost(&self, task: &dyn Task, env: &[f64]) -> Result<TrajectoryCost> {
        TrajectoryCost::new(
            &self.shape.basis,
            self.shape.steps,
            self.shape.dofs,
            task.objectives(env)?,
        )
    }

    /// Judge PRO's result for `env` (`outcome`), started from the inferred
    /// `inferred_var`: the success test on its mean trajectory and, when
    /// solved, the entry to store (see [`StoredVariance`]).
    fn judge(
        &self,
        task: &dyn Task,
        cfg: &LoopConfig,
        env: &[f64],
        inferred_var: &[f64],
        outcome: Result<crate::optimizer::OptimResult>,
    ) -> Result<ProOutcome> {
        match outcome {
            Ok(res) => {
                let post = task.metrics(env, &self.traj.of(&res.distribution.mean));
                let solved = task.solved(&post);
                let mut capped_weights = 0;
                let store = solved.then(|| {
                    let var: Vec<f64> = res
                        .distribution
                        .variances()
                        .into_iter()
                        .zip(inferred_var)
                        .map(|(v, &vi)| match cfg.stored_variance {
                            StoredVariance::CapAtInferred if v > vi => {
                                capped_weights += 1;
                                vi
                            }
                            _ => v,
                        })
                        .map(|v| v.max(cfg.gp.var_floor))
                        .collect();
                    (res.distribution.mean.clone(), var)
                });
                Ok(ProOutcome {
                    optimized: post,
                    solved,
                    iterations: res.iterations,
                    stopped: res.stopped,
                    error: None,
                    store,
                    capped_weights,
                })
            }
            // A numerical failure of PRO (every reward weight 0, ...) leaves
            // the environment unsolved; anything else is a real error.
            Err(Error::Numerical(msg)) => Ok(ProOutcome {
                optimized: Metrics::nan(),
                solved: false,
                iterations: 0,
                stopped: Stopped::MaxIterations,
                error: Some(msg),
                store: None,
                capped_weights: 0,
            }),
            Err(e) => Err(e),
        }
    }

    /// GPR-only metrics of `seq` (the initial mapping's mean trajectories).
    fn baseline_metrics(&self, task: &dyn Task, seq: &[Vec<f64>]) -> Result<Vec<Metrics>> {
        seq.par_iter()
            .map(|e| Ok(task.metrics(e, &self.traj.of(&self.baseline.query_mean(e)?))))
            .collect()
    }

    /// Evaluate both mappings on the held-out set and assemble the result.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        self,
        task: &dyn Task,
        cfg: &LoopConfig,
        records: Vec<EnvRecord>,
        mapping: Mapping,
        mut timing: LoopTiming,
        jitter_events: usize,
        t_start: Instant,
    ) -> Result<LoopResult> {
        let t = Instant::now();
        let held_out_envs: Vec<Vec<f64>> = (0..cfg.held_out)
            .map(|i| task.sample_env(&mut stream(cfg.held_out_seed, "held-out", i as u64)))
            .collect();
        let traj = &self.traj;
        let eval = |map: &Mapping| -> Result<Vec<Metrics>> {
            held_out_envs
                .par_iter()
                .map(|e| Ok(task.metrics(e, &traj.of(&map.query_mean(e)?))))
                .collect()
        };
        let held_out_gpr_pro = eval(&mapping)?;
        let held_out_gpr_only = eval(&self.baseline)?;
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
            seconds: t_start.elapsed().as_secs_f64(),
            timing,
            jitter_events,
        })
    }
}

/// The record of environment `i` after PRO.
fn record(
    i: usize,
    env: &[f64],
    pre: Metrics,
    gpr_only: Metrics,
    o: ProOutcome,
    mapping: &Mapping,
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
    let t_start = Instant::now();
    let mut timing = LoopTiming::default();
    let su = setup(task, init, cfg, &mut timing)?;
    let mut mapping = su.baseline.clone();

    // The environment sequence, shared by both methods.
    let seq: Vec<Vec<f64>> = (0..cfg.iterations)
        .map(|i| task.sample_env(&mut stream(cfg.seed, "env", i as u64)))
        .collect();

    // GPR-only baseline: the dataset stays the demonstrations.
    let t = Instant::now();
    let gpr_only = su.baseline_metrics(task, &seq)?;
    timing.baseline = t.elapsed().as_secs_f64();

    let mut records = Vec::with_capacity(cfg.iterations);
    let mut jitter_events = 0;
    // Inferences are made in batches of INFER_BATCH environments: the
    // forward solves of the next batch are spread over the PRO runs of the
    // current one and run beside them (rayon::join), and each inference is
    // brought up to date with the rows added since just before it is used.
    // The results are bit-identical to inferring each environment on the
    // mapping as it is at that iteration.
    let n_env = seq.len();
    let t = Instant::now();
    let batch_end = INFER_BATCH.min(n_env);
    let mut current: std::collections::VecDeque<_> = mapping.infer_many(&seq[..batch_end])?.into();
    let mut next_begin = batch_end;
    let mut next =
        mapping.start_inferences(&seq[next_begin..(next_begin + INFER_BATCH).min(n_env)])?;
    timing.infer += t.elapsed().as_secs_f64();
    for (i, env) in seq.iter().enumerate() {
        let t = Instant::now();
        let mut inference = current.pop_front().expect("one inference per environment");
        mapping.update_inference(&mut inference)?;
        timing.infer += t.elapsed().as_secs_f64();
        let pre = task.metrics(env, &su.traj.of(&inference.mean));

        let t = Instant::now();
        let cost = su.cost(task, env)?;
        let start = Gaussian::new(
            inference.mean.clone(),
            Covariance::Diag(inference.var.clone()),
        )?;
        let mut rng = stream(cfg.seed, "pro", i as u64);
        let done = next.first().map_or(mapping.len(), |x| x.len());
        let rows = mapping
            .len()
            .saturating_sub(done)
            .div_ceil(current.len() + 1);
        let (outcome, ()) = rayon::join(
            || {
                optimize(
                    &cost,
                    &start,
                    Algo::Pro,
                    &su.optim,
                    &mut rng,
                    &mut NoObserver,
                )
            },
            || mapping.advance_inferences(&mut next, rows),
        );
        timing.pro += t.elapsed().as_secs_f64();

        let mut o = su.judge(task, cfg, env, &inference.var, outcome)?;
        if let Some((mean, var)) = o.store.take() {
            let t = Instant::now();
            let level = mapping.jitter();
            mapping.add_inferred(inference, mean, var)?;
            if mapping.jitter() > level {
                jitter_events += 1;
            }
            timing.add += t.elapsed().as_secs_f64();
        }
        let rec = record(i, env, pre, gpr_only[i].clone(), o, &mapping);
        observer.on_env(&rec, i + 1, cfg.iterations);
        records.push(rec);
        if current.is_empty() && next_begin < n_env {
            current = std::mem::take(&mut next).into();
            next_begin = (next_begin + INFER_BATCH).min(n_env);
            next = mapping
                .start_inferences(&seq[next_begin..(next_begin + INFER_BATCH).min(n_env)])?;
        }
    }
    su.finish(task, cfg, records, mapping, timing, jitter_events, t_start)
}

/// The refinement loop of the arm experiment (paper §5.3): one inference per
/// environment **of the initial dataset**, in a seeded random order
/// (a permutation from `stream(seed, "refine-order", pass)`, a new one for
/// every pass over the dataset when `cfg.iterations` exceeds its size), PRO
/// from each inference (`stream(seed, "pro", i)`), and, when the task's
/// success test passes, the result **replaces** that environment's entry
/// (mean, variance capped as [`StoredVariance`] says) without refitting
/// ([`Mapping::replace_inferred`]). The GPR-only baseline (metrics of the
/// initial mapping's inference for the same environments) and the held-out
/// evaluation are those of [`run_loop`]. `EnvRecord::dataset_size` stays
/// the dataset's size.
///
/// Each inference at a stored environment costs a forward substitution over
/// the factors' trailing rows and each replacement a structured rewrite of
/// them (see [`crate::mapping::StoredInference`]); deterministic for any number
/// of threads.
pub fn run_refine_loop(
    task: &dyn Task,
    init: Dataset,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<LoopResult> {
    let t_start = Instant::now();
    let mut timing = LoopTiming::default();
    let su = setup(task, init, cfg, &mut timing)?;
    let mut mapping = su.baseline.clone();
    let m = mapping.len();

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
    let seq: Vec<Vec<f64>> = order.iter().map(|&j| mapping.envs()[j].clone()).collect();

    let t = Instant::now();
    let gpr_only = su.baseline_metrics(task, &seq)?;
    timing.baseline = t.elapsed().as_secs_f64();

    let mut records = Vec::with_capacity(cfg.iterations);
    let mut jitter_events = 0;
    for (i, (&j, env)) in order.iter().zip(&seq).enumerate() {
        let t = Instant::now();
        let inference = mapping.infer_stored(j)?;
        timing.infer += t.elapsed().as_secs_f64();
        let pre = task.metrics(env, &su.traj.of(&inference.mean));

        let t = Instant::now();
        let cost = su.cost(task, env)?;
        let start = Gaussian::new(
            inference.mean.clone(),
            Covariance::Diag(inference.var.clone()),
        )?;
        let mut rng = stream(cfg.seed, "pro", i as u64);
        let outcome = optimize(
            &cost,
            &start,
            Algo::Pro,
            &su.optim,
            &mut rng,
            &mut NoObserver,
        );
        timing.pro += t.elapsed().as_secs_f64();

        let mut o = su.judge(task, cfg, env, &inference.var, outcome)?;
        if let Some((mean, var)) = o.store.take() {
            let t = Instant::now();
            let level = mapping.jitter();
            mapping.replace_inferred(inference, mean, var)?;
            if mapping.jitter() > level {
                jitter_events += 1;
            }
            timing.add += t.elapsed().as_secs_f64();
        }
        let rec = record(i, env, pre, gpr_only[i].clone(), o, &mapping);
        observer.on_env(&rec, i + 1, cfg.iterations);
        records.push(rec);
    }
    su.finish(task, cfg, records, mapping, timing, jitter_events, t_start)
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
