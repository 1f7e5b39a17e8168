//! `Mapping`: a trained multimodal GP mapping from environments to ProMPs
//! (a `proguide.mapping.v1` or `.v2` model file), as `train` and the
//! `Trainer` return it or read from a file.

use crate::convert::{err, guard, json_to_py, value_error};
use crate::promp::PyProMp;
use proguide::mapping::MappingModel;
use proguide::selfimprove::Task;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;
use std::path::PathBuf;
use std::sync::OnceLock;

/// A trained mapping environment -> ProMP (a `proguide.mapping.v1` or
/// `.v2` model): one GP per mode.
#[pyclass(name = "Mapping", module = "proguide._native", frozen)]
pub struct PyMapping {
    pub(crate) model: std::sync::Arc<MappingModel>,
    baseline: Option<MappingModel>,
    summary: Option<Value>,
    /// The task that scores the modes, rebuilt once from the model's record.
    scoring: OnceLock<Option<Box<dyn Task>>>,
}

impl PyMapping {
    pub(crate) fn of(
        model: MappingModel,
        baseline: Option<MappingModel>,
        summary: Option<Value>,
    ) -> Self {
        PyMapping {
            model: std::sync::Arc::new(model),
            baseline,
            summary,
            scoring: OnceLock::new(),
        }
    }

    pub(crate) fn trained(
        model: MappingModel,
        baseline: MappingModel,
        summary: Value,
    ) -> PyResult<Self> {
        Ok(Self::of(model, Some(baseline), Some(summary)))
    }

    pub(crate) fn check_env(&self, env: &[f64]) -> PyResult<()> {
        let e = self.model.mapping.env_dim();
        if env.len() != e {
            let what = match &self.model.task {
                Some(t) => format!(" ({}: {})", t.name, t.env_names.join(", ")),
                None => String::new(),
            };
            return Err(value_error(
                "env",
                format!("the mapping{what} expects {e} values, got {}", env.len()),
            ));
        }
        Ok(())
    }

    /// Every mode's inference at `env`, scored, best first.
    fn alternatives_at(
        &self,
        py: Python<'_>,
        env: &[f64],
    ) -> PyResult<Vec<proguide::modes::Alternative>> {
        self.check_env(env)?;
        if self.scoring.get().is_none() {
            let t = self.model.scoring_task().map_err(err)?;
            let _ = self.scoring.set(t);
        }
        let task = self.scoring.get().and_then(|t| t.as_deref());
        py.detach(|| self.model.alternatives_with(task, env))
            .map_err(err)
    }
}

#[pymethods]
impl PyMapping {
    /// Read a model file (`proguide train`'s or `proguide reproduce`'s
    /// model.json, `proguide.mapping.v1` or `.v2`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            Ok(PyMapping::of(
                MappingModel::load(&path).map_err(err)?,
                None,
                None,
            ))
        })
    }

    /// Write the model file (atomically), as `proguide train` does.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        guard(|| self.model.save(&path).map_err(err))
    }

    /// The model JSON text.
    fn to_json(&self) -> String {
        self.model.to_json()
    }

    /// The ProMP (mean and diagonal variance) the mapping infers for `env`:
    /// the best mode's, as `proguide query` writes it.
    fn query(&self, py: Python<'_>, env: Vec<f64>) -> PyResult<PyProMp> {
        guard(|| {
            let best = self.alternatives_at(py, &env)?.swap_remove(0);
            let p = self.model.shape.promp(best.mean, best.var).map_err(err)?;
            Ok(PyProMp::new(p))
        })
    }

    /// Every mode's inference at `env`, best first: dicts with the mode's
    /// `name`, `mode` (its bit set of sides), `solved` and `cost` (the
    /// scores that rank them; NaN cost for a model of one mode) and `promp`.
    fn alternatives<'py>(
        &self,
        py: Python<'py>,
        env: Vec<f64>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        guard(|| {
            let alts = self.alternatives_at(py, &env)?;
            alts.into_iter()
                .map(|a| {
                    let d = PyDict::new(py);
                    d.set_item("name", &a.name)?;
                    d.set_item("mode", a.score.mode.0)?;
                    d.set_item("solved", a.score.solved)?;
                    d.set_item("cost", a.score.cost)?;
                    let p = self.model.shape.promp(a.mean, a.var).map_err(err)?;
                    d.set_item("promp", PyProMp::new(p))?;
                    Ok(d)
                })
                .collect()
        })
    }

    /// The names of the modes with data (`"single"` for one GP; e.g.
    /// `"cylinder:left"`), in mode order.
    #[getter]
    fn modes(&self) -> Vec<String> {
        self.model
            .mapping
            .modes()
            .iter()
            .map(|(m, _)| self.model.mapping.mode_name(*m))
            .collect()
    }

    /// The obstacles the modes refer to (empty for one GP).
    #[getter]
    fn obstacles(&self) -> Vec<String> {
        self.model.mapping.obstacles().to_vec()
    }

    /// The GPR-only mapping (GP on the initial demonstrations, no
    /// self-improvement) of a run, or None for a loaded model.
    #[getter]
    fn baseline(&self) -> Option<PyMapping> {
        self.baseline
            .as_ref()
            .map(|b| PyMapping::of(b.clone(), None, None))
    }

    /// The run's summary (as in summary.json), or None for a loaded model.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.summary.as_ref().map(|s| json_to_py(py, s)).transpose()
    }

    /// Length of the environment vector.
    #[getter]
    fn env_dim(&self) -> usize {
        self.model.mapping.env_dim()
    }

    /// Stored environments (the GPs' data, all modes).
    fn __len__(&self) -> usize {
        self.model.mapping.len()
    }

    /// The recorded task name, if any.
    #[getter]
    fn task(&self) -> Option<String> {
        self.model.task.as_ref().map(|t| t.name.clone())
    }

    /// The recorded names of the environment's entries.
    #[getter]
    fn env_names(&self) -> Option<Vec<String>> {
        self.model.task.as_ref().map(|t| t.env_names.clone())
    }

    /// The recorded ranges of the environment's entries.
    #[getter]
    fn env_ranges(&self) -> Option<Vec<[f64; 2]>> {
        self.model.task.as_ref().map(|t| t.env_ranges.clone())
    }

    /// Basis functions per DoF of the ProMPs it infers.
    #[getter]
    fn n_basis(&self) -> usize {
        self.model.shape.basis.n()
    }

    /// Time steps of the ProMPs it infers.
    #[getter]
    fn steps(&self) -> usize {
        self.model.shape.steps
    }

    /// DoFs of the ProMPs it infers.
    #[getter]
    fn n_dims(&self) -> usize {
        self.model.shape.dofs
    }
}
