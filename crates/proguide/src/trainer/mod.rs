//! Training a mapping for a task: the library's front door to the
//! self-improvement loop (docs/library.md).
//!
//! [`Trainer`] runs the loop ([`crate::selfimprove::run_loop`], or the
//! refinement loop over the stored environments) for any [`Task`] from an
//! initial dataset (per-environment weight means and variances, paper §4;
//! [`task_dataset`] computes it from demonstrations) and returns a
//! [`Trained`]: the self-improved [`MappingModel`] (whose
//! [`MappingModel::infer`] gives the ProMP of an environment), the GPR-only
//! baseline on the initial data, and the loop's records and held-out
//! numbers.
//!
//! The built-in tasks of `proguide train --task` have their own runs with
//! their reports: [`particle`], [`arm`] and [`declared`] (a task from a file).
//!
//! ```
//! use proguide::selfimprove::LoopConfig;
//! use proguide::tasks::particle::{particle_initial_dataset_layout, ParticleTask, StartLayout};
//! use proguide::trainer::Trainer;
//!
//! let task = ParticleTask::default();
//! // 30 environments x 3 simulated demonstrations (docs/tasks.md).
//! let (envs, means, vars, _demos) =
//!     particle_initial_dataset_layout(0, &task.fit_config(), StartLayout::Fixed)?;
//! let cfg = LoopConfig { iterations: 3, held_out: 5, ..LoopConfig::default() };
//! let trained = Trainer::new(&task).config(cfg).fit((envs, means, vars))?;
//! assert_eq!(trained.result.records.len(), 3);
//! let promp = trained.model.infer(&[5.0, 5.0, 9.0, 5.0])?;
//! assert_eq!(promp.dofs(), 2);
//! # Ok::<(), proguide::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::mapping::{Dataset, MappingModel};
use crate::promp::{environment_statistics_with_floor, Demo, FitConfig};
use crate::selfimprove::{
    run_loop, run_refine_loop, LoopConfig, LoopObserver, LoopResult, NoLoopObserver,
};
use crate::task::Task;
use serde::{Deserialize, Serialize};

pub mod arm;
pub mod declared;
pub mod particle;

/// Which loop a [`Trainer`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoopKind {
    /// The self-improvement loop (paper Algorithm 1): new environments
    /// drawn from the task, solved ones added ([`run_loop`]).
    #[default]
    Explore,
    /// The arm's refinement loop (paper §5.3): one inference per stored
    /// environment, solved ones replace their entry ([`run_refine_loop`]).
    Refine,
}

/// Trains a mapping from environments to ProMPs for a task: the loop's
/// settings ([`LoopConfig`]) and which loop ([`LoopKind`]); see the
/// [module documentation](self).
#[derive(Clone)]
pub struct Trainer<'t> {
    task: &'t dyn Task,
    config: LoopConfig,
    kind: LoopKind,
}

impl std::fmt::Debug for Trainer<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("task", &self.task.name())
            .field("config", &self.config)
            .field("kind", &self.kind)
            .finish()
    }
}

/// The result of [`Trainer::fit`].
#[derive(Debug, Clone)]
pub struct Trained {
    /// The self-improved mapping (GPR+PRO) with the task's shape and
    /// description.
    pub model: MappingModel,
    /// The GPR-only baseline: the mapping of the initial dataset.
    pub baseline: MappingModel,
    /// The loop's records, held-out metrics and timing.
    pub result: LoopResult,
}

impl<'t> Trainer<'t> {
    /// A trainer for `task` with the default loop settings
    /// ([`LoopConfig::default`], the self-improvement loop).
    pub fn new(task: &'t dyn Task) -> Self {
        Trainer {
            task,
            config: LoopConfig::default(),
            kind: LoopKind::Explore,
        }
    }

    /// Use these loop settings.
    pub fn config(mut self, config: LoopConfig) -> Self {
        self.config = config;
        self
    }

    /// Run this loop.
    pub fn kind(mut self, kind: LoopKind) -> Self {
        self.kind = kind;
        self
    }

    /// The loop settings.
    pub fn loop_config(&self) -> &LoopConfig {
        &self.config
    }

    /// The loop's result only ([`Trainer::fit_observed`] without the models).
    pub fn run(&self, init: Dataset, observer: &mut dyn LoopObserver) -> Result<LoopResult> {
        match self.kind {
            LoopKind::Explore => run_loop(self.task, init, &self.config, observer),
            LoopKind::Refine => run_refine_loop(self.task, init, &self.config, observer),
        }
    }

    /// Train from `init = (envs, means, vars)`.
    pub fn fit(&self, init: Dataset) -> Result<Trained> {
        self.fit_observed(init, &mut NoLoopObserver)
    }

    /// [`Trainer::fit`], reporting each environment to `observer`.
    pub fn fit_observed(&self, init: Dataset, observer: &mut dyn LoopObserver) -> Result<Trained> {
        let result = self.run(init, observer)?;
        self.trained(result)
    }

    /// The models of a loop's result (e.g. one driven step by step with
    /// [`crate::selfimprove::LoopState`]).
    pub fn trained(&self, result: LoopResult) -> Result<Trained> {
        Ok(Trained {
            model: MappingModel::of_task(self.task, result.mapping.clone())?,
            baseline: MappingModel::of_task(self.task, result.baseline.clone())?,
            result,
        })
    }
}

/// Where the initial dataset came from (reported in `summary.json`,
/// `report.md` and the plot titles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// `"simulated demonstrator"` or the dataset file's path.
    pub source: String,
    /// Environments of the initial dataset (after merging identical ones).
    pub environments: usize,
    /// Demonstrations in all.
    pub demonstrations: usize,
    /// Dataset entries merged into an earlier entry with the same environment vector.
    pub merged_entries: usize,
    /// Demonstrations whose first point lies farther than the success
    /// tolerance from the environment's start.
    pub far_from_start: usize,
}

impl DataInfo {
    /// One line for titles and reports, e.g. `"simulated demonstrator: 30
    /// environments, 90 demonstrations"`.
    pub fn describe(&self) -> String {
        format!(
            "{}: {} environments, {} demonstrations",
            self.source, self.environments, self.demonstrations
        )
    }
}

/// A user's environment-tagged demonstrations as a run uses them.
#[derive(Debug, Clone, Copy)]
pub struct UserData<'a> {
    /// Per environment: its vector and its demonstrations (identical
    /// environments already merged by the reader).
    pub set: &'a [(Vec<f64>, Vec<Demo>)],
    /// What to call the data in reports (the file's path).
    pub source: &'a str,
    /// Entries the reader merged into an earlier one with the same environment.
    pub merged_entries: usize,
    /// Variance floor that lets an environment have a single demonstration
    /// (`train --init-var V`); without it such an environment is an error.
    pub init_var: Option<f64>,
}

/// Per-environment weight means and variances (paper §4) of an
/// environment-tagged dataset, checked against a task: every environment
/// has `env_dim` values, every demonstration `dofs` DoFs, and at least two
/// demonstrations unless `init_var` floors the variances
/// ([`environment_statistics_with_floor`]); errors name the environment
/// (`environments[i].env`, `environments[i].demos[j]`). `describe_env`
/// says what the task expects (e.g. `"4 values [xc, yc, xg, yg]"`).
pub fn task_dataset(
    set: &[(Vec<f64>, Vec<Demo>)],
    fit: &FitConfig,
    init_var: Option<f64>,
    env_dim: usize,
    dofs: usize,
    describe_env: &dyn Fn(usize) -> String,
) -> Result<Dataset> {
    if set.is_empty() {
        return Err(Error::invalid(
            "environments",
            "the dataset has no environments",
        ));
    }
    for (i, (env, demos)) in set.iter().enumerate() {
        if env.len() != env_dim {
            return Err(Error::invalid(
                format!("environments[{i}].env"),
                describe_env(env.len()),
            ));
        }
        if demos.is_empty() {
            return Err(Error::invalid(
                format!("environments[{i}].demos"),
                "no demonstrations",
            ));
        }
        if let Some(j) = demos.iter().position(|d| d.dofs != dofs) {
            return Err(Error::invalid(
                format!("environments[{i}].demos[{j}]"),
                format!("the task needs {dofs} DoFs, got {}", demos[j].dofs),
            ));
        }
    }
    let stats = environment_statistics_with_floor(set, fit, init_var)?;
    let mut out: Dataset = (Vec::new(), Vec::new(), Vec::new());
    for (e, m, v) in stats {
        out.0.push(e);
        out.1.push(m);
        out.2.push(v);
    }
    Ok(out)
}
