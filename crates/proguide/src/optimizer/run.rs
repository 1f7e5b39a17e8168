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

/// The trace's values on the mean of an iteration, for objectives that
/// [prefer fewer calls](CostModel::prefers_fewer_calls): after iteration
/// `it` the mean is held here, each such objective's first batch of
/// iteration `it + 1` gets it as one extra last row (the others are
/// evaluated on it alone when the record is made), and that row's value is kept for
/// the record of iteration `it` (made once every objective has had its
/// batch). The other rows' values are those of the batch on its own (rows
/// are independent), so the results are the same as with separate calls.
struct MeanRows<'a> {
    inner: &'a dyn CostModel,
    pending: std::sync::Mutex<Pending>,
}

#[derive(Default)]
struct Pending {
    /// The held mean (empty when nothing is held).
    mean: Vec<f64>,
    /// Per objective: its value on `mean`, once evaluated.
    values: Vec<Option<f64>>,
    /// The batch with the extra row, and its values.
    rows: Vec<f64>,
    out: Vec<f64>,
}

impl MeanRows<'_> {
    /// Hold `mean` for every objective's next batch.
    fn hold(&self, mean: &[f64], k_obj: usize) {
        let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        p.mean.clear();
        p.mean.extend_from_slice(mean);
        p.values.clear();
        p.values.resize(k_obj, None);
    }

    /// The values on the held mean (an objective whose value was not taken
    /// from a batch since `hold` is evaluated on it now, in a call of its
    /// own as without this), and release it.
    fn take(&self, workspace: &mut Vec<f64>) -> Vec<f64> {
        let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let mean = std::mem::take(&mut p.mean);
        let vals = p
            .values
            .iter()
            .enumerate()
            .map(|(k, v)| {
                v.unwrap_or_else(|| {
                    let mut one = [0.0];
                    self.inner.evaluate(k, &mean, &mut one, workspace);
                    one[0]
                })
            })
            .collect();
        p.values.clear();
        p.mean = mean;
        p.mean.clear();
        vals
    }
}

impl CostModel for MeanRows<'_> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn objective_names(&self) -> Vec<String> {
        self.inner.objective_names()
    }
    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>) {
        let dim = self.inner.dim();
        let s = out.len();
        let mut guard = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let p = &mut *guard;
        let per = dim.max(self.inner.values_per_sample());
        let fits = (s + 1)
            .checked_mul(per)
            .is_some_and(|v| v <= crate::limits::MAX_BATCH_VALUES);
        if p.mean.is_empty()
            || p.values.get(k) != Some(&None)
            || !fits
            || !self.inner.prefers_fewer_calls(k)
        {
            drop(guard);
            self.inner.evaluate(k, samples, out, workspace);
            return;
        }
        p.rows.clear();
        p.rows.extend_from_slice(&samples[..s * dim]);
        p.rows.extend_from_slice(&p.mean);
        p.out.clear();
        p.out.resize(s + 1, 0.0);
        self.inner.evaluate(k, &p.rows, &mut p.out, workspace);
        out.copy_from_slice(&p.out[..s]);
        p.values[k] = Some(p.out[s]);
    }
    fn blocks(&self) -> (usize, usize) {
        self.inner.blocks()
    }
    fn values_per_sample(&self) -> usize {
        self.inner.values_per_sample()
    }
    fn prefers_fewer_calls(&self, k: usize) -> bool {
        self.inner.prefers_fewer_calls(k)
    }
}

/// An iteration whose record waits for its values on the mean ([`MeanRows`]).
struct Held {
    it: usize,
    steps: Vec<ObjectiveStep>,
    mean: Vec<f64>,
    var: Vec<f64>,
}

/// Run `step` for every objective, for up to `cfg.max_iterations`
/// iterations, recording each iteration and stopping early when the
/// convergence window closes. Returns the number of iterations, why the
/// loop stopped and the trace.
///
/// When an objective [prefers fewer calls](CostModel::prefers_fewer_calls),
/// the values on the mean of iteration `it` (the trace's) come as extra rows
/// of iteration `it + 1`'s batches ([`MeanRows`]), and iteration `it` is recorded (and
/// observed) after iteration `it + 1`'s updates; the last iteration, and
/// one that converges, are recorded at once. The numbers are the same.
pub(super) fn run(
    model: &dyn CostModel,
    cfg: &OptimConfig,
    names: &[String],
    observer: &mut dyn Observer,
    step: &mut dyn Step,
) -> Result<(usize, Stopped, Vec<TraceRow>)> {
    let k_obj = names.len();
    let rows = MeanRows {
        inner: model,
        pending: Default::default(),
    };
    let defer = cfg.trace_mean && (0..k_obj).any(|k| model.prefers_fewer_calls(k));
    let mut pass = Pass {
        model: if defer { &rows } else { model },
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
    let mut held: Option<Held> = None;
    for it in 0..cfg.max_iterations {
        pass.it = it;
        pass.steps.clear();
        for (k, name) in names.iter().enumerate() {
            step.objective(k, name, &mut pass)?;
        }
        iterations = it + 1;
        if let Some(h) = held.take() {
            let vals = rows.take(&mut pass.eval_ws);
            record_values(
                cfg,
                h.it,
                &h.steps,
                &h.mean,
                &h.var,
                &vals,
                &mut mean_vals,
                &mut trace,
                observer,
            )?;
        }
        let converged = pass.window.converged(cfg.epsilon);
        let (mean, var) = step.mean_var();
        if defer && !converged && it + 1 < cfg.max_iterations {
            rows.hold(mean, k_obj);
            held = Some(Held {
                it,
                steps: std::mem::replace(&mut pass.steps, Vec::with_capacity(k_obj)),
                mean: mean.to_vec(),
                var: var.to_vec(),
            });
        } else {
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
        }
        if converged {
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
    let mut vals = Vec::with_capacity(steps.len());
    if cfg.trace_mean {
        let mut one = [0.0];
        for (k, s) in steps.iter().enumerate() {
            model.evaluate(k, mean, &mut one, eval_ws);
            check_values(&s.name, "the value on the mean trajectory", it, &one)?;
            vals.push(one[0]);
        }
    }
    record_values(cfg, it, steps, mean, var, &vals, mean_vals, trace, observer)
}

/// Check and record iteration `it` with its values `vals` on the mean
/// (empty when the trace has none).
#[allow(clippy::too_many_arguments)]
fn record_values(
    cfg: &OptimConfig,
    it: usize,
    steps: &[ObjectiveStep],
    mean: &[f64],
    var: &[f64],
    vals: &[f64],
    mean_vals: &mut Vec<f64>,
    trace: &mut Vec<TraceRow>,
    observer: &mut dyn Observer,
) -> Result<()> {
    mean_vals.clear();
    if cfg.trace_mean {
        for (s, v) in steps.iter().zip(vals) {
            check_values(&s.name, "the value on the mean trajectory", it, &[*v])?;
            mean_vals.push(*v);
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
