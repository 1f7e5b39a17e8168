//! `train`, `Mapping` and the batched loop's `Trainer`: the multimodal GP
//! mapping from environments to ProMPs, trained by the library's
//! trainer (`proguide::trainer`, the same runs as `proguide train`), read
//! and written as `proguide.mapping.v1` (one GP) or `.v2` (modes) model
//! files.
//!
//! Kept thin on purpose: every option is a field of a library settings struct
//! (deserialized onto its defaults); the model of a run is
//! [`proguide::Trainer::trained`], a query
//! [`proguide::mapping::MappingModel::alternatives_with`].
//!
//! The `Trainer` drives the loop step by step ([`LoopState`]) so that the
//! PRO runs of a batch can go to any `concurrent.futures` executor: jobs and
//! outcomes cross as JSON text ([`Job`], [`JobOutcome`]), and [`run_job`]
//! (the module-level function a worker calls) rebuilds the task from a
//! picklable spec (see [`TaskSpec`]).

use crate::convert::{err, guard, value_error};
use crate::model::PyMapping;
use proguide::io::EnvDemoSet;
use proguide::optimizer::OptimConfig;
use proguide::selfimprove::{Job, JobOutcome, LoopConfig, LoopState, NoLoopObserver, Task};
use proguide::tasks::declared::DeclaredTask;
use proguide::tasks::particle::ParticleTask;
use proguide::trainer::declared::DeclaredRun;
use proguide::trainer::particle::ParticleRun;
use proguide::trainer::UserData;
use pyo3::prelude::*;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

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

/// `alpha` from the options: the GP kernel's parameter as a positive number
/// or `"auto"` (chosen by leave-one-out in the loop), the command line's
/// `--alpha` (the arm's settings take it as a field of their own).
fn alpha(
    opts: &mut Map<String, Value>,
    known: &mut Vec<String>,
) -> PyResult<Option<proguide::mapping::AlphaSetting>> {
    known.push("alpha".into());
    match opts.remove("alpha") {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(t)) => proguide::mapping::AlphaSetting::parse(&t)
            .map(Some)
            .map_err(err),
        Some(Value::Number(n)) => {
            proguide::mapping::AlphaSetting::Fixed(n.as_f64().unwrap_or(f64::NAN))
                .validated()
                .map(Some)
                .map_err(err)
        }
        Some(v) => Err(value_error(
            "alpha",
            format!("expected a positive number or \"auto\", got {v}"),
        )),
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

fn summary_value<T: Serialize>(s: &T) -> PyResult<Value> {
    serde_json::to_value(s).map_err(|e| value_error("summary", e))
}

/// The user data of a run (borrowing the parsed dataset).
fn user_data<'a>(set: &'a (EnvDemoSet, String), iv: Option<f64>) -> UserData<'a> {
    UserData {
        set: &set.0.envs,
        source: &set.1,
        merged_entries: set.0.merged,
        init_var: iv,
    }
}

/// The settings of a particle run from the options.
struct ParticleSetup {
    task: ParticleTask,
    lc: LoopConfig,
    iv: Option<f64>,
    data: Option<(EnvDemoSet, String)>,
}

fn particle_setup(
    iterations: usize,
    seed: u64,
    demos_path: Option<PathBuf>,
    demos_json: Option<String>,
    options_json: &str,
) -> PyResult<ParticleSetup> {
    use proguide::trainer::particle as exp;
    let mut opts = options(options_json)?;
    let mut known = Vec::new();
    let task: ParticleTask = overlay(&ParticleTask::default(), &mut opts, &[], &mut known)?;
    let base = exp::loop_config(seed, iterations);
    let mut lc: LoopConfig = overlay(&base, &mut opts, &["iterations", "seed"], &mut known)?;
    lc.iterations = iterations;
    lc.seed = seed;
    if let Some(a) = alpha(&mut opts, &mut known)? {
        (lc.gp.alpha, lc.auto_alpha) = a.split(lc.gp.alpha);
    }
    let iv = init_var(&mut opts, &mut known)?;
    leftover(&opts, &known, "particle")?;
    task.validate().map_err(err)?;
    lc.validate().map_err(err)?;
    let data = dataset(demos_path, demos_json)?;
    if data.is_none() && task.fit.phase == proguide::PhaseRule::Time {
        return Err(value_error(
            "phase",
            "\"time\": the simulated demonstrations have no time stamps; give demos with \"times\"",
        ));
    }
    Ok(ParticleSetup { task, lc, iv, data })
}

/// The settings of a run on a task file from the options.
struct DeclaredSetup {
    task: DeclaredTask,
    lc: LoopConfig,
    iv: Option<f64>,
    data: (EnvDemoSet, String),
}

fn declared_setup(
    task_file: &Path,
    iterations: usize,
    seed: u64,
    demos_path: Option<PathBuf>,
    demos_json: Option<String>,
    options_json: &str,
) -> PyResult<DeclaredSetup> {
    use proguide::trainer::declared as exp;
    let mut opts = options(options_json)?;
    let mut known = Vec::new();
    let mut task = DeclaredTask::read(task_file).map_err(err)?;
    // As `--alpha`: overrides the task file's `alpha`.
    if let Some(a) = alpha(&mut opts, &mut known)? {
        (task.gp.alpha, task.auto_alpha) = a.split(task.gp.alpha);
    }
    let base = exp::loop_config(&task, seed, iterations);
    let mut lc: LoopConfig = overlay(&base, &mut opts, &["iterations", "seed", "gp"], &mut known)?;
    lc.iterations = iterations;
    lc.seed = seed;
    let iv = init_var(&mut opts, &mut known)?;
    leftover(&opts, &known, &task_file.display().to_string())?;
    lc.validate().map_err(err)?;
    let Some(data) = dataset(demos_path, demos_json)? else {
        return Err(value_error(
            "demos",
            "a task file needs demonstrations: give demos=PATH (an environment-tagged JSON dataset) or a list of (env, demos)",
        ));
    };
    Ok(DeclaredSetup { task, lc, iv, data })
}

/// The models of a run's two mappings and its summary.
fn trained<S: Serialize>(
    task: &dyn Task,
    result: proguide::selfimprove::LoopResult,
    summary: &S,
) -> PyResult<PyMapping> {
    let summary = summary_value(summary)?;
    let t = proguide::Trainer::new(task).trained(result).map_err(err)?;
    PyMapping::trained(t.model, t.baseline, summary)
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
    use proguide::trainer::particle as exp;
    guard(|| {
        let s = particle_setup(iterations, seed, demos_path, demos_json, options_json)?;
        let out = py.detach(|| match &s.data {
            None => exp::run_config(s.task.clone(), &s.lc, &mut NoLoopObserver),
            Some(d) => exp::run_with_dataset(
                s.task.clone(),
                user_data(d, s.iv),
                &s.lc,
                &mut NoLoopObserver,
            ),
        });
        let out = out.map_err(|e| data_err(e, s.data.as_ref().map(|d| d.1.as_str())))?;
        trained(&out.task, out.result, &out.summary)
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
    use proguide::tasks::arm::ArmSettings;
    use proguide::trainer::arm::{self as exp, ArmConfig};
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
        if cfg.batch == 0 || cfg.batch > proguide::selfimprove::MAX_BATCH {
            return Err(value_error(
                "batch",
                format!(
                    "environments per batch must be between 1 and {}, got {}",
                    proguide::selfimprove::MAX_BATCH,
                    cfg.batch
                ),
            ));
        }
        let data = dataset(demos_path, demos_json)?;
        let out = py.detach(|| match &data {
            None => exp::run(&cfg, &mut NoLoopObserver),
            Some(d) => exp::run_with_dataset(user_data(d, iv), &cfg, &mut NoLoopObserver),
        });
        let out = out.map_err(|e| data_err(e, data.as_ref().map(|d| d.1.as_str())))?;
        trained(&out.task, out.result, &out.summary)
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
    use proguide::trainer::declared as exp;
    guard(|| {
        let s = declared_setup(
            &task_file,
            iterations,
            seed,
            demos_path,
            demos_json,
            options_json,
        )?;
        let source = s.data.1.clone();
        let out = py
            .detach(|| exp::run(s.task, user_data(&s.data, s.iv), &s.lc, &mut NoLoopObserver))
            .map_err(|e| data_err(e, Some(&source)))?;
        trained(&out.task, out.result, &out.summary)
    })
}

/// What a worker needs to rebuild a loop's task ([`run_job`]), as JSON:
/// `{"task": "particle", "settings": {...}}` (the particle task's
/// settings) or `{"task": "file", "name": "NAME.toml", "text": "..."}` (a
/// task file's text).
#[derive(Serialize, Deserialize)]
#[serde(tag = "task", rename_all = "snake_case", deny_unknown_fields)]
enum TaskSpec {
    Particle { settings: ParticleTask },
    File { name: String, text: String },
}

impl TaskSpec {
    fn build(&self) -> proguide::Result<Arc<dyn Task>> {
        Ok(match self {
            TaskSpec::Particle { settings } => {
                settings.validate()?;
                Arc::new(settings.clone())
            }
            TaskSpec::File { name, text } => Arc::new(DeclaredTask::parse(text, Path::new(name))?),
        })
    }
}

/// The task of the last spec a process saw (workers run many jobs of one
/// loop): rebuilt only when the spec changes.
fn task_of(spec: &str) -> PyResult<Arc<dyn Task>> {
    /// The spec and the task built from it.
    type Cached = Option<(String, Arc<dyn Task>)>;
    static LAST: OnceLock<Mutex<Cached>> = OnceLock::new();
    let cell = LAST.get_or_init(|| Mutex::new(None));
    if let Ok(last) = cell.lock() {
        if let Some((s, t)) = last.as_ref() {
            if s == spec {
                return Ok(t.clone());
            }
        }
    }
    let parsed: TaskSpec = serde_json::from_str(spec).map_err(|e| value_error("task_spec", e))?;
    let task = parsed.build().map_err(err)?;
    if let Ok(mut last) = cell.lock() {
        *last = Some((spec.to_string(), task.clone()));
    }
    Ok(task)
}

/// The PRO settings of a job: given (JSON of the library's settings, what
/// `Trainer.optim` hands out), or the task's own as the loop uses them.
fn optim_of(task: &dyn Task, optim_json: Option<&str>) -> PyResult<OptimConfig> {
    let cfg = match optim_json {
        Some(text) => serde_json::from_str(text).map_err(|e| value_error("optim", e))?,
        None => {
            let mut c = task.optim_config();
            c.trace_mean = false;
            c
        }
    };
    cfg.validate().map_err(err)?;
    Ok(cfg)
}

/// One job's PRO runs (the library's `selfimprove::run_job`): what a worker
/// process calls. `task_spec` is `Trainer.task_spec`, `job_json` one of
/// `Trainer.take_jobs`, `optim_json` `Trainer.optim` (None: the task's
/// own PRO settings). Returns the outcome as JSON for `Trainer.commit`;
/// the result depends only on the arguments.
#[pyfunction]
#[pyo3(signature = (task_spec, job_json, optim_json=None))]
pub fn run_job(
    py: Python<'_>,
    task_spec: &str,
    job_json: &str,
    optim_json: Option<&str>,
) -> PyResult<String> {
    guard(|| {
        let task = task_of(task_spec)?;
        let optim = optim_of(task.as_ref(), optim_json)?;
        let job: Job = serde_json::from_str(job_json).map_err(|e| value_error("job", e))?;
        // In a process forked from one whose rayon pool had started (a
        // `multiprocessing` worker started by fork), the pool's threads are
        // gone and a rayon call would wait forever: run the job's runs one
        // after the other there (the same result).
        let parallel = !crate::forked();
        let out = py
            .detach(|| proguide::selfimprove::run_job_with(task.as_ref(), &optim, &job, parallel))
            .map_err(err)?;
        serde_json::to_string(&out).map_err(|e| value_error("outcome", e))
    })
}

/// What the trainer summarizes the loop's result with.
enum Pending {
    Particle(Box<ParticleRun>),
    Declared(Box<DeclaredRun>),
}

/// The self-improvement loop step by step (the library's [`LoopState`]):
/// `take_jobs(B)` hands out the next batch as JSON, any executor runs them
/// with [`run_job`], `commit` adds the outcomes, `finish` evaluates on the
/// held-out set. The same seed and batch size give the same result
/// whoever runs the jobs, in whatever order.
#[pyclass(name = "Trainer", module = "proguide._native")]
pub struct PyTrainer {
    state: Option<LoopState<'static>>,
    task: Arc<dyn Task>,
    pending: Option<Pending>,
    cfg: LoopConfig,
    spec: String,
    optim: String,
}

impl PyTrainer {
    fn new(
        py: Python<'_>,
        task: Arc<dyn Task>,
        spec: TaskSpec,
        init: proguide::mapping::Dataset,
        pending: Pending,
        cfg: LoopConfig,
    ) -> PyResult<Self> {
        let t = task.clone();
        let state = py.detach(|| LoopState::new(t, init, &cfg)).map_err(err)?;
        let optim = serde_json::to_string(state.optim()).map_err(|e| value_error("optim", e))?;
        Ok(PyTrainer {
            state: Some(state),
            task,
            pending: Some(pending),
            cfg,
            spec: serde_json::to_string(&spec).map_err(|e| value_error("task_spec", e))?,
            optim,
        })
    }

    fn state(&mut self) -> PyResult<&mut LoopState<'static>> {
        self.state
            .as_mut()
            .ok_or_else(|| value_error("trainer", "finished: the loop's result was taken"))
    }
}

#[pymethods]
impl PyTrainer {
    /// The particle loop of `train_particle`, before its first batch.
    #[staticmethod]
    #[pyo3(signature = (iterations, seed, demos_path, demos_json, options_json))]
    fn particle(
        py: Python<'_>,
        iterations: usize,
        seed: u64,
        demos_path: Option<PathBuf>,
        demos_json: Option<String>,
        options_json: &str,
    ) -> PyResult<Self> {
        use proguide::trainer::particle as exp;
        guard(|| {
            let s = particle_setup(iterations, seed, demos_path, demos_json, options_json)?;
            let source = s.data.as_ref().map(|d| d.1.clone());
            let (init, run) = match &s.data {
                None => exp::prepare(s.task.clone(), &s.lc),
                Some(d) => exp::prepare_with_dataset(s.task.clone(), user_data(d, s.iv)),
            }
            .map_err(|e| data_err(e, source.as_deref()))?;
            let spec = TaskSpec::Particle {
                settings: s.task.clone(),
            };
            Self::new(
                py,
                Arc::new(s.task),
                spec,
                init,
                Pending::Particle(Box::new(run)),
                s.lc,
            )
        })
    }

    /// The loop of `train_declared` on a task file, before its first batch.
    #[staticmethod]
    #[pyo3(signature = (task_file, iterations, seed, demos_path, demos_json, options_json))]
    fn declared(
        py: Python<'_>,
        task_file: PathBuf,
        iterations: usize,
        seed: u64,
        demos_path: Option<PathBuf>,
        demos_json: Option<String>,
        options_json: &str,
    ) -> PyResult<Self> {
        use proguide::trainer::declared as exp;
        guard(|| {
            let s = declared_setup(
                &task_file,
                iterations,
                seed,
                demos_path,
                demos_json,
                options_json,
            )?;
            let source = s.data.1.clone();
            let spec = TaskSpec::File {
                name: task_file
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| format!("{}.toml", s.task.name)),
                text: s.task.source().to_string(),
            };
            let task: Arc<dyn Task> = Arc::new(s.task.clone());
            let (init, run) = exp::prepare(s.task, user_data(&s.data, s.iv))
                .map_err(|e| data_err(e, Some(&source)))?;
            Self::new(py, task, spec, init, Pending::Declared(Box::new(run)), s.lc)
        })
    }

    /// The JSON a worker rebuilds the task from (the first argument of
    /// `run_job`).
    #[getter]
    fn task_spec(&self) -> String {
        self.spec.clone()
    }

    /// The PRO settings of the jobs, as JSON (the last argument of `run_job`).
    #[getter]
    fn optim(&self) -> String {
        self.optim.clone()
    }

    /// Environments not yet handed out.
    #[getter]
    fn remaining(&self) -> usize {
        self.state.as_ref().map_or(0, |s| s.remaining())
    }

    /// The loop's total number of environments.
    #[getter]
    fn iterations(&self) -> usize {
        self.cfg.iterations
    }

    /// The next `n` environments' jobs (fewer at the end), all inferred from
    /// the mapping's current state, as JSON texts. Commit their outcomes
    /// before taking more.
    fn take_jobs(&mut self, py: Python<'_>, n: usize) -> PyResult<Vec<String>> {
        guard(|| {
            let state = self.state()?;
            let jobs = py.detach(|| state.take_jobs(n)).map_err(err)?;
            jobs.iter()
                .map(|j| serde_json::to_string(j).map_err(|e| value_error("job", e)))
                .collect()
        })
    }

    /// Compute part of the next batch's inferences now, while the jobs
    /// handed out run elsewhere (the command line's loop does this beside
    /// each batch of PRO runs). It changes only when that work is done,
    /// never a result; without it `take_jobs` does the rest.
    fn advance(&mut self, py: Python<'_>) -> PyResult<()> {
        guard(|| {
            let state = self.state()?;
            py.detach(|| state.advance());
            Ok(())
        })
    }

    /// Run jobs in this process (in parallel over the machine's cores): the
    /// outcomes `run_job` gives, in order.
    fn run_jobs(&self, py: Python<'_>, jobs: Vec<String>) -> PyResult<Vec<String>> {
        guard(|| {
            let optim: OptimConfig =
                serde_json::from_str(&self.optim).map_err(|e| value_error("optim", e))?;
            let jobs: Vec<Job> = jobs
                .iter()
                .enumerate()
                .map(|(i, j)| {
                    serde_json::from_str(j).map_err(|e| value_error(&format!("jobs[{i}]"), e))
                })
                .collect::<PyResult<_>>()?;
            let task = self.task.clone();
            let one = |j: &Job| proguide::selfimprove::run_job_with(task.as_ref(), &optim, j, true);
            let outs = py
                .detach(|| {
                    if crate::forked() {
                        jobs.iter()
                            .map(|j| {
                                proguide::selfimprove::run_job_with(task.as_ref(), &optim, j, false)
                            })
                            .collect::<proguide::Result<Vec<_>>>()
                    } else {
                        jobs.par_iter().map(one).collect()
                    }
                })
                .map_err(err)?;
            outs.iter()
                .map(|o| serde_json::to_string(o).map_err(|e| value_error("outcome", e)))
                .collect()
        })
    }

    /// Add the outcomes (JSON texts from `run_job`, in any order) of the jobs
    /// handed out.
    fn commit(&mut self, py: Python<'_>, outcomes: Vec<String>) -> PyResult<()> {
        guard(|| {
            let outs: Vec<JobOutcome> = outcomes
                .iter()
                .enumerate()
                .map(|(i, o)| {
                    serde_json::from_str(o).map_err(|e| value_error(&format!("outcomes[{i}]"), e))
                })
                .collect::<PyResult<_>>()?;
            let state = self.state()?;
            py.detach(|| state.commit(outs, &mut NoLoopObserver))
                .map_err(err)
        })
    }

    /// Evaluate both mappings on the held-out set: the trained `Mapping`
    /// (with its GPR-only baseline and the run's summary).
    fn finish(&mut self, py: Python<'_>) -> PyResult<PyMapping> {
        guard(|| {
            let state = self
                .state
                .take()
                .ok_or_else(|| value_error("trainer", "finish was already called"))?;
            if state.remaining() > 0 {
                let left = state.remaining();
                self.state = Some(state);
                return Err(value_error(
                    "trainer",
                    format!("{left} environments are not handed out yet"),
                ));
            }
            let result = py.detach(|| state.finish()).map_err(err)?;
            let cfg = &self.cfg;
            match self.pending.take() {
                Some(Pending::Particle(run)) => {
                    let out = run.output(cfg, result);
                    trained(&out.task, out.result, &out.summary)
                }
                Some(Pending::Declared(run)) => {
                    let out = run.output(cfg, result);
                    trained(&out.task, out.result, &out.summary)
                }
                None => Err(value_error("trainer", "finish was already called")),
            }
        })
    }
}
