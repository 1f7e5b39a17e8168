//! `optimize`: PRO, RWR and RWPO on built-in objectives and Python callables.
//!
//! A Python objective is a [`CostModel`] entry like the built-in ones: the
//! optimizer hands it a batch of weight vectors, the batch becomes one
//! `(S, steps, D)` array of trajectories (one matrix product per DoF for all
//! samples, then copied into the array, which is reused from call to call
//! when the callable kept no reference to it), and the callable is called
//! once for the whole batch with the GIL re-acquired for the copy and the
//! call only. The optimizer adds the trace's mean to the callable's next
//! batch as an extra row rather than calling it on the mean alone
//! ([`CostModel::prefers_fewer_calls`]). Its first failure (an
//! exception, a wrong shape, a non-finite cost) is kept, every later
//! evaluation returns NaN without calling Python, the optimizer stops on the
//! NaN, and the kept failure is raised instead of the optimizer's message.

use crate::convert::{arr2, err, err_named, guard, value_error};
use crate::promp::PyProMp;
use numpy::{
    AllowTypeChange, PyArray1, PyArray3, PyArrayDescrMethods, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use proguide::objective::{objectives_from_specs, CostModel, ObjectiveSpec, TrajectoryCost};
use proguide::optimizer::{optimize as run, Algo, NoObserver, OptimConfig, Stopped};
use proguide::{Covariance, Gaussian};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PySystemExit, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::Mutex;

pyo3::create_exception!(
    proguide,
    ObjectiveError,
    PyRuntimeError,
    "A Python objective raised an exception (the original is the `__cause__`)."
);

/// What objective `k` is.
enum Slot {
    /// Index into the built-in [`TrajectoryCost`].
    Builtin(usize),
    /// A Python callable `(S, steps, D) -> (S,)`.
    Python(Py<PyAny>),
}

/// Built-in objectives and Python callables behind one [`CostModel`].
struct MixedCost {
    n: usize,
    steps: usize,
    dofs: usize,
    /// `steps x n` design matrix, row-major.
    design: Vec<f64>,
    builtin: Option<TrajectoryCost>,
    slots: Vec<Slot>,
    names: Vec<String>,
    /// The first failure of a Python objective.
    failure: Mutex<Option<PyErr>>,
    /// Batch buffers (the planes' layout `(dofs, s, steps)`, handed to
    /// Python as transposed views) that nobody else holds any more: reused
    /// (refilled) instead of allocating a new one per call.
    spare: Mutex<Vec<Py<PyArray3<f64>>>>,
}

impl MixedCost {
    fn failed(&self) -> bool {
        self.failure.lock().map(|f| f.is_some()).unwrap_or(true)
    }

    fn fail(&self, e: PyErr) {
        if let Ok(mut f) = self.failure.lock() {
            if f.is_none() {
                *f = Some(e);
            }
        }
    }

    /// A spare batch buffer of `shape` (the planes' layout `(dofs, s,
    /// steps)`) that only the pool refers to (no view of it is alive) and
    /// that is still a writeable, C-contiguous float64 array.
    fn spare_array<'py>(
        &self,
        py: Python<'py>,
        shape: [usize; 3],
    ) -> Option<Bound<'py, PyArray3<f64>>> {
        let mut spare = self.spare.lock().ok()?;
        let i = spare.iter().position(|a| {
            let b = a.bind(py);
            // SAFETY: `b` is a live object (the pool owns a reference) and
            // the GIL is held; reading its reference count and its flags
            // are plain loads.
            let refs = unsafe { pyo3::ffi::Py_REFCNT(b.as_ptr()) };
            let flags = unsafe { (*numpy::npyffi::_PyArray_GET_ITEM_DATA(b.as_array_ptr())).flags };
            refs == 1
                && flags & numpy::npyffi::NPY_ARRAY_WRITEABLE != 0
                && b.is_c_contiguous()
                && b.shape() == shape
                && b.dtype().is_equiv_to(&numpy::dtype::<f64>(py))
        })?;
        Some(spare.swap_remove(i).into_bound(py))
    }

    fn eval_python(&self, k: usize, f: &Py<PyAny>, samples: &[f64], out: &mut [f64]) {
        out.fill(f64::NAN);
        if self.failed() {
            return;
        }
        let s = out.len();
        let name = &self.names[k];
        let r = Python::attach(|py| -> PyResult<()> {
            // The batch's buffer holds the planes ([`crate::batch::planes`],
            // `(dofs, s, steps)`), computed in place without the GIL; the
            // callable gets them as `(s, steps, dofs)` through a transposed
            // view, so no copy is made. A buffer from an earlier call is
            // reused when nothing else refers to it (the callable kept no
            // view), else a new one is made.
            let shape = [self.dofs, s, self.steps];
            let base = match self.spare_array(py, shape) {
                Some(a) => a,
                // SAFETY: every entry is written below before anyone reads it.
                None => unsafe { PyArray3::<f64>::new(py, shape, false) },
            };
            {
                // SAFETY: the array is C-contiguous and writeable (new, or
                // checked by `spare_array`), and only this function refers
                // to it (new, or a reference count of 1): no Python code can
                // reach it while the products write it, GIL or not.
                let buf = unsafe { base.as_slice_mut() }.map_err(|e| {
                    PyRuntimeError::new_err(format!("internal error: batch array: {e}"))
                })?;
                let (design, steps, n, dofs) = (&self.design, self.steps, self.n, self.dofs);
                // With the GIL held: the products take a few microseconds
                // (200 000 multiply-adds for 100 samples of 100 steps and 2
                // DoFs), less than releasing and taking it back costs here.
                crate::batch::planes(design, steps, n, dofs, samples, s, buf);
            }
            let batch = base.permute(Some([1, 2, 0]))?;
            let ret = f
                .bind(py)
                .call1((&batch,))
                .map_err(|e| raised(py, name, e))?;
            drop(batch);
            if let Ok(mut spare) = self.spare.lock() {
                if spare.len() < 8 {
                    spare.push(base.unbind());
                }
            }
            // The usual answer, a float64 vector, is read as it is; anything
            // else goes through NumPy's conversion.
            if let Ok(a) = ret.cast::<PyArray1<f64>>() {
                if let Ok(v) = a.try_readonly() {
                    return self.copy_costs(name, s, v.as_array().iter(), &[a.len()], out);
                }
            }
            let costs: PyArrayLikeDyn<'_, f64, AllowTypeChange> = ret.extract().map_err(|e| {
                PyValueError::new_err(format!(
                    "objective {name:?}: the callable returned {} which is not an array of numbers \
                     ({e}); expected shape ({s},): one cost per trajectory of the batch (S, steps, D)",
                    type_name(&ret)
                ))
            })?;
            let shape = costs.shape().to_vec();
            self.copy_costs(name, s, costs.as_array().iter(), &shape, out)
        });
        if let Err(e) = r {
            out.fill(f64::NAN);
            self.fail(e);
        }
    }

    /// Check the shape `(s,)` and the finiteness of a callable's costs and
    /// copy them into `out`.
    fn copy_costs<'a>(
        &self,
        name: &str,
        s: usize,
        values: impl Iterator<Item = &'a f64>,
        shape: &[usize],
        out: &mut [f64],
    ) -> PyResult<()> {
        if shape != [s] {
            return Err(PyValueError::new_err(format!(
                "objective {name:?}: the callable returned an array of shape {}; expected ({s},): \
                 one cost per trajectory of the batch of shape ({s}, {}, {})",
                shape_str(shape),
                self.steps,
                self.dofs
            )));
        }
        for (i, (o, v)) in out.iter_mut().zip(values).enumerate() {
            if !v.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "objective {name:?}: the callable returned {v} for trajectory {i} of the \
                     batch; costs must be finite numbers"
                )));
            }
            *o = *v;
        }
        Ok(())
    }
}

/// The error for a callable that raised: interrupts pass through unchanged,
/// anything else becomes an [`ObjectiveError`] naming the objective, with
/// the original as its cause.
fn raised(py: Python<'_>, name: &str, e: PyErr) -> PyErr {
    if e.is_instance_of::<PyKeyboardInterrupt>(py) || e.is_instance_of::<PySystemExit>(py) {
        return e;
    }
    let kind = e
        .get_type(py)
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "exception".into());
    let what = e.value(py).str().map(|s| s.to_string()).unwrap_or_default();
    let new = ObjectiveError::new_err(format!(
        "objective {name:?}: the callable raised {kind}: {what}"
    ));
    new.set_cause(py, Some(e));
    new
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [] => "()".into(),
        [a] => format!("({a},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

impl CostModel for MixedCost {
    fn dim(&self) -> usize {
        self.dofs * self.n
    }

    fn objective_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn evaluate(&self, k: usize, samples: &[f64], out: &mut [f64], workspace: &mut Vec<f64>) {
        match &self.slots[k] {
            Slot::Builtin(j) => match &self.builtin {
                Some(b) => b.evaluate(*j, samples, out, workspace),
                None => out.fill(f64::NAN),
            },
            Slot::Python(f) => self.eval_python(k, f, samples, out),
        }
    }

    fn blocks(&self) -> (usize, usize) {
        (self.dofs, self.n)
    }

    /// A Python callable: each call costs several microseconds beyond its
    /// rows, so the optimizer adds the trace's mean to its next batch.
    fn prefers_fewer_calls(&self, k: usize) -> bool {
        matches!(self.slots.get(k), Some(Slot::Python(_)))
    }

    fn values_per_sample(&self) -> usize {
        let b = self.builtin.as_ref().map_or(0, |b| b.values_per_sample());
        b.max(self.dofs * self.steps)
    }
}

/// An objective-list error with the built-in objectives' index (`objective[j]`
/// counts only the built-in ones) replaced by the index in the full list.
fn reindex(e: proguide::Error, overall: &[usize]) -> PyErr {
    match e {
        proguide::Error::Invalid { field, message } => {
            let mut f = field.clone();
            if let Some(rest) = field.strip_prefix("objective[") {
                if let Some((j, tail)) = rest.split_once(']') {
                    if let Some(k) = j.parse::<usize>().ok().and_then(|j| overall.get(j)) {
                        f = format!("objectives[{k}]{tail}");
                    }
                }
            }
            PyValueError::new_err(format!("{f}: {message}"))
        }
        other => err(other),
    }
}

/// Run an optimizer from a ProMP on objectives: each entry is a JSON object
/// spec (a task file's `[[objective]]` table) or a `(name, callable)` pair.
#[pyfunction]
#[pyo3(signature = (
    promp, objectives, algo, beta, samples, iterations, seed, *,
    relevance_samples=None, sigma_rel2=None, z_rel=None, epsilon=None, window=None,
    var_floor=None, full_covariance=false, init_var=None
))]
#[allow(clippy::too_many_arguments)]
pub fn optimize<'py>(
    py: Python<'py>,
    promp: &PyProMp,
    objectives: Vec<Bound<'py, PyAny>>,
    algo: &str,
    beta: f64,
    samples: usize,
    iterations: usize,
    seed: u64,
    relevance_samples: Option<usize>,
    sigma_rel2: Option<f64>,
    z_rel: Option<f64>,
    epsilon: Option<f64>,
    window: Option<usize>,
    var_floor: Option<f64>,
    full_covariance: bool,
    init_var: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let p = &promp.p;
        let algo = match algo {
            "pro" => Algo::Pro,
            "rwr" => Algo::Rwr,
            "rwpo" => Algo::Rwpo,
            other => {
                return Err(value_error(
                    "algo",
                    format!("unknown optimizer {other:?}; use \"pro\", \"rwr\" or \"rwpo\""),
                ))
            }
        };
        if objectives.is_empty() {
            return Err(value_error("objectives", "no objectives given"));
        }
        // Split into built-in specs and Python callables, keeping the order.
        let mut specs: Vec<ObjectiveSpec> = Vec::new();
        let mut spec_index: Vec<usize> = Vec::new();
        let mut py_objs: Vec<(usize, String, Py<PyAny>)> = Vec::new();
        for (k, o) in objectives.iter().enumerate() {
            if let Ok(text) = o.extract::<String>() {
                let spec: ObjectiveSpec = serde_json::from_str(&text)
                    .map_err(|e| value_error(&format!("objectives[{k}]"), e))?;
                specs.push(spec);
                spec_index.push(k);
            } else {
                let t = o.cast::<PyTuple>().map_err(|_| {
                    value_error(
                        &format!("objectives[{k}]"),
                        "internal: expected a JSON spec or a (name, callable) pair",
                    )
                })?;
                let name: String = t.get_item(0)?.extract()?;
                let f = t.get_item(1)?;
                if !f.is_callable() {
                    return Err(value_error(
                        &format!("objectives[{k}]"),
                        "is neither an objective spec nor a callable",
                    ));
                }
                py_objs.push((k, name, f.unbind()));
            }
        }
        let built = if specs.is_empty() {
            Vec::new()
        } else {
            objectives_from_specs(&specs).map_err(|e| reindex(e, &spec_index))?
        };
        for (j, o) in built.iter().enumerate() {
            let field = format!("objectives[{}] ({})", spec_index[j], o.name);
            o.kind
                .validate(p.dofs(), &field)
                .map_err(|e| err_named(e, &[]))?;
            for (i, t) in o.add.iter().enumerate() {
                t.kind
                    .validate(p.dofs(), &format!("{field}.add[{i}]"))
                    .map_err(|e| err_named(e, &[]))?;
            }
        }
        let total = objectives.len();
        let mut names = vec![String::new(); total];
        let mut slots: Vec<Option<Slot>> = (0..total).map(|_| None).collect();
        for (j, o) in built.iter().enumerate() {
            names[spec_index[j]] = o.name.clone();
            slots[spec_index[j]] = Some(Slot::Builtin(j));
        }
        for (k, name, f) in py_objs {
            names[k] = name;
            slots[k] = Some(Slot::Python(f));
        }
        for (k, n) in names.iter().enumerate() {
            if names[..k].contains(n) {
                return Err(value_error(
                    &format!("objectives[{k}]"),
                    format!("the objective name {n:?} is used twice (give a name=...)"),
                ));
            }
        }
        let builtin = if built.is_empty() {
            None
        } else {
            Some(
                TrajectoryCost::new(p.basis(), p.steps(), p.dofs(), built)
                    .map_err(|e| reindex(e, &spec_index))?,
            )
        };
        let cost = MixedCost {
            n: p.basis().n(),
            steps: p.steps(),
            dofs: p.dofs(),
            design: p.design(),
            builtin,
            slots: slots
                .into_iter()
                .map(|s| s.expect("every slot is set"))
                .collect(),
            names,
            failure: Mutex::new(None),
            spare: Mutex::new(Vec::new()),
        };
        let mut cfg = OptimConfig {
            beta,
            samples,
            max_iterations: iterations,
            full_covariance,
            ..OptimConfig::default()
        };
        if let Some(v) = relevance_samples {
            cfg.relevance.samples = v;
        }
        if let Some(v) = sigma_rel2 {
            cfg.relevance.sigma2 = v;
        }
        if let Some(v) = z_rel {
            cfg.relevance.z_rel = v;
        }
        if let Some(v) = epsilon {
            cfg.epsilon = v;
        }
        if let Some(v) = window {
            cfg.window = v;
        }
        if let Some(v) = var_floor {
            cfg.var_floor = v;
        }
        if full_covariance && algo == Algo::Rwpo {
            return Err(value_error(
                "full_covariance",
                "RWPO learns a diagonal covariance only; use algo=\"pro\" or algo=\"rwr\" for a full covariance",
            ));
        }
        let names_map = [("max_iterations", "iterations")];
        cfg.validate().map_err(|e| err_named(e, &names_map))?;
        proguide::optimizer::check_batch(&cost, &cfg).map_err(|e| err_named(e, &names_map))?;
        let init = match init_var {
            Some(v) => {
                if !(v.is_finite() && v > 0.0) {
                    return Err(value_error(
                        "init_var",
                        format!("must be a positive number, got {v}"),
                    ));
                }
                Gaussian::new(
                    p.weights().mean.clone(),
                    Covariance::Diag(vec![v; p.num_weights()]),
                )
                .map_err(err)?
            }
            None => p.weights().clone(),
        };
        let result = py.detach(|| {
            let mut rng = proguide::rng::stream(seed, "cli-optimize", 0);
            run(&cost, &init, algo, &cfg, &mut rng, &mut NoObserver)
        });
        if let Some(e) = cost.failure.lock().ok().and_then(|mut f| f.take()) {
            return Err(e);
        }
        let r = result.map_err(|e| match e {
            proguide::Error::Invalid { field, message } if field == "cov" => {
                value_error("promp", message.replace("(--init-var)", "(init_var=...)"))
            }
            other => err(other),
        })?;
        let k = cost.names.len();
        let rows = r.trace.len();
        let mut trace = Vec::with_capacity(rows * k);
        let mut trace_mean = Vec::with_capacity(rows * k);
        let mut skipped: Vec<Vec<String>> = Vec::with_capacity(rows);
        for row in &r.trace {
            trace.extend(row.objectives.iter().map(|(_, v)| *v));
            if row.mean_trajectory_objectives.len() == k {
                trace_mean.extend(row.mean_trajectory_objectives.iter().map(|(_, v)| *v));
            } else {
                trace_mean.extend(std::iter::repeat_n(f64::NAN, k));
            }
            skipped.push(row.skipped.clone());
        }
        let out_p = p.with_weights(r.distribution.clone()).map_err(err)?;
        let d = PyDict::new(py);
        d.set_item(
            "promp",
            PyProMp {
                p: out_p,
                orientation_ref: promp.orientation_ref,
            },
        )?;
        d.set_item("iterations", r.iterations)?;
        d.set_item(
            "stopped",
            match r.stopped {
                Stopped::Converged => "converged",
                Stopped::MaxIterations => "max_iterations",
            },
        )?;
        d.set_item("names", cost.names.clone())?;
        d.set_item("trace", arr2(py, trace, rows, k)?)?;
        d.set_item("trace_mean", arr2(py, trace_mean, rows, k)?)?;
        d.set_item("skipped", skipped)?;
        d.set_item(
            "relevance_seconds",
            r.rwpo_relevance.as_ref().map(|(_, s)| *s),
        )?;
        Ok(d)
    })
}
