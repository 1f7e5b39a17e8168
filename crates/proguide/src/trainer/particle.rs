//! Training on the point-particle task (`train --task particle`, `reproduce
//! particle`; docs/tasks.md, docs/math.md; paper §5.2, Figs. 7–8):
//! 30 environments x 3 simulated demonstrations, then the self-improvement
//! loop (GPR+PRO) against the GPR-only baseline, evaluated on 200 held-out
//! environments.
//!
//! # Measured (seed 0, release, 2-core Xeon VM shared with other jobs)
//! `cargo run --release -p proguide --example particle_experiment`:
//!
//! | run | wall | solved / 1000 | GPR+PRO held-out success | collisions | GPR-only success |
//! |---|---|---|---|---|---|
//! | 1000 iterations, seeds 0 / 1 / 2 (load 1.3) | 10.4 / 11.0 / 10.1 s | 975 / 982 / 983 | 0.995 / 0.995 / 0.985 | 0.005 / 0.005 / 0.015 | 0.195 / 0.09 / 0.11 |
//! | 200 iterations (`--quick`), seed 0 | 2.3 s | 187 / 200 | 0.985 | 0.015 | 0.195 |
//! | 1000 iterations, `hole_center` variant, seed 0 | 7.1 s | 806 | 0.78 | 0.22 | 0.195 |
//!
//! About 97 % of the wall time is PRO (about 65 iterations per run on
//! average, 85–88 % of the runs converge before 200 iterations); the GP
//! work (batched inference beside PRO, adds) is well under a second.
//!
//! What limits the success rate: the wall next to the start. Of the
//! unsolved training environments 25 / 25, 18 / 18 and 16 / 17 (seeds 0, 1,
//! 2) have `x_c` between 2.0 and 2.34 (the wall's left face 0.5–0.84 from
//! `s = (0.5, 5)`), and the 1–3 failing held-out environments per seed have
//! `x_c` between 2.1 and 2.7. There the GP's inference is often already a success
//! before optimization, but the `walls` objective (minus the minimum signed
//! distance, unbounded: more clearance is always better) keeps pushing the
//! start of the trajectory away from the wall, and PRO ends at 200
//! iterations with a start error of 0.12–1.4, so the environment is not
//! added. The region stays sparse in the dataset and a few held-out
//! inferences there clip the wall (`crates/proguide/examples/particle_diagnose.rs`). The
//! `hole_center` variant (the paper's text, `via(c)`) only pulls the path
//! through the hole's center; the straight parts on either side then often
//! cut the 2-wide wall, hence its lower success.

use super::{DataInfo, UserData};
use crate::error::Result;
use crate::mapping::{Dataset, KernelReport};
use crate::promp::{Demo, FitConfig};
use crate::selfimprove::{HeldOut, LoopConfig, LoopObserver, LoopResult, LoopTiming};
use crate::tasks::particle::{
    min_signed_distance_points, particle_initial_dataset_layout, ParticleDemoSet, ParticleTask,
    StartLayout,
};
use serde::{Deserialize, Serialize};

/// Self-improvement iterations of the full experiment (docs/tasks.md).
pub const ITERATIONS: usize = 1000;
/// Iterations of `reproduce particle --quick`.
pub const QUICK_ITERATIONS: usize = 200;

/// `summary.json` of `reproduce particle` (keys documented in docs/experiments.md: `iterations`,
/// `seconds`, `solved`, `unsolved`, and the held-out blocks `gpr_pro` and
/// `gpr_only`; the rest are extras).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleSummary {
    /// Self-improvement iterations.
    pub iterations: usize,
    /// Wall-clock seconds of the whole experiment (demonstrations, loop,
    /// baseline, held-out evaluation).
    pub seconds: f64,
    /// Environments PRO solved during training (added to the dataset).
    pub solved: usize,
    /// Environments PRO did not solve.
    pub unsolved: usize,
    /// Held-out results of GPR+PRO.
    pub gpr_pro: HeldOut,
    /// Held-out results of GPR-only.
    pub gpr_only: HeldOut,
    /// Seed of the demonstrations, environment sequence and PRO runs.
    pub seed: u64,
    /// Number of held-out environments.
    pub held_out: usize,
    /// Seed of the held-out set.
    pub held_out_seed: u64,
    /// The `o_2` variant that ran: `"walls"` or `"hole_center"`.
    pub objective: String,
    /// The environment layout: `"fixed"` (`[xc, yc, xg, yg]`) or `"free"`
    /// (`[xs, ys, xc, yc, xg, yg]`).
    pub start: String,
    /// The names of the environment vector's entries.
    pub env_names: Vec<String>,
    /// Which demonstrations the mapping started from.
    pub data: DataInfo,
    /// Fraction of the demonstrations that clip the wall (min signed distance < 0).
    pub demo_clip_fraction: f64,
    /// Times the GP raised its jitter level.
    pub jitter_events: usize,
    /// Jitter on the GP diagonals at the end.
    pub final_jitter: f64,
    /// Environments in the final GPR+PRO dataset (demonstrations + solved).
    pub dataset_size: usize,
    /// Mean number of PRO iterations per environment.
    pub pro_iterations_mean: f64,
    /// Fraction of PRO runs that converged before `max_iterations`.
    pub pro_converged_fraction: f64,
    /// Environments where PRO failed numerically (counted as unsolved).
    pub pro_errors: usize,
    /// Solved environments whose stored variances were capped at the
    /// inferred ones (at least one weight).
    pub capped_environments: usize,
    /// Timing breakdown in seconds (not deterministic).
    pub timing: LoopTiming,
    /// With `alpha` chosen automatically: the keys `alpha_chosen`,
    /// `alpha_history` and `alpha_selection_seconds` ([`KernelReport`];
    /// absent with a fixed `alpha`).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<KernelReport>,
}

/// The data description of the simulated demonstration set.
pub fn simulated_data(demos: &ParticleDemoSet, tolerance: f64) -> DataInfo {
    DataInfo {
        source: "simulated demonstrator".into(),
        environments: demos.len(),
        demonstrations: demos.iter().map(|(_, d)| d.len()).sum(),
        merged_entries: 0,
        far_from_start: far_from_start(demos, tolerance),
    }
}

/// Demonstrations whose first point is farther than `tolerance` from their
/// environment's start.
pub fn far_from_start(demos: &ParticleDemoSet, tolerance: f64) -> usize {
    demos
        .iter()
        .map(|(e, ds)| {
            ds.iter()
                .filter(|d| {
                    d.first().is_some_and(|p| {
                        !((p[0] - e.start[0]).hypot(p[1] - e.start[1]) <= tolerance)
                    })
                })
                .count()
        })
        .sum()
}

/// Everything `reproduce particle` needs for its files and plots.
#[derive(Debug, Clone)]
pub struct ParticleOutput {
    /// The headline numbers.
    pub summary: ParticleSummary,
    /// The loop's full result (records, mappings, held-out metrics).
    pub result: LoopResult,
    /// The raw demonstrations.
    pub demos: ParticleDemoSet,
    /// The task settings that ran.
    pub task: ParticleTask,
}

/// The loop configuration of the experiment: `iterations`, `seed`, 200
/// held-out environments from seed 12345, `alpha = 1e-3`.
pub fn loop_config(seed: u64, iterations: usize) -> LoopConfig {
    LoopConfig {
        iterations,
        seed,
        ..LoopConfig::default()
    }
}

/// Run the experiment with the default task (docs/tasks.md): demonstrations from
/// `seed`, `iterations` self-improvement iterations (1000 by default, 200 for
/// `--quick`), 200 held-out environments from seed 12345.
pub fn run(
    seed: u64,
    iterations: usize,
    observer: &mut dyn LoopObserver,
) -> Result<ParticleOutput> {
    run_config(
        ParticleTask::default(),
        &loop_config(seed, iterations),
        observer,
    )
}

/// [`run`] with explicit task settings (e.g. the `hole_center` variant) and
/// loop settings (`cfg.seed` also seeds the demonstrations).
pub fn run_config(
    task: ParticleTask,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<ParticleOutput> {
    let (init, run) = prepare(task, cfg)?;
    run.finish(init, cfg, observer)
}

/// A run of the experiment before its loop: the task, the demonstrations
/// and their description ([`prepare`], [`prepare_with_dataset`]). Its
/// loop is [`super::Trainer::run`] ([`ParticleRun::finish`]) or driven step by step
/// ([`crate::selfimprove::LoopState`], as the Python package does with
/// an executor), then [`ParticleRun::output`].
#[derive(Debug, Clone)]
pub struct ParticleRun {
    /// The task settings.
    pub task: ParticleTask,
    /// The raw demonstrations.
    pub demos: ParticleDemoSet,
    /// Where the demonstrations came from.
    pub data: DataInfo,
    t0: std::time::Instant,
}

/// The simulated demonstrations of [`run_config`] (from `cfg.seed`) and
/// their initial dataset.
pub fn prepare(task: ParticleTask, cfg: &LoopConfig) -> Result<(Dataset, ParticleRun)> {
    let t0 = std::time::Instant::now();
    task.validate()?;
    let (envs, means, vars, demos) =
        particle_initial_dataset_layout(cfg.seed, &task.fit_config(), task.start)?;
    let data = simulated_data(&demos, task.tolerance);
    Ok((
        (envs, means, vars),
        ParticleRun {
            task,
            demos,
            data,
            t0,
        },
    ))
}

impl ParticleRun {
    /// Run the loop from `init` and summarize.
    pub fn finish(
        self,
        init: Dataset,
        cfg: &LoopConfig,
        observer: &mut dyn LoopObserver,
    ) -> Result<ParticleOutput> {
        let result = super::Trainer::new(&self.task)
            .config(cfg.clone())
            .run(init, observer)?;
        Ok(self.output(cfg, result))
    }

    /// The output of the loop's `result` (the summary, with the wall time
    /// since the run was prepared).
    pub fn output(self, cfg: &LoopConfig, result: LoopResult) -> ParticleOutput {
        let clip = clip_fraction(&self.demos);
        let seconds = self.t0.elapsed().as_secs_f64();
        let summary = summarize(&self.task, cfg, &result, clip, self.data, seconds);
        ParticleOutput {
            summary,
            result,
            demos: self.demos,
            task: self.task,
        }
    }
}

/// Run the loop from a user's environment-tagged dataset (the JSON dataset,
/// already parsed): per environment its vector in the task's layout
/// (`[xc, yc, xg, yg]` or `[xs, ys, xc, yc, xg, yg]`) and its
/// demonstrations (validated by [`dataset_statistics_with`]).
/// `demo_clip_fraction` is computed from the demonstrations; `demos` of the
/// output is converted from them; the data's source and merge count go into
/// the summary.
pub fn run_with_dataset(
    task: ParticleTask,
    data: UserData<'_>,
    cfg: &LoopConfig,
    observer: &mut dyn LoopObserver,
) -> Result<ParticleOutput> {
    let (init, run) = prepare_with_dataset(task, data)?;
    run.finish(init, cfg, observer)
}

/// The initial dataset of [`run_with_dataset`] and the run before its loop.
pub fn prepare_with_dataset(
    task: ParticleTask,
    data: UserData<'_>,
) -> Result<(Dataset, ParticleRun)> {
    let t0 = std::time::Instant::now();
    task.validate()?;
    let (envs, means, vars) =
        dataset_statistics_with(data.set, &task.fit_config(), task.start, data.init_var)?;
    let mut demos: ParticleDemoSet = Vec::with_capacity(data.set.len());
    for (env, ds) in data.set {
        let e = task.env(env)?;
        let pts: Vec<Vec<[f64; 2]>> = ds
            .iter()
            .map(|d| d.points.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
            .collect();
        demos.push((e, pts));
    }
    let info = DataInfo {
        source: data.source.to_string(),
        merged_entries: data.merged_entries,
        ..simulated_data(&demos, task.tolerance)
    };
    Ok((
        (envs, means, vars),
        ParticleRun {
            task,
            demos,
            data: info,
            t0,
        },
    ))
}

/// Fraction of demonstrations whose minimum signed distance to the wall is negative.
pub fn clip_fraction(demos: &ParticleDemoSet) -> f64 {
    let (mut clipped, mut total) = (0usize, 0usize);
    for (env, ds) in demos {
        for d in ds {
            total += 1;
            clipped += (min_signed_distance_points(env, d) < 0.0) as usize;
        }
    }
    clipped as f64 / total.max(1) as f64
}

/// Per-environment weight means and variances (paper §4) of a user's
/// environment-tagged particle dataset, validated for the particle task:
/// every environment must have the layout's values (`[xc, yc, xg, yg]`, or
/// `[xs, ys, xc, yc, xg, yg]` with a free start) and every demonstration
/// 2 DoFs (x, y); errors name the environment (`environments[i].env`,
/// `environments[i].demos[j]`).
pub fn dataset_statistics(
    set: &[(Vec<f64>, Vec<Demo>)],
    fit: &FitConfig,
    layout: StartLayout,
) -> Result<Dataset> {
    dataset_statistics_with(set, fit, layout, None)
}

/// [`dataset_statistics`] with a variance floor that admits environments
/// with a single demonstration (`train --init-var`).
pub fn dataset_statistics_with(
    set: &[(Vec<f64>, Vec<Demo>)],
    fit: &FitConfig,
    layout: StartLayout,
    init_var: Option<f64>,
) -> Result<Dataset> {
    let describe = |got: usize| {
        format!(
            "the particle task with a {} start needs {} values [{}], got {got}{}",
            layout.name(),
            layout.env_dim(),
            layout.env_names().join(", "),
            if layout == StartLayout::Fixed && got == 6 {
                " (for [xs, ys, xc, yc, xg, yg] use a free start)"
            } else {
                ""
            }
        )
    };
    super::task_dataset(set, fit, init_var, layout.env_dim(), 2, &describe)
}

fn summarize(
    task: &ParticleTask,
    cfg: &LoopConfig,
    r: &LoopResult,
    clip: f64,
    data: DataInfo,
    seconds: f64,
) -> ParticleSummary {
    let n = r.records.len().max(1) as f64;
    ParticleSummary {
        iterations: cfg.iterations,
        seconds,
        solved: r.solved,
        unsolved: r.unsolved,
        gpr_pro: r.gpr_pro,
        gpr_only: r.gpr_only,
        seed: cfg.seed,
        held_out: cfg.held_out,
        held_out_seed: cfg.held_out_seed,
        objective: task.objective.name().to_string(),
        start: task.start.name().to_string(),
        env_names: task.start.env_names(),
        data,
        demo_clip_fraction: clip,
        jitter_events: r.jitter_events,
        final_jitter: r.mapping.jitter(),
        dataset_size: r.mapping.len(),
        pro_iterations_mean: r
            .records
            .iter()
            .map(|x| x.pro_iterations as f64)
            .sum::<f64>()
            / n,
        pro_converged_fraction: r
            .records
            .iter()
            .filter(|x| x.pro_stopped == crate::optimizer::Stopped::Converged)
            .count() as f64
            / n,
        pro_errors: r.records.iter().filter(|x| x.pro_error.is_some()).count(),
        capped_environments: r.records.iter().filter(|x| x.capped_weights > 0).count(),
        timing: r.timing,
        kernel: r.kernel.clone(),
    }
}
