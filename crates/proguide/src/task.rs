//! The interface between a task and the self-improvement loop: the
//! [`Task`] trait, the [`Metrics`] of a trajectory and their held-out
//! aggregate ([`HeldOut`]).
//!
//! Tasks (`crate::tasks`) implement [`Task`]; the loop
//! (`crate::selfimprove`) uses it. This module imports neither.

use crate::error::Result;
use crate::mapping::{Mode, PrompShape, TaskInfo};
use crate::objective::Objective;
use crate::optimizer::OptimConfig;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// A task's defaults for two lengths of the virtual guide
/// (`guide::GuideConfig::reacquire` and `end_capture`; 0 = off).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GuideLengths {
    /// Re-acquisition distance: a device farther than this from the mean in
    /// the search window may pick the mean up ahead.
    pub reacquire: f64,
    /// End capture distance: a device closer than this to the mean's end is
    /// at phase 1.
    pub end_capture: f64,
}

/// A task the self-improvement loop can learn (docs/math.md, docs/tasks.md): it owns the
/// environment distribution, the PRO objectives, the metrics and the success
/// test.
pub trait Task: Send + Sync {
    /// Short name (e.g. `"particle"`).
    fn name(&self) -> &str;
    /// Length `E` of an environment vector.
    fn env_dim(&self) -> usize;
    /// Draw one environment (the task's ranges, e.g. docs/tasks.md) from `rng`.
    fn sample_env(&self, rng: &mut Rng) -> Vec<f64>;
    /// The PRO objectives for environment `env`, in optimization order.
    fn objectives(&self, env: &[f64]) -> Result<Vec<Objective>>;
    /// Metrics of a mean trajectory (`T x D` row-major) in environment `env`
    /// (docs/tasks.md's pre-optimization metrics).
    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> Metrics;
    /// The success test (docs/tasks.md `solved`).
    fn solved(&self, m: &Metrics) -> bool;
    /// PRO settings (beta, samples, iterations, relevance).
    fn optim_config(&self) -> OptimConfig;
    /// Shape of the ProMPs (DoFs, basis, steps).
    fn shape(&self) -> PrompShape;
    /// Names of [`Metrics::values`] (none by default).
    fn value_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// Names of the obstacles a trajectory can pass on either side
    /// (docs/math.md, "Modes"); none by default: the task has one mode.
    /// `k` obstacles give up to `2^k` modes ([`Mode`]).
    fn obstacles(&self) -> Vec<String> {
        Vec::new()
    }
    /// The mode of a trajectory (`T x D` row-major) in `env`: bit `i` set
    /// when it passes obstacle `i` on its left ([`side_of`]). The default,
    /// for tasks without obstacles, is [`Mode::SINGLE`].
    fn mode(&self, env: &[f64], traj: &[f64]) -> Mode {
        let _ = (env, traj);
        Mode::SINGLE
    }
    /// Whether a trajectory goes *through* an obstacle rather than past it:
    /// closer than the task's success test allows. Such a trajectory is in
    /// no mode, so an initial entry with such a mean (a prior that the task
    /// rejects) is kept out of the multimodal mapping; the loop still
    /// visits its environment. Default: never.
    fn through_obstacle(&self, env: &[f64], traj: &[f64]) -> bool {
        let _ = (env, traj);
        false
    }
    /// Lengths a virtual guide for this task uses by default (in the units
    /// of the trajectory's positions): `guide serve --model`, the workbench
    /// and the teleoperation study start from them. Default: both off.
    fn guide_lengths(&self) -> GuideLengths {
        GuideLengths::default()
    }
    /// The obstacles as points with the clearance the success test asks of
    /// them (none by default).
    fn point_obstacles(&self, env: &[f64]) -> Vec<(PointObstacle, f64)> {
        let _ = env;
        Vec::new()
    }
    /// What a mapping model trained for this task records about it (the
    /// `"task"` object of a model file, [`crate::mapping::MappingModel::of_task`]);
    /// `None` (the default) records nothing.
    fn task_info(&self) -> Option<TaskInfo> {
        None
    }
}

/// A point obstacle in two of a trajectory's DoFs, for [`modes_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointObstacle {
    /// The two DoFs (e.g. `[0, 1]` for `x, y`).
    pub dofs: [usize; 2],
    /// The obstacle's position in those DoFs.
    pub point: [f64; 2],
}

/// Whether a trajectory (`T x D` row-major, `dofs` = `D`) passes `obstacle`
/// on its **left**, seen travelling from its first to its last point (the
/// documented side rule, docs/math.md "Modes"): with `d` the start-to-end
/// direction and `c` the trajectory's closest point to the obstacle `p`
/// (the first one on ties), left when `d x (c - p) >= 0` (the obstacle is
/// then on the traveller's right). A trajectory through the obstacle's
/// centre, or one that ends where it starts, counts as left. Non-finite
/// values count as left too (such a trajectory solves nothing).
pub fn side_of(traj: &[f64], dofs: usize, obstacle: &PointObstacle) -> bool {
    let [a, b] = obstacle.dofs;
    let steps = traj.len().checked_div(dofs).unwrap_or(0);
    if steps == 0 || a >= dofs || b >= dofs {
        return true;
    }
    let at = |t: usize| [traj[t * dofs + a], traj[t * dofs + b]];
    let (s, e) = (at(0), at(steps - 1));
    let d = [e[0] - s[0], e[1] - s[1]];
    let p = obstacle.point;
    let mut best = (f64::INFINITY, s);
    for t in 0..steps {
        let c = at(t);
        let r2 = (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2);
        if r2 < best.0 {
            best = (r2, c);
        }
    }
    let c = best.1;
    let cross = d[0] * (c[1] - p[1]) - d[1] * (c[0] - p[0]);
    !(cross < 0.0)
}

/// The mode of a trajectory among point obstacles: bit `i` set when it
/// passes `obstacles[i]` on its left ([`side_of`]).
pub fn modes_of(traj: &[f64], dofs: usize, obstacles: &[PointObstacle]) -> Mode {
    let mut bits = 0u32;
    for (i, o) in obstacles.iter().enumerate().take(32) {
        if side_of(traj, dofs, o) {
            bits |= 1 << i;
        }
    }
    Mode(bits)
}

/// Metrics of one trajectory: start error `|tau(0) - s|`, end error
/// `|tau(T-1) - g|`, clearance (the smallest distance to the obstacles along
/// the trajectory; negative: collision), and task-specific `values` named by
/// [`Task::value_names`] (e.g. the objective values of a task declared in a
/// file, or the arm's IK and link-collision checks). A task without a start,
/// goal or obstacle reports NaN for that metric.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Distance of the first position from the start.
    pub start_error: f64,
    /// Distance of the last position from the goal.
    pub end_error: f64,
    /// Minimum signed distance to the obstacles along the trajectory.
    pub clearance: f64,
    /// Task-specific values, in the order of [`Task::value_names`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub values: Vec<f64>,
}

impl Metrics {
    /// All three values NaN (an environment PRO failed on, an empty
    /// trajectory).
    pub fn nan() -> Self {
        Metrics {
            start_error: f64::NAN,
            end_error: f64::NAN,
            clearance: f64::NAN,
            values: Vec::new(),
        }
    }
}

/// Held-out results of one mapping (docs/math.md step 4): the task's success test
/// applied to the inferred mean trajectory, no optimization.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// Fraction of held-out environments solved.
    pub success_rate: f64,
    /// Mean start error.
    pub start_error: f64,
    /// Mean end error.
    pub end_error: f64,
    /// Mean clearance.
    pub clearance_mean: f64,
    /// Minimum clearance.
    pub clearance_min: f64,
    /// Fraction with clearance < 0.
    pub collision_rate: f64,
}

impl HeldOut {
    /// Aggregate per-environment metrics with the success test `solved`.
    pub fn from_metrics(ms: &[Metrics], solved: impl Fn(&Metrics) -> bool) -> HeldOut {
        let n = ms.len() as f64;
        let mean = |f: fn(&Metrics) -> f64| ms.iter().map(f).sum::<f64>() / n;
        HeldOut {
            success_rate: ms.iter().filter(|m| solved(m)).count() as f64 / n,
            start_error: mean(|m| m.start_error),
            end_error: mean(|m| m.end_error),
            clearance_mean: mean(|m| m.clearance),
            clearance_min: ms.iter().map(|m| m.clearance).fold(f64::INFINITY, f64::min),
            collision_rate: ms.iter().filter(|m| m.clearance < 0.0).count() as f64 / n,
        }
    }
}

impl crate::mapping::MappingModel {
    /// The model of a mapping trained for `task`: the task's ProMP shape
    /// and its record ([`crate::task::Task::task_info`]), what `proguide
    /// train` writes as `model.json`.
    pub fn of_task(
        task: &dyn Task,
        mapping: crate::mapping::ModalMapping,
    ) -> Result<crate::mapping::MappingModel> {
        let mut model = Self::new(task.shape(), mapping)?;
        model.task = task.task_info();
        Ok(model)
    }
}
