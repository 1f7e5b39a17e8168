//! Training on the 7-DoF arm task (`train --task arm`, `reproduce arm`;
//! paper §5.3, Figs. 2, 9, 10): 20 demonstrated
//! environments × 3 simulated kinesthetic demonstrations plus the
//! prior-knowledge grid initialize the GP; the refinement loop makes one
//! inference per stored environment (in a seeded random order), optimizes it
//! with PRO and, when the success test passes, replaces that environment's
//! entry ([`crate::selfimprove::run_refine_loop`]); both mappings (GPR+PRO and
//! GPR on the initial set) are evaluated on 200 held-out environments.
//! Then plans are executed by the computed-torque controller on the
//! mismatched plant (Fig. 9), and online switching is tested over seeded
//! trials in which the target or the cylinder moves once.

use super::DataInfo;
use crate::error::{Error, Result};
use crate::mapping::{AlphaSetting, KernelReport, Mode};
use crate::modes::ModalQuery;
use crate::robot::{Executor, ExecutorConfig, Plan, Trace, DEFAULT_BLEND};
use crate::selfimprove::{HeldOut, LoopConfig, LoopObserver, LoopResult, LoopTiming};
use crate::task::{Metrics, Task};
use crate::tasks::arm::{
    arm_collision, arm_initial_dataset, dataset_with_prior, ArmDemoSet, ArmEnv, ArmSettings,
    ArmTask, START,
};
use rand::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod switching;
pub use switching::{switch_trial, SwitchTrial};

/// Switching trials of the full run.
pub const SWITCH_TRIALS: usize = 100;
/// Switching trials of `--quick`.
pub const QUICK_SWITCH_TRIALS: usize = 20;
/// Inferences of `--quick` (the full run makes one per stored environment).
pub const QUICK_INFERENCES: usize = 400;
/// Smallest distance of the tool tip from the cylinder's axis during a
/// switching trial (m).
pub const SWITCH_MIN_AXIS_DISTANCE: f64 = 0.06;
/// Held-out plans executed for the tracking statistics.
pub const TRACKING_PLANS: usize = 10;
/// Hysteresis of the mode chosen when switching (a reward ratio, as
/// [`crate::selfimprove::LoopConfig::mode_margin`]): the new plan keeps the
/// side the old plan passes the (new) cylinder on while its candidate
/// passes the test and `exp(-beta (cost_kept - cost_best)) >= 0.1`.
pub const SWITCH_HYSTERESIS: f64 = 0.1;
/// Observation covariance of the current tool position when a new plan is
/// conditioned on it at a switch (m^2, row-major 2 x 2).
pub const SWITCH_CONDITION_COV: [f64; 4] = [1e-8, 0.0, 0.0, 1e-8];

/// Settings of one run of the experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmConfig {
    /// Seed of the demonstrations, the loop order, PRO and the switching trials.
    pub seed: u64,
    /// Inferences of the refinement loop (`None`: one per stored environment).
    pub inferences: Option<usize>,
    /// Held-out environments (200).
    pub held_out: usize,
    /// Switching trials (100).
    pub switch_trials: usize,
    /// Plan duration (3 s).
    pub duration: f64,
    /// Controller and plant settings (1 kHz, +10 % masses, 0.5 N·m·s/rad).
    pub executor: ExecutorConfig,
    /// Blend when switching plans (0.15 s).
    pub blend: f64,
    /// The task's settings (the paper's by default).
    pub settings: ArmSettings,
    /// The GP kernel's `alpha`: 1 (the paper's value) or chosen from the
    /// data (`"auto"`, [`crate::mapping::select`]; then per side of the
    /// cylinder, re-chosen every 200 replacements).
    pub alpha: AlphaSetting,
    /// One GP per side of the cylinder (the default) or the paper's single GP.
    #[serde(default)]
    pub modes: crate::selfimprove::ModeSetting,
    /// Environments per batch of the refinement loop (1: the paper's loop).
    #[serde(default = "one")]
    pub batch: usize,
}

fn one() -> usize {
    1
}

impl ArmConfig {
    /// The full run (`quick = false`) or the quick one (400 inferences, 20 switching trials).
    pub fn new(seed: u64, quick: bool) -> Self {
        ArmConfig {
            seed,
            inferences: quick.then_some(QUICK_INFERENCES),
            held_out: 200,
            switch_trials: if quick {
                QUICK_SWITCH_TRIALS
            } else {
                SWITCH_TRIALS
            },
            duration: crate::robot::DEFAULT_PLAN_DURATION,
            executor: ExecutorConfig::default(),
            blend: DEFAULT_BLEND,
            settings: ArmSettings::default(),
            alpha: AlphaSetting::Fixed(1.0),
            modes: Default::default(),
            batch: 1,
        }
    }
}

/// Held-out results of one mapping, with the arm's collision rate (the tool
/// or a link capsule intersects the cylinder, [`arm_collision`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmHeldOut {
    /// Fraction of held-out environments passing the success test.
    pub success_rate: f64,
    /// Mean tool-tip start error (m).
    pub start_error: f64,
    /// Mean tool-tip end error (m).
    pub end_error: f64,
    /// Mean tool clearance to the cylinder (m; see [`ArmTask`]).
    pub clearance_mean: f64,
    /// Smallest tool clearance (m).
    pub clearance_min: f64,
    /// Fraction where the tool or a link capsule intersects the cylinder.
    pub collision_rate: f64,
    /// Fraction whose IK fails somewhere along the path.
    pub ik_failure_rate: f64,
    /// Mean of the smallest tool-tip distance to the cylinder's axis (m).
    pub axis_distance_mean: f64,
}

impl ArmHeldOut {
    /// Aggregate held-out metrics (computed with every kinematic check).
    pub fn from_metrics(task: &ArmTask, ms: &[Metrics]) -> Self {
        let h = HeldOut::from_metrics(ms, |m| task.solved(m));
        let n = ms.len().max(1) as f64;
        use crate::tasks::arm::value;
        ArmHeldOut {
            success_rate: h.success_rate,
            start_error: h.start_error,
            end_error: h.end_error,
            clearance_mean: h.clearance_mean,
            clearance_min: h.clearance_min,
            collision_rate: ms.iter().filter(|m| arm_collision(m)).count() as f64 / n,
            ik_failure_rate: ms
                .iter()
                .filter(|m| m.values.get(value::IK_FEASIBLE) != Some(&1.0))
                .count() as f64
                / n,
            axis_distance_mean: ms
                .iter()
                .map(|m| {
                    m.values
                        .get(value::AXIS_DISTANCE)
                        .copied()
                        .unwrap_or(f64::NAN)
                })
                .sum::<f64>()
                / n,
        }
    }
}

/// Tool-tip tracking of executed plans.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    /// RMS tool-tip error over all executed plans' ticks (m).
    pub rms_error_m: f64,
    /// Largest tool-tip error over all executed plans (m).
    pub max_error_m: f64,
    /// Plans executed.
    pub plans: usize,
    /// Largest commanded torque relative to the effort limits.
    pub peak_effort_ratio: f64,
}

/// Switching results.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchingSummary {
    /// Trials run.
    pub trials: usize,
    /// Fraction of trials that reached the new target within 0.02 m with the
    /// tool at least 0.06 m from the cylinder's axis throughout.
    pub success_rate: f64,
    /// Trials where the target moved (the rest moved the cylinder).
    pub target_moves: usize,
    /// Mean final tool-tip distance to the new target over the executed trials (m).
    pub end_error_mean: f64,
    /// Smallest tool-tip distance to the (current) cylinder's axis over all trials (m).
    pub axis_distance_min: f64,
    /// Trials whose new plan passes the (new) cylinder on the other side
    /// than the old plan did.
    pub side_changes: usize,
}

/// `summary.json` of `reproduce arm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmSummary {
    /// Environments of the initial dataset (demonstrated + grid).
    pub environments: usize,
    /// Demonstrated environments.
    pub demonstrated_environments: usize,
    /// Prior-knowledge grid entries.
    pub grid_environments: usize,
    /// Inferences made by the refinement loop.
    pub inferences: usize,
    /// Inferences whose PRO result passed the success test (entry replaced).
    pub solved: usize,
    /// Wall-clock seconds of the whole experiment.
    pub seconds: f64,
    /// Held-out results of GPR+PRO.
    pub gpr_pro: ArmHeldOut,
    /// Held-out results of GPR on the initial set.
    pub gpr_only: ArmHeldOut,
    /// Plan execution (Fig. 9).
    pub tracking: TrackingSummary,
    /// Online switching.
    pub switching: SwitchingSummary,
    /// Seed.
    pub seed: u64,
    /// Held-out environments.
    pub held_out: usize,
    /// Seed of the held-out set.
    pub held_out_seed: u64,
    /// Data description.
    pub data: DataInfo,
    /// Mean PRO iterations per inference.
    pub pro_iterations_mean: f64,
    /// Timing breakdown of the loop (s).
    pub timing: LoopTiming,
    /// Seconds of the execution and switching part.
    pub execution_seconds: f64,
    /// The GPR+PRO mapping's modes and their entries (one, `single`, with
    /// `--modes 1`).
    #[serde(default)]
    pub modes: Vec<crate::modes::ModeInfo>,
    /// What `proguide plan` gives on the held-out environments
    /// ([`PlanSummary`]).
    pub plan: PlanSummary,
    /// With `alpha` chosen automatically: the keys `alpha_chosen`,
    /// `alpha_history` and `alpha_selection_seconds` ([`KernelReport`];
    /// absent with a fixed `alpha`).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<KernelReport>,
}

/// What `proguide plan` gives on the held-out environments: the first mode
/// (in score order) whose inferred path passes the success test, else the
/// first of the two best modes that passes after PRO's refinement
/// ([`refine_modes`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanSummary {
    /// Fraction of the held-out environments with a passing path.
    pub success_rate: f64,
    /// Of those, the ones whose path came from PRO's refinement.
    pub refined: usize,
    /// Environments where no mode's inferred path passed (refinement was tried).
    pub tried: usize,
    /// Seconds spent on those environments (alternatives and refinement).
    pub seconds: f64,
}

/// [`PlanSummary`] of `mapping` on `envs`, whose held-out metrics (of the
/// best mode's inferred path) are `best`.
fn plan_summary(
    full: &ArmTask,
    mapping: &crate::mapping::ModalMapping,
    envs: &[Vec<f64>],
    best: &[Metrics],
) -> Result<PlanSummary> {
    let t0 = std::time::Instant::now();
    let shape = full.shape();
    let q = ModalQuery::exact(full, mapping, &shape, Default::default())?;
    let failed: Vec<&Vec<f64>> = envs
        .iter()
        .zip(best)
        .filter(|(_, m)| !full.solved(m))
        .map(|(e, _)| e)
        .collect();
    let passes = |e: &[f64], mean: &[f64]| -> bool {
        let p = q.scorer().trajectory(mean);
        full.solved(&full.metrics(e, &p))
    };
    // (None: no path; Some(refined))
    let outcomes: Vec<Option<bool>> = failed
        .par_iter()
        .map(|e| -> Result<Option<bool>> {
            let alts = q.alternatives(e)?;
            if alts.iter().any(|a| passes(e, &a.mean)) {
                return Ok(Some(false));
            }
            let runs = refine_modes(full, &alts, e)?;
            Ok(runs
                .iter()
                .any(|r| !r.mean.is_empty() && passes(e, &r.mean))
                .then_some(true))
        })
        .collect::<Result<_>>()?;
    let ok = envs.len() - failed.len() + outcomes.iter().flatten().count();
    Ok(PlanSummary {
        success_rate: ok as f64 / envs.len().max(1) as f64,
        refined: outcomes.iter().flatten().filter(|r| **r).count(),
        tried: failed.len(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One executed plan (for the figures).
#[derive(Debug, Clone)]
pub struct Execution {
    /// The environment.
    pub env: ArmEnv,
    /// The joint waypoints (the IK of the mean).
    pub waypoints: Vec<Vec<f64>>,
    /// The controller's record.
    pub trace: Trace,
}

/// Everything `reproduce arm` writes.
#[derive(Debug, Clone)]
pub struct ArmOutput {
    /// Headline numbers.
    pub summary: ArmSummary,
    /// The loop's result.
    pub result: LoopResult,
    /// Held-out metrics with every kinematic check, GPR+PRO.
    pub held_out_gpr_pro: Vec<Metrics>,
    /// The same for GPR-only.
    pub held_out_gpr_only: Vec<Metrics>,
    /// The raw demonstrations.
    pub demos: ArmDemoSet,
    /// The task.
    pub task: ArmTask,
    /// The plan shown in the figures.
    pub execution: Execution,
    /// Switching trials.
    pub switches: Vec<SwitchTrial>,
}

/// The mean tool-tip path of the best mode a mapping infers for `env`
/// (`query` scores every mode, [`crate::modes`]).
pub fn mean_path(query: &ModalQuery<'_>, env: &ArmEnv) -> Result<Vec<[f64; 2]>> {
    let best = query.best(&env.to_vec())?;
    Ok(points(&query.scorer().trajectory(&best.mean)))
}

fn points(traj: &[f64]) -> Vec<[f64; 2]> {
    traj.chunks_exact(2).map(|p| [p[0], p[1]]).collect()
}

/// Standard deviation floor (m, per weight) of the start distribution when
/// [`refine_modes`] refines an inference with PRO: half the task's 0.02 m
/// start and end tolerance. Where no mode's inference passes the success
/// test its posterior variances are often tiny (the environment lies among
/// stored ones), so PRO started from them barely explores: on the 14
/// held-out environments of `reproduce arm` (seed 0) whose inferred paths
/// fail, PRO from the inferred variances solves 5, with this floor 7
/// (1e-5 m^2 also 5, 4e-4 m^2 also 7).
pub const REFINE_SD: f64 = 0.01;

/// PRO from the two best-scored modes' inferences at `env` (`alts`, best
/// first), as the self-improvement loop runs it for a new environment (the
/// task's objectives and PRO settings, the random stream
/// `stream(0, "plan-refine", 0)`), each weight's start variance floored at
/// [`REFINE_SD`]^2: what `proguide plan` tries when no mode's inferred path
/// passes the success test. Returns one outcome per refined mode, in the
/// order of `alts`; a run that failed numerically has an empty mean.
pub fn refine_modes(
    task: &ArmTask,
    alts: &[crate::modes::Alternative],
    env: &[f64],
) -> Result<Vec<crate::selfimprove::RunOutcome>> {
    let floor = REFINE_SD * REFINE_SD;
    let job = crate::selfimprove::Job {
        index: 0,
        seed: 0,
        env: env.to_vec(),
        runs: alts
            .iter()
            .take(2)
            .map(|a| crate::selfimprove::JobRun {
                mode: a.mode(),
                mean: a.mean.clone(),
                var: a.var.iter().map(|v| v.max(floor)).collect(),
                purpose: "plan-refine".into(),
            })
            .collect(),
    };
    Ok(crate::selfimprove::run_job(task, &task.optim_config(), &job)?.runs)
}

/// The plan of a tool-tip path (paper §5.3, Fig. 9): the IK of every step,
/// warm-started along the path, timed over `duration` seconds with zero
/// start and end velocity ([`Plan`]). Errors name the first infeasible step.
pub fn plan_path(
    task: &ArmTask,
    path: &[[f64; 2]],
    duration: f64,
) -> Result<(Plan, Vec<Vec<f64>>)> {
    let ik = task.robot.path_ik(path);
    let s = &task.settings;
    let chain = task.robot.chain();
    for (k, r) in ik.reports.iter().enumerate() {
        let ok = r.position_error <= s.ik_position_tolerance
            && r.rotation_error <= s.ik_axis_tolerance_deg.to_radians()
            && chain.within_limits(&ik.q[k], 1e-9);
        if !ok {
            return Err(Error::invalid(
                "plan",
                format!(
                    "infeasible at step {k} of {}: the tool tip ({:.4}, {:.4}) has IK position \
                     error {:.2e} m and tool-axis error {:.3} deg (limits {:.0e} m, {} deg)",
                    path.len(),
                    path[k][0],
                    path[k][1],
                    r.position_error,
                    r.rotation_error.to_degrees(),
                    s.ik_position_tolerance,
                    s.ik_axis_tolerance_deg
                ),
            ));
        }
    }
    let plan = Plan::new(&ik.q, duration)?;
    Ok((plan, ik.q))
}

/// Execute a plan on the mismatched plant; returns the trace.
pub fn execute(task: &ArmTask, plan: Plan, cfg: &ExecutorConfig) -> Result<Trace> {
    let mut ex = Executor::new(
        task.robot.chain(),
        plan,
        task.robot.ik().tool(),
        cfg.clone(),
    )?;
    ex.run_to_end()?;
    Ok(ex.into_trace())
}

/// Run the whole experiment.
pub fn run(cfg: &ArmConfig, observer: &mut dyn LoopObserver) -> Result<ArmOutput> {
    let t0 = std::time::Instant::now();
    let task = ArmTask::new(cfg.settings.clone())?;
    let fit = task.settings.fit_config();
    let (envs, means, vars, demos, grid) = arm_initial_dataset(cfg.seed, &fit)?;
    let data = DataInfo {
        source: "simulated demonstrator".into(),
        environments: demos.len(),
        demonstrations: demos.iter().map(|(_, d)| d.len()).sum(),
        merged_entries: 0,
        far_from_start: demos
            .iter()
            .flat_map(|(_, ds)| ds.iter())
            .filter(|d| {
                d.first().is_none_or(|p| {
                    !((p[0] - START[0]).hypot(p[1] - START[1]) <= task.settings.tolerance)
                })
            })
            .count(),
    };
    run_from(
        task,
        (envs, means, vars),
        demos,
        grid,
        data,
        cfg,
        observer,
        t0,
    )
}

/// Run the experiment from a user's demonstrations (per environment
/// `[xp, yp, xg, yg]` and its tool-tip `(x, y)` demonstrations), with the
/// prior grid added.
pub fn run_with_dataset(
    data: super::UserData<'_>,
    cfg: &ArmConfig,
    observer: &mut dyn LoopObserver,
) -> Result<ArmOutput> {
    let t0 = std::time::Instant::now();
    let task = ArmTask::new(cfg.settings.clone())?;
    let fit = task.settings.fit_config();
    let describe = |got: usize| format!("the arm task needs 4 values [xp, yp, xg, yg], got {got}");
    let stats = super::task_dataset(data.set, &fit, data.init_var, 4, 2, &describe)?;
    let (init, grid) = dataset_with_prior(stats, &fit)?;
    let mut demos: ArmDemoSet = Vec::new();
    for (env, ds) in data.set {
        let e = ArmEnv::from_slice(env)?;
        demos.push((
            e,
            ds.iter()
                .map(|d| d.points.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
                .collect(),
        ));
    }
    let info = DataInfo {
        source: data.source.to_string(),
        environments: data.set.len(),
        demonstrations: data.set.iter().map(|(_, d)| d.len()).sum(),
        merged_entries: data.merged_entries,
        far_from_start: 0,
    };
    run_from(task, init, demos, grid, info, cfg, observer, t0)
}

/// The refinement loop of [`run`] on `init` (its loop settings from `cfg`).
fn refine(
    task: &ArmTask,
    init: crate::mapping::Dataset,
    cfg: &ArmConfig,
    observer: &mut dyn LoopObserver,
) -> Result<(LoopConfig, LoopResult)> {
    let (alpha, auto_alpha) = cfg.alpha.validated()?.split(1.0);
    let lc = LoopConfig {
        iterations: cfg.inferences.unwrap_or(init.0.len()),
        seed: cfg.seed,
        held_out: cfg.held_out,
        gp: crate::mapping::GpConfig {
            alpha,
            ..Default::default()
        },
        auto_alpha,
        modes: cfg.modes,
        batch: cfg.batch,
        ..LoopConfig::default()
    };
    let result = super::Trainer::new(task)
        .config(lc.clone())
        .kind(super::LoopKind::Refine)
        .run(init, observer)?;
    Ok((lc, result))
}

/// Train the arm task's mapping exactly as [`run`] does (the simulated
/// demonstrations of `cfg.seed` with the prior-knowledge grid, then the
/// refinement loop), without the kinematic re-evaluation of the held-out
/// set, the executions and the switching trials: the mapping `run` would
/// save, and the loop's result (its held-out figures are the loop's own,
/// on `cfg.held_out` environments). What the teleoperation study trains
/// when it finds no arm model.
pub fn train_mapping(
    cfg: &ArmConfig,
    observer: &mut dyn LoopObserver,
) -> Result<(crate::mapping::MappingModel, LoopResult)> {
    let task = ArmTask::new(cfg.settings.clone())?;
    let (envs, means, vars, _, _) = arm_initial_dataset(cfg.seed, &task.settings.fit_config())?;
    let (_, result) = refine(&task, (envs, means, vars), cfg, observer)?;
    let model = crate::mapping::MappingModel::of_task(&task, result.mapping.clone())?;
    Ok((model, result))
}

#[allow(clippy::too_many_arguments)]
fn run_from(
    task: ArmTask,
    init: crate::mapping::Dataset,
    demos: ArmDemoSet,
    grid: usize,
    data: DataInfo,
    cfg: &ArmConfig,
    observer: &mut dyn LoopObserver,
    t0: std::time::Instant,
) -> Result<ArmOutput> {
    let m = init.0.len();
    let (lc, result) = refine(&task, init, cfg, observer)?;

    // The held-out set again with every kinematic check (for the collision rate).
    let full = ArmTask {
        always_check_kinematics: true,
        ..task.clone()
    };
    let shape = task.shape();
    let tol = crate::selfimprove::SCORE_FAST_TOL;
    let q_pro = ModalQuery::fast(&task, &result.mapping, &shape, lc.score, tol)?;
    let q_only = ModalQuery::fast(&task, &result.baseline, &shape, lc.score, tol)?;
    let eval = |q: &ModalQuery<'_>| -> Result<Vec<Metrics>> {
        result
            .held_out_envs
            .par_iter()
            .map(|e| {
                let env = ArmEnv::from_slice(e)?;
                let p: Vec<f64> = mean_path(q, &env)?.into_iter().flatten().collect();
                Ok(full.metrics(e, &p))
            })
            .collect()
    };
    let held_out_gpr_pro = eval(&q_pro)?;
    let held_out_gpr_only = eval(&q_only)?;
    let plan = plan_summary(
        &full,
        &result.mapping,
        &result.held_out_envs,
        &held_out_gpr_pro,
    )?;

    // Execution: the first held-out environments the GPR+PRO mapping solves.
    let t_exec = std::time::Instant::now();
    let picks: Vec<ArmEnv> = result
        .held_out_envs
        .iter()
        .zip(&held_out_gpr_pro)
        .filter(|(_, m)| full.solved(m))
        .map(|(e, _)| ArmEnv::from_slice(e))
        .take(TRACKING_PLANS)
        .collect::<Result<_>>()?;
    let executions: Vec<Execution> = picks
        .par_iter()
        .map(|env| {
            let path = mean_path(&q_pro, env)?;
            let (plan, waypoints) = plan_path(&full, &path, cfg.duration)?;
            Ok(Execution {
                env: *env,
                waypoints,
                trace: execute(&full, plan, &cfg.executor)?,
            })
        })
        .collect::<Result<_>>()?;
    let (mut sum2, mut ticks, mut max, mut peak) = (0.0, 0usize, 0.0f64, 0.0f64);
    for ex in &executions {
        let t = ex.trace.tracking(full.robot.chain());
        sum2 += t.rms * t.rms * ex.trace.len() as f64;
        ticks += ex.trace.len();
        max = max.max(t.max);
        peak = peak.max(t.peak_effort_ratio);
    }
    let tracking = TrackingSummary {
        rms_error_m: (sum2 / ticks.max(1) as f64).sqrt(),
        max_error_m: max,
        plans: executions.len(),
        peak_effort_ratio: peak,
    };
    // The figure shows the execution with the largest detour.
    let execution = executions
        .into_iter()
        .max_by(|a, b| {
            let d = |e: &Execution| {
                e.trace
                    .tool
                    .iter()
                    .map(|p| {
                        crate::geometry::shapes::point_segment_distance(
                            p,
                            &crate::tasks::arm::tip_point(START),
                            &crate::tasks::arm::tip_point(e.env.goal),
                        )
                    })
                    .fold(0.0, f64::max)
            };
            d(a).total_cmp(&d(b))
        })
        .ok_or_else(|| {
            Error::Numerical("no held-out environment was solved: nothing to execute".into())
        })?;

    let switches: Vec<SwitchTrial> = (0..cfg.switch_trials)
        .into_par_iter()
        .map(|i| switch_trial(&full, &q_pro, cfg, i))
        .collect::<Result<_>>()?;
    let n_sw = switches.len().max(1) as f64;
    let switching = SwitchingSummary {
        trials: switches.len(),
        success_rate: switches.iter().filter(|s| s.success).count() as f64 / n_sw,
        target_moves: switches.iter().filter(|s| s.target_moved).count(),
        end_error_mean: {
            let e: Vec<f64> = switches
                .iter()
                .map(|s| s.end_error)
                .filter(|v| v.is_finite())
                .collect();
            e.iter().sum::<f64>() / e.len().max(1) as f64
        },
        axis_distance_min: switches
            .iter()
            .map(|s| s.axis_distance)
            .fold(f64::INFINITY, f64::min),
        side_changes: switches
            .iter()
            .filter(|s| !s.new_path.is_empty() && s.new_mode != s.old_mode)
            .count(),
    };
    let execution_seconds = t_exec.elapsed().as_secs_f64();

    let n = result.records.len().max(1) as f64;
    let summary = ArmSummary {
        environments: m,
        demonstrated_environments: m - grid,
        grid_environments: grid,
        inferences: result.records.len(),
        solved: result.solved,
        seconds: t0.elapsed().as_secs_f64(),
        gpr_pro: ArmHeldOut::from_metrics(&full, &held_out_gpr_pro),
        gpr_only: ArmHeldOut::from_metrics(&full, &held_out_gpr_only),
        tracking,
        switching,
        seed: cfg.seed,
        held_out: cfg.held_out,
        held_out_seed: lc.held_out_seed,
        data,
        pro_iterations_mean: result
            .records
            .iter()
            .map(|r| r.pro_iterations as f64)
            .sum::<f64>()
            / n,
        timing: result.timing,
        execution_seconds,
        modes: crate::modes::mode_infos(&result.mapping, &result.baseline, &result.held_out_modes),
        plan,
        kernel: result.kernel.clone(),
    };
    Ok(ArmOutput {
        summary,
        result,
        held_out_gpr_pro,
        held_out_gpr_only,
        demos,
        task,
        execution,
        switches,
    })
}
