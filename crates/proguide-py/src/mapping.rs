//! `train` and `Mapping`: the GP mapping from environments to ProMPs, trained
//! by the library's self-improvement experiments (the same runs as `proguide
//! train`), read and written as `proguide.mapping.v1` model files.
//!
//! Kept thin on purpose: every option is a field of a library settings struct
//! (deserialized onto its defaults), and the only code here that knows the
//! mapping's internals is [`model_of`] and [`PyMapping::query`].

use crate::convert::{err, guard, json_to_py, value_error};
use crate::promp::PyProMp;
use proguide::experiments::UserData;
use proguide::io::EnvDemoSet;
use proguide::mapping::{Mapping, MappingModel, PrompShape, TaskInfo};
use proguide::selfimprove::{LoopConfig, NoLoopObserver};
use pyo3::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// Take the keys of `opts` that are fields of `T` (as serialized from
/// `default`), lay them over the defaults and deserialize; errors name the
/// option. `skip` lists fields that are not options.
fn overlay<T: Serialize + DeserializeOwned>(
    default: &T,
    opts: &mut Map<String, Value>,
    skip: &[&str],
    known: &mut Vec<String>,
) -> PyResult<T> {
    let mut base = serde_json::to_value(default).map_err(|e| value_error("options", e))?;
    let obj = base
        .as_object_mut()
        .ok_or_else(|| value_error("options", "internal: settings are not an object"))?;
    let fields: Vec<String> = obj
        .keys()
        .filter(|k| !skip.contains(&k.as_str()))
        .cloned()
        .collect();
    for f in &fields {
        if let Some(v) = opts.remove(f) {
            obj.insert(f.clone(), v);
        }
    }
    known.extend(fields);
    serde_json::from_value(base).map_err(|e| value_error("options", e))
}

/// An error for options nobody took.
fn leftover(opts: &Map<String, Value>, known: &[String], task: &str) -> PyResult<()> {
    if opts.is_empty() {
        return Ok(());
    }
    let mut bad: Vec<&str> = opts.keys().map(|s| s.as_str()).collect();
    bad.sort();
    let mut k: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
    k.sort();
    k.dedup();
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "train(task={task:?}) got unexpected option{} {}; options: {}",
        if bad.len() == 1 { "" } else { "s" },
        bad.join(", "),
        k.join(", ")
    )))
}

/// Parse the options JSON object.
fn options(json: &str) -> PyResult<Map<String, Value>> {
    match serde_json::from_str::<Value>(json).map_err(|e| value_error("options", e))? {
        Value::Object(m) => Ok(m),
        _ => Err(value_error("options", "expected keyword options")),
    }
}

/// The dataset from a file or from the bytes of a JSON dataset built in Python.
fn dataset(path: Option<PathBuf>, json: Option<String>) -> PyResult<Option<(EnvDemoSet, String)>> {
    match (path, json) {
        (Some(p), None) => {
            let set = proguide::io::read_env_dataset(&p).map_err(err)?;
            Ok(Some((set, p.display().to_string())))
        }
        (None, Some(text)) => {
            let src = "<demos>";
            let set = proguide::io::env_dataset_from_bytes(text.as_bytes(), Path::new(src))
                .map_err(err)?;
            Ok(Some((set, src.to_string())))
        }
        (None, None) => Ok(None),
        _ => Err(value_error(
            "demos",
            "give a path or demonstrations, not both",
        )),
    }
}

/// `init_var` from the options (a variance floor for single-demonstration
/// environments; the command line's `--init-var`).
fn init_var(opts: &mut Map<String, Value>, known: &mut Vec<String>) -> PyResult<Option<f64>> {
    known.push("init_var".into());
    match opts.remove("init_var") {
        None | Some(Value::Null) => Ok(None),
        Some(v) => {
            let x = v
                .as_f64()
                .ok_or_else(|| value_error("init_var", format!("expected a number, got {v}")))?;
            if !(x.is_finite() && x > 0.0) {
                return Err(value_error(
                    "init_var",
                    format!("must be a positive number, got {x}"),
                ));
            }
            Ok(Some(x))
        }
    }
}

/// A library error from a run on a dataset, prefixed with the data's source.
fn data_err(e: proguide::Error, source: Option<&str>) -> PyErr {
    match (e, source) {
        (proguide::Error::Invalid { field, message }, Some(s)) => {
            value_error(&format!("{s}: {field}"), message)
        }
        (e, _) => err(e),
    }
}

/// The model file of a trained mapping with its task recorded (what `proguide
/// train` writes as model.json).
fn model_of(shape: PrompShape, mapping: &Mapping, info: TaskInfo) -> PyResult<MappingModel> {
    let mut model = MappingModel::new(shape, mapping.clone()).map_err(err)?;
    model.task = Some(info);
    Ok(model)
}

fn summary_value<T: Serialize>(s: &T) -> PyResult<Value> {
    serde_json::to_value(s).map_err(|e| value_error("summary", e))
}

/// Train the particle mapping (`proguide train --task particle`).
#[pyfunction]
#[pyo3(signature = (iterations, seed, demos_path, demos_json, options_json))]
pub fn train_particle(
    py: Python<'_>,
    iterations: usize,
    seed: u64,
    demos_path: Option<PathBuf>,
    demos_json: Option<String>,
    options_json: &str,
) -> PyResult<PyMapping> {
    use proguide::experiments::particle as exp;
    use proguide::tasks::particle::ParticleTask;
    guard(|| {
        let mut opts = options(options_json)?;
        let mut known = Vec::new();
        let task: ParticleTask = overlay(&ParticleTask::default(), &mut opts, &[], &mut known)?;
        let base = exp::loop_config(seed, iterations);
        let mut lc: LoopConfig = overlay(&base, &mut opts, &["iterations", "seed"], &mut known)?;
        lc.iterations = iterations;
        lc.seed = seed;
        let iv = init_var(&mut opts, &mut known)?;
        leftover(&opts, &known, "particle")?;
        task.validate().map_err(err)?;
        let data = dataset(demos_path, demos_json)?;
        if data.is_none() && task.phase == proguide::PhaseRule::Time {
            return Err(value_error(
                "phase",
                "\"time\": the simulated demonstrations have no time stamps; give demos with \"times\"",
            ));
        }
        let out = py.detach(|| match &data {
            None => exp::run_config(task, &lc, &mut NoLoopObserver),
            Some((set, source)) => exp::run_with_dataset(
                task,
                UserData {
                    set: &set.envs,
                    source,
                    merged_entries: set.merged,
                    init_var: iv,
                },
                &lc,
                &mut NoLoopObserver,
            ),
        });
        let out = out.map_err(|e| data_err(e, data.as_ref().map(|d| d.1.as_str())))?;
        let mut shape = proguide::task::Task::shape(&out.task);
        if shape.dof_names.is_empty() {
            shape.dof_names = vec!["x".into(), "y".into()];
        }
        let info = TaskInfo {
            name: "particle".into(),
            layout: Some(out.task.start.name().into()),
            env_names: out.task.start.env_names(),
            env_ranges: out.task.start.env_ranges(),
        };
        PyMapping::trained(
            model_of(shape.clone(), &out.result.mapping, info.clone())?,
            model_of(shape, &out.result.baseline, info)?,
            summary_value(&out.summary)?,
        )
    })
}

/// Train the arm mapping (`proguide train --task arm`).
#[pyfunction]
#[pyo3(signature = (iterations, seed, demos_path, demos_json, options_json))]
pub fn train_arm(
    py: Python<'_>,
    iterations: Option<usize>,
    seed: u64,
    demos_path: Option<PathBuf>,
    demos_json: Option<String>,
    options_json: &str,
) -> PyResult<PyMapping> {
    use proguide::experiments::arm::{self as exp, ArmConfig};
    use proguide::tasks::arm::{ArmSettings, ENV_NAMES, TABLE};
    guard(|| {
        let mut opts = options(options_json)?;
        let mut known = Vec::new();
        let settings: ArmSettings = overlay(&ArmSettings::default(), &mut opts, &[], &mut known)?;
        let base = ArmConfig::new(seed, false);
        let mut cfg: ArmConfig = overlay(
            &base,
            &mut opts,
            &["seed", "inferences", "settings"],
            &mut known,
        )?;
        cfg.seed = seed;
        cfg.inferences = iterations;
        cfg.settings = settings;
        let iv = init_var(&mut opts, &mut known)?;
        leftover(&opts, &known, "arm")?;
        cfg.settings.validate().map_err(err)?;
        let data = dataset(demos_path, demos_json)?;
        let out = py.detach(|| match &data {
            None => exp::run(&cfg, &mut NoLoopObserver),
            Some((set, source)) => exp::run_with_dataset(
                UserData {
                    set: &set.envs,
                    source,
                    merged_entries: set.merged,
                    init_var: iv,
                },
                &cfg,
                &mut NoLoopObserver,
            ),
        });
        let out = out.map_err(|e| data_err(e, data.as_ref().map(|d| d.1.as_str())))?;
        let shape = proguide::task::Task::shape(&out.task);
        let info = TaskInfo {
            name: "arm".into(),
            layout: None,
            env_names: ENV_NAMES.iter().map(|s| s.to_string()).collect(),
            env_ranges: vec![TABLE[0], TABLE[1], TABLE[0], TABLE[1]],
        };
        PyMapping::trained(
            model_of(shape.clone(), &out.result.mapping, info.clone())?,
            model_of(shape, &out.result.baseline, info)?,
            summary_value(&out.summary)?,
        )
    })
}

/// Train a task declared in a TOML file (`proguide train --task-file`).
#[pyfunction]
#[pyo3(signature = (task_file, iterations, seed, demos_path, demos_json, options_json))]
pub fn train_declared(
    py: Python<'_>,
    task_file: PathBuf,
    iterations: usize,
    seed: u64,
    demos_path: Option<PathBuf>,
    demos_json: Option<String>,
    options_json: &str,
) -> PyResult<PyMapping> {
    use proguide::experiments::declared as exp;
    use proguide::tasks::declared::DeclaredTask;
    guard(|| {
        let mut opts = options(options_json)?;
        let mut known = Vec::new();
        let task = DeclaredTask::read(&task_file).map_err(err)?;
        let base = exp::loop_config(&task, seed, iterations);
        let mut lc: LoopConfig =
            overlay(&base, &mut opts, &["iterations", "seed", "gp"], &mut known)?;
        lc.iterations = iterations;
        lc.seed = seed;
        let iv = init_var(&mut opts, &mut known)?;
        leftover(&opts, &known, &task_file.display().to_string())?;
        let Some((set, source)) = dataset(demos_path, demos_json)? else {
            return Err(value_error(
                "demos",
                "a task file needs demonstrations: give demos=PATH (an environment-tagged JSON dataset) or a list of (env, demos)",
            ));
        };
        let out = py
            .detach(|| {
                exp::run(
                    task,
                    UserData {
                        set: &set.envs,
                        source: &source,
                        merged_entries: set.merged,
                        init_var: iv,
                    },
                    &lc,
                    &mut NoLoopObserver,
                )
            })
            .map_err(|e| data_err(e, Some(&source)))?;
        let shape = proguide::task::Task::shape(&out.task);
        let info = TaskInfo {
            name: out.task.name.clone(),
            layout: None,
            env_names: out.task.env_names.clone(),
            env_ranges: out.task.env_ranges().to_vec(),
        };
        PyMapping::trained(
            model_of(shape.clone(), &out.result.mapping, info.clone())?,
            model_of(shape, &out.result.baseline, info)?,
            summary_value(&out.summary)?,
        )
    })
}

/// A trained mapping environment -> ProMP (a `proguide.mapping.v1` model).
#[pyclass(name = "Mapping", module = "proguide._native", frozen)]
pub struct PyMapping {
    model: MappingModel,
    baseline: Option<MappingModel>,
    summary: Option<Value>,
}

impl PyMapping {
    fn trained(model: MappingModel, baseline: MappingModel, summary: Value) -> PyResult<Self> {
        Ok(PyMapping {
            model,
            baseline: Some(baseline),
            summary: Some(summary),
        })
    }
}

#[pymethods]
impl PyMapping {
    /// Read a model file (`proguide train`'s model.json).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            Ok(PyMapping {
                model: MappingModel::load(&path).map_err(err)?,
                baseline: None,
                summary: None,
            })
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

    /// The ProMP (mean and diagonal variance) the mapping infers for `env`,
    /// as `proguide query` writes it.
    fn query(&self, py: Python<'_>, env: Vec<f64>) -> PyResult<PyProMp> {
        guard(|| {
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
            let p = py
                .detach(|| proguide::guide::infer_promp(&self.model, &env))
                .map_err(err)?;
            Ok(PyProMp::new(p))
        })
    }

    /// The GPR-only mapping (GP on the initial demonstrations, no
    /// self-improvement) of a run, or None for a loaded model.
    #[getter]
    fn baseline(&self) -> Option<PyMapping> {
        self.baseline.as_ref().map(|b| PyMapping {
            model: b.clone(),
            baseline: None,
            summary: None,
        })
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

    /// Stored environments (the GP's data).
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
        self.model.shape.basis.n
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
