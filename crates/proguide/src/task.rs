//! The interface between a task and the self-improvement loop: the
//! [`Task`] trait, the [`Metrics`] of a trajectory and their held-out
//! aggregate ([`HeldOut`]).
//!
//! Tasks (`crate::tasks`) implement [`Task`]; the loop
//! (`crate::selfimprove`) uses it. This module imports neither.

use crate::error::Result;
use crate::mapping::PrompShape;
use crate::objective::Objective;
use crate::optimizer::OptimConfig;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// A task the self-improvement loop can learn (docs/math.md, docs/tasks.md): it owns the
/// environment distribution, the PRO objectives, the metrics and the success
/// test.
pub trait Task: Sync {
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
