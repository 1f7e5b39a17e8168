//! The optimizer loop, written once for every variant (diagonal PRO, RWR
//! and RWPO, full-covariance PRO and RWR): iterations, one [`Step`] per
//! objective, the trace record, the observer and the convergence window.

use super::{
    check_values, IterationRecord, ObjectiveStep, Observer, OptimConfig, Stopped, TraceRow,
};
use crate::error::Result;
use crate::objective::CostModel;
use crate::relevance::SkipReason;

/// The record of an objective that was sampled this iteration; also feeds the
/// convergence window with the spread of its values.
fn sampled_step(
    name: &str,
    values: &[f64],
    relevance: Option<Vec<f64>>,
    k: usize,
    window: &mut Window,
) -> ObjectiveStep {
    let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    window.push(k, lo, hi);
    ObjectiveStep {
        name: name.to_string(),
        skipped: None,
        mean_sampled: values.iter().sum::<f64>() / values.len() as f64,
        min_sampled: lo,
        max_sampled: hi,
        relevance,
    }
}

/// Convergence window: for each objective, the (min, max) of its sampled values
/// in the last `window` non-skipped iterations.
struct Window {
    per_obj: Vec<std::collections::VecDeque<(f64, f64)>>,
    window: usize,
}

impl Window {
    fn new(k: usize, window: usize) -> Self {
        Window {
            per_obj: vec![Default::default(); k],
            window,
        }
    }
    fn push(&mut self, k: usize, lo: f64, hi: f64) {
        let q = &mut self.per_obj[k];
        q.push_back((lo, hi));
        if q.len() > self.window {
            q.pop_front();
        }
    }
    /// Converged when every objective that was ever evaluated has `window`
    /// entries whose overall spread is at most `eps`.
    fn converged(&self, eps: f64) -> bool {
        let mut any = false;
        for q in &self.per_obj {
            if q.is_empty() {
                continue;
            }
            any = true;
            if q.len() < self.window {
                return false;
            }
            let lo = q.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            let hi = q.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            if hi - lo > eps {
                return false;
            }
        }
        any
    }
}

/// What the objectives of one iteration share: the model, the iteration
/// number, the records so far, the convergence window and the evaluation
/// workspace.
pub(super) struct Pass<'a> {
    pub(super) model: &'a dyn CostModel,
    pub(super) it: usize,
    pub(super) steps: Vec<ObjectiveStep>,
    pub(super) eval_ws: Vec<f64>,
    window: Window,
    one: [f64; 1],
}

impl Pass<'_> {
    /// Record objective `k` as skipped this iteration, with its value on
    /// the current `mean`.
    pub(super) fn skip(
        &mut self,
        k: usize,
        name: &str,
        mean: &[f64],
        reason: SkipReason,
    ) -> Result<()> {
        self.model
            .evaluate(k, mean, &mut self.one, &mut self.eval_ws);
        check_values(name, "the value on the mean", self.it, &self.one)?;
        self.steps.push(ObjectiveStep {
            name: name.to_string(),
            skipped: Some(reason),
            mean_sampled: self.one[0],
            min_sampled: self.one[0],
            max_sampled: self.one[0],
            relevance: None,
        });
        Ok(())
    }

    /// Record objective `k` as sampled this iteration (see [`sampled_step`]).
    pub(super) fn sampled(
        &mut self,
        name: &str,
        values: &[f64],
        relevance: Option<Vec<f64>>,
        k: usize,
    ) {
        let step = sampled_step(name, values, relevance, k, &mut self.window);
        self.steps.push(step);
    }
}

/// One optimizer variant: the update for one objective, and the
/// distribution it holds.
pub(super) trait Step {
    /// Sample and update for objective `k` (or skip it), recording it in `pass`.
    fn objective(&mut self, k: usize, name: &str, pass: &mut Pass<'_>) -> Result<()>;
    /// The current mean and variances, for the record of an iteration.
    fn mean_var(&mut self) -> (&[f64], &[f64]);
}

/// Run `step` for every objective, for up to `cfg.max_iterations`
/// iterations, recording each iteration and stopping early when the
/// convergence window closes. Returns the number of iterations, why the
/// loop stopped and the trace.
pub(super) fn run(
    model: &dyn CostModel,
    cfg: &OptimConfig,
    names: &[String],
    observer: &mut dyn Observer,
    step: &mut dyn Step,
) -> Result<(usize, Stopped, Vec<TraceRow>)> {
    let k_obj = names.len();
    let mut pass = Pass {
        model,
        it: 0,
        steps: Vec::with_capacity(k_obj),
        eval_ws: Vec::new(),
        window: Window::new(k_obj, cfg.window),
        one: [0.0],
    };
    let mut trace = Vec::new();
    let mut mean_vals = Vec::with_capacity(k_obj);
    let mut stopped = Stopped::MaxIterations;
    let mut iterations = 0;
    for it in 0..cfg.max_iterations {
        pass.it = it;
        pass.steps.clear();
        for (k, name) in names.iter().enumerate() {
            step.objective(k, name, &mut pass)?;
        }
        iterations = it + 1;
        let (mean, var) = step.mean_var();
        record(
            model,
            cfg,
            it,
            &pass.steps,
            mean,
            var,
            &mut mean_vals,
            &mut pass.eval_ws,
            &mut trace,
            observer,
        )?;
        if pass.window.converged(cfg.epsilon) {
            stopped = Stopped::Converged;
            break;
        }
    }
    Ok((iterations, stopped, trace))
}

#[allow(clippy::too_many_arguments)]
fn record(
    model: &dyn CostModel,
    cfg: &OptimConfig,
    it: usize,
    steps: &[ObjectiveStep],
    mean: &[f64],
    var: &[f64],
    mean_vals: &mut Vec<f64>,
    eval_ws: &mut Vec<f64>,
    trace: &mut Vec<TraceRow>,
    observer: &mut dyn Observer,
) -> Result<()> {
    mean_vals.clear();
    if cfg.trace_mean {
        let mut one = [0.0];
        for (k, s) in steps.iter().enumerate() {
            model.evaluate(k, mean, &mut one, eval_ws);
            check_values(&s.name, "the value on the mean trajectory", it, &one)?;
            mean_vals.push(one[0]);
        }
    }
    for s in steps {
        check_values(
            &s.name,
            "the mean sampled value",
            it,
            &[s.mean_sampled, s.min_sampled, s.max_sampled],
        )?;
    }
    trace.push(TraceRow {
        iteration: it,
        objectives: steps
            .iter()
            .map(|s| (s.name.clone(), s.mean_sampled))
            .collect(),
        mean_trajectory_objectives: steps
            .iter()
            .zip(mean_vals.iter())
            .map(|(s, v)| (s.name.clone(), *v))
            .collect(),
        skipped: steps
            .iter()
            .filter(|s| s.skipped.is_some())
            .map(|s| s.name.clone())
            .collect(),
    });
    observer.on_iteration(&IterationRecord {
        iteration: it,
        objectives: steps,
        mean_objectives: mean_vals,
        mean,
        var,
    });
    Ok(())
}
