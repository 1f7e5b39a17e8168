//! The self-improvement loop on a task declared in a file
//! ([`crate::tasks::declared`]), from a user's environment-tagged dataset.

use super::{task_dataset, DataInfo, UserData};
use crate::error::Result;
use crate::promp::Demo;
use crate::selfimprove::{LoopConfig, LoopObserver, LoopResult, LoopTiming};
use crate::task::{Metrics, Task};
use crate::tasks::declared::DeclaredTask;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

/// Numbers keyed by name, serialized as a JSON object in the given order.
#[derive(Debug, Clone, PartialEq)]
pub struct Named(pub Vec<(String, f64)>);

impl Serialize for Named {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// Held-out results of one mapping on a declared task: the success rate
/// and, per objective, the mean of its values on the held-out inferred mean
/// trajectories (no optimization).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeclaredHeldOut {
    /// Fraction of held-out environments solved.
    pub success_rate: f64,
    /// Per objective (by name): the mean value.
    pub objectives: Named,
}

impl DeclaredHeldOut {
    /// Aggregate per-environment metrics.
    pub fn from_metrics(task: &DeclaredTask, ms: &[Metrics]) -> Self {
        let n = ms.len().max(1) as f64;
        let names = task.objective_names();
        DeclaredHeldOut {
            success_rate: ms.iter().filter(|m| task.solved(m)).count() as f64 / n,
            objectives: Named(
                names
                    .iter()
                    .enumerate()
                    .map(|(k, name)| {
                        let mean = ms
                            .iter()
                            .map(|m| m.values.get(k).copied().unwrap_or(f64::NAN))
                            .sum::<f64>()
                            / n;
                        (name.clone(), mean)
                    })
                    .collect(),
            ),
        }
    }
}

/// `summary.json` of `train --task-file`: the particle task's headline keys
/// (`iterations`, `seconds`, `solved`, `unsolved`, `gpr_pro`, `gpr_only`)
/// with per-objective held-out means.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeclaredSummary {
    /// The task's name.
    pub task: String,
    /// Self-improvement iterations.
    pub iterations: usize,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
    /// Environments PRO solved during training (added to the dataset).
    pub solved: usize,
    /// Environments PRO did not solve.
    pub unsolved: usize,
    /// Held-out results of GPR+PRO.
    pub gpr_pro: DeclaredHeldOut,
    /// Held-out results of GPR-only.
    pub gpr_only: DeclaredHeldOut,
    /// The success thresholds (objectives that have one).
    pub success_max: Named,
    /// Seed of the environment sequence and of the PRO runs.
    pub seed: u64,
    /// Number of held-out environments.
    pub held_out: usize,
    /// Seed of the held-out set.
    pub held_out_seed: u64,
    /// Names of the environment vector's entries.
    pub env_names: Vec<String>,
    /// Which demonstrations the mapping started from.
    pub data: DataInfo,
    /// Environments in the final GPR+PRO dataset.
    pub dataset_size: usize,
    /// Mean number of PRO iterations per environment.
    pub pro_iterations_mean: f64,
    /// Fraction of PRO runs that converged before `max_iterations`.
    pub pro_converged_fraction: f64,
    /// Environments where PRO failed numerically (counted as unsolved).
    pub pro_errors: usize,
    /// Solved environments whose stored variances were capped at the inferred ones.
    pub capped_environments: usize,
    /// Times the GP raised its jitter level.
    pub jitter_events: usize,
    /// Timing breakdown in seconds (not deterministic).
    pub timing: LoopTiming,
    /// The GPR+PRO mapping's modes, in mode order: one per way past the
    /// obstacles that has data (one `single` mode for a task without
    /// obstacles or with `--modes 1`), with their entries before and after
    /// the loop and the held-out environments each was chosen for.
    pub modes: Vec<crate::modes::ModeInfo>,
    /// Initial entries (environments of the dataset) kept out of the
    /// mapping because their mean goes through an obstacle
    /// ([`crate::task::Task::through_obstacle`]; 0 with one mode).
    pub initial_through: usize,
    /// With `alpha = "auto"`: the keys `alpha_chosen`, `alpha_history` and
    /// `alpha_selection_seconds` (absent with a fixed `alpha`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<crate::mapping::KernelReport>,
}

/// Everything `train --task-file` writes.
#[derive(Debug, Clone)]
pub struct DeclaredOutput {
    /// The headline numbers.
    pub summary: DeclaredSummary,
    /// The loop's full result.
    pub result: LoopResult,
    /// The task.
    pub task: DeclaredTask,
    /// The demonstrations per environment (as given).
    pub demos: Vec<(Vec<f64>, Vec<Demo>)>,
}

/// The loop configuration of a declared task: its GP settings (and the
/// automatic choice of `alpha` with `alpha = "auto"`), `iterations`,
/// `seed`, 200 held-out environments from seed 12345.
pub fn loop_config(task: &DeclaredTask, seed: u64, iterations: usize) -> LoopConfig {
    LoopConfig {
        iterations,
        seed,
        gp: task.gp,
        auto_alpha: task.auto_alpha.clone(),
        ..LoopConfig::default()
    }
}

/// Demonstrations whose first point is farther from the environment's start
/// (the first `start` objective's point) than that objective's
/// `success_max`; 0 when the task has no such objective.
fn far_from_start(task: &DeclaredTask, set: &[(Vec<f64>, Vec<Demo>)]) -> Result<usize> {
    let tols = task.success_max();
    let mut count = 0;
    for (env, demos) in set {
        let objs = task.objectives(env)?;
        let Some((k, point)) = objs.iter().enumerate().find_map(|(k, o)| match &o.kind {
            crate::objective::Kind::Start { point } => Some((k, point.clone())),
            _ => None,
        }) else {
            return Ok(0);
        };
        let Some(tol) = tols[k] else {
            return Ok(0);
        };
        count += crate::promp::count_far_from_start(demos, &point, tol)?;
    }
    Ok(count)
}

/// Run the loop on `task` from a user's dataset (per environment its vector
/// and demonstrations); `source` names the data in reports, `merged_entries`
/// is what the reader merged.
pub fn run(
    task: DeclaredTask,
    data: UserData<'_>,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<DeclaredOutput> {
    let (init, run) = prepare(task, data)?;
    let result = super::Trainer::new(&run.task)
        .config(cfg.clone())
        .run(init, observer)?;
    Ok(run.output(cfg, result))
}

/// A run of [`run`] before its loop: the task, the demonstrations and
/// their description ([`prepare`]). Its loop is [`super::Trainer::run`] or driven step
/// by step ([`crate::selfimprove::LoopState`]), then [`DeclaredRun::output`].
#[derive(Debug, Clone)]
pub struct DeclaredRun {
    /// The task.
    pub task: DeclaredTask,
    /// The demonstrations per environment (as given).
    pub demos: Vec<(Vec<f64>, Vec<Demo>)>,
    /// Where the demonstrations came from.
    pub data: DataInfo,
    /// Entries of the initial dataset (before modes sort them).
    initial_entries: usize,
    t0: std::time::Instant,
}

/// The initial dataset of [`run`] (validated against the task) and the run
/// before its loop.
pub fn prepare(
    task: DeclaredTask,
    data: UserData<'_>,
) -> Result<(crate::mapping::Dataset, DeclaredRun)> {
    let set = data.set;
    let t0 = std::time::Instant::now();
    let names = task.env_names.join(", ");
    let describe = |got: usize| {
        format!(
            "the {} task needs {} values [{names}], got {got}",
            task.name,
            task.env_dim()
        )
    };
    let init = task_dataset(
        set,
        &task.fit_config(),
        data.init_var,
        task.env_dim(),
        task.dofs,
        &describe,
    )?;
    let info = DataInfo {
        source: data.source.to_string(),
        environments: set.len(),
        demonstrations: set.iter().map(|(_, d)| d.len()).sum(),
        merged_entries: data.merged_entries,
        far_from_start: far_from_start(&task, set)?,
    };
    let initial_entries = init.0.len();
    Ok((
        init,
        DeclaredRun {
            task,
            demos: set.to_vec(),
            data: info,
            initial_entries,
            t0,
        },
    ))
}

impl DeclaredRun {
    /// The output of the loop's `result` (the summary, with the wall time
    /// since the run was prepared).
    pub fn output(self, cfg: &LoopConfig, result: LoopResult) -> DeclaredOutput {
        let DeclaredRun {
            task,
            demos,
            data: info,
            initial_entries,
            t0,
        } = self;
        let n = result.records.len().max(1) as f64;
        let summary = DeclaredSummary {
            task: task.name.clone(),
            iterations: cfg.iterations,
            seconds: t0.elapsed().as_secs_f64(),
            solved: result.solved,
            unsolved: result.unsolved,
            gpr_pro: DeclaredHeldOut::from_metrics(&task, &result.held_out_gpr_pro),
            gpr_only: DeclaredHeldOut::from_metrics(&task, &result.held_out_gpr_only),
            success_max: Named(
                task.objective_names()
                    .iter()
                    .zip(task.success_max())
                    .filter_map(|(n, s)| s.map(|v| (n.clone(), v)))
                    .collect(),
            ),
            seed: cfg.seed,
            held_out: cfg.held_out,
            held_out_seed: cfg.held_out_seed,
            env_names: task.env_names.clone(),
            data: info,
            dataset_size: result.mapping.len(),
            pro_iterations_mean: result
                .records
                .iter()
                .map(|x| x.pro_iterations as f64)
                .sum::<f64>()
                / n,
            pro_converged_fraction: result
                .records
                .iter()
                .filter(|x| x.pro_stopped == crate::optimizer::Stopped::Converged)
                .count() as f64
                / n,
            pro_errors: result
                .records
                .iter()
                .filter(|x| x.pro_error.is_some())
                .count(),
            capped_environments: result
                .records
                .iter()
                .filter(|x| x.capped_weights > 0)
                .count(),
            jitter_events: result.jitter_events,
            timing: result.timing,
            modes: crate::modes::mode_infos(
                &result.mapping,
                &result.baseline,
                &result.held_out_modes,
            ),
            initial_through: initial_entries.saturating_sub(result.baseline.len()),
            kernel: result.kernel.clone(),
        };
        DeclaredOutput {
            summary,
            result,
            task,
            demos,
        }
    }
}
