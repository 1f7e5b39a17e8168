//! Tasks declared in a file: a user's own contextual task for the
//! self-improvement loop, without writing Rust.
//!
//! ```toml
//! name = "particle"            # optional (default: the file's stem)
//! dofs = 2
//! steps = 200
//! basis = 10                   # optional: width, ridge, phase, dof_names
//! beta = 20.0
//! samples = 100
//! max_iterations = 200
//! relevance_samples = 100      # optional: sigma_rel2, z_rel, epsilon,
//!                              # cov = "diag" | "full" (PRO's covariance)
//! alpha = 1e-3                 # the GP kernel's alpha, or "auto" (chosen by
//!                              # leave-one-out; optional: var_floor)
//!
//! [environment]
//! names = ["xc", "yc", "xg", "yg"]
//! low   = [2.0, 1.0, "xc + 1.5", 0.0]
//! high  = [8.0, 9.0, 10.0, 10.0]
//!
//! [[objective]]
//! kind = "start"
//! point = [0.5, 5.0]
//! success_max = 0.1
//!
//! [[objective]]
//! kind = "walls"
//! env = ["xc", "yc", "xg", "yg"]
//! success_max = 0.0
//!
//! [[objective]]
//! kind = "end"
//! point = ["xg", "yg"]
//! success_max = 0.1
//! ```
//!
//! - `[[objective]]` tables are those of the `optimize` task file (every
//!   kind, parameter and `add` term), except that any number of a `point`,
//!   `from`, `to` or `env` (in the objective or in its additive terms) may
//!   be the name of an environment entry instead, e.g.
//!   `point = [0.5, "yg"]`.
//! - `success_max = v` on an objective: an environment is **solved** when
//!   the value of every objective that has one, evaluated on the mean
//!   trajectory (with its additive terms), is at most its `success_max`.
//!   At least one objective needs it.
//! - `[environment]`: the names of the environment vector's entries (in
//!   order) and uniform sampling ranges `[low, high]` for the loop and the
//!   held-out set. A bound may also be another entry's name, optionally
//!   plus or minus a number (`"xc + 1.5"`): entries are drawn in the order
//!   given, except that an entry waits until the entries its bounds name
//!   are drawn. Bounds must always leave `low <= high` (checked over all
//!   values the named entries can take).
//!
//! Every error names the file and the line (syntax and type errors) or the
//! field (`objective[2].point[1]`, `environment.low[3]`, ...).

use crate::error::{Error, Result};
use crate::mapping::{GpConfig, KernelSelection};
use crate::objective::{Kind, Objective, ObjectiveSpec};
use crate::promp::FitConfig;
use crate::settings::ProSettings;
use crate::task::Task;
use std::path::Path;

mod task;
mod toml;

/// A sampling bound: a number, or an earlier-drawn entry plus an offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// A constant.
    Const(f64),
    /// `env[index] + offset`.
    Entry {
        /// Index of the named entry.
        index: usize,
        /// Added to its value.
        offset: f64,
    },
}

impl Bound {
    pub(crate) fn value(&self, env: &[f64]) -> f64 {
        match *self {
            Bound::Const(v) => v,
            Bound::Entry { index, offset } => env[index] + offset,
        }
    }

    /// The smallest and largest value over the entries' possible ranges.
    pub(crate) fn interval(&self, ranges: &[[f64; 2]]) -> [f64; 2] {
        match *self {
            Bound::Const(v) => [v, v],
            Bound::Entry { index, offset } => {
                [ranges[index][0] + offset, ranges[index][1] + offset]
            }
        }
    }
}

/// Where an environment value goes in an objective spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slot {
    Point,
    From,
    To,
    Env,
}

/// One substitution: `term` (`None`: the objective itself, `Some(j)`: its
/// `add[j]`), the parameter, the coordinate, the environment entry.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Subst {
    pub(crate) term: Option<usize>,
    pub(crate) slot: Slot,
    pub(crate) coord: usize,
    pub(crate) entry: usize,
}

/// One `[[objective]]` table with its environment substitutions.
#[derive(Debug, Clone)]
pub(crate) struct Template {
    pub(crate) spec: ObjectiveSpec,
    pub(crate) subst: Vec<Subst>,
    pub(crate) success_max: Option<f64>,
}

/// A task declared in a TOML file (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct DeclaredTask {
    /// Task name.
    pub name: String,
    /// Number of DoFs `D`.
    pub dofs: usize,
    /// DoF names (`x0, x1, ...` when not given).
    pub dof_names: Vec<String>,
    /// ProMP fit and shape (keys `steps`, `basis`, `width`, `ridge`,
    /// `phase`).
    pub fit: FitConfig,
    /// PRO settings (keys `beta`, `samples`, `max_iterations`,
    /// `relevance_samples`, `sigma_rel2`, `z_rel`, `epsilon`, `cov`).
    pub pro: ProSettings,
    /// GP settings (`alpha`, `var_floor`; with `alpha = "auto"`, `alpha`
    /// is the default `1e-3`, used only by modes too small to choose for).
    pub gp: GpConfig,
    /// `alpha = "auto"`: the automatic choice of `alpha`
    /// ([`crate::mapping::select`], default settings); `None` with a number.
    pub auto_alpha: Option<KernelSelection>,
    /// Names of the environment vector's entries.
    pub env_names: Vec<String>,
    /// Lower sampling bound of each entry.
    pub low: Vec<Bound>,
    /// Upper sampling bound of each entry.
    pub high: Vec<Bound>,
    /// The order in which entries are drawn.
    pub(crate) order: Vec<usize>,
    /// The smallest and largest value each entry can take.
    pub(crate) ranges: Vec<[f64; 2]>,
    pub(crate) templates: Vec<Template>,
    pub(crate) objective_names: Vec<String>,
    /// Indices of the objectives that are obstacles for the modes: every
    /// `clearance` objective over two DoFs.
    pub(crate) obstacle_objectives: Vec<usize>,
    /// Per obstacle (in the order of `obstacle_objectives`): the clearance
    /// the success test asks of it ([`DeclaredTask::obstacle_clearances`]).
    pub(crate) obstacle_clearance: Vec<f64>,
    /// The file's text (a model records it so the task can be rebuilt).
    pub(crate) source: String,
}

pub(crate) fn set_coord(spec: &mut ObjectiveSpec, slot: Slot, coord: usize, v: f64) {
    let target = match slot {
        Slot::Point => spec.point.as_mut(),
        Slot::From => spec.from.as_mut(),
        Slot::To => spec.to.as_mut(),
        Slot::Env => spec.env.as_mut(),
    };
    if let Some(c) = target.and_then(|p| p.get_mut(coord)) {
        *c = v;
    }
}

impl DeclaredTask {
    /// Read, parse and validate a task file.
    pub fn read(path: &Path) -> Result<DeclaredTask> {
        DeclaredTask::from_bytes(&crate::io::text::read_bytes(path)?, path)
    }

    /// Parse and validate a task file from its bytes (UTF-8 checked with a
    /// position; other file kinds named); `path` names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<DeclaredTask> {
        if let Some(kind) = crate::io::text::sniff(bytes) {
            return Err(Error::parse(
                path,
                "file",
                format!("this is {kind}, but a task file (TOML) is expected"),
            ));
        }
        DeclaredTask::parse(crate::io::text::utf8(bytes, path)?, path)
    }

    /// Parse and validate task-file text; `path` names the file in errors
    /// and its stem is the task's name when the file has no `name`. Syntax
    /// and type errors give the line, validation errors the field.
    pub fn parse(text: &str, path: &Path) -> Result<DeclaredTask> {
        toml::parse_declared(text, path)
    }

    /// The clearance each obstacle ([`Task::obstacles`], in order) asks of
    /// a trajectory: `-success_max` of its `clearance` objective when that
    /// is negative and the objective has no additive terms (the objective's
    /// value `max(-min_t |tau(t) - p|, -clip)` is then at most
    /// `success_max` exactly when the trajectory keeps at least
    /// `-success_max` from the point); otherwise 0: the success test asks
    /// nothing of that obstacle, so no trajectory goes through it and it
    /// only sorts trajectories by side (docs/tasks.md, "Modes").
    pub fn obstacle_clearances(&self) -> &[f64] {
        &self.obstacle_clearance
    }

    /// The obstacles at `env` as points (after environment substitution)
    /// with their clearances ([`DeclaredTask::obstacle_clearances`]), in
    /// the order of [`Task::obstacles`]; empty when `env` does not fit.
    pub(crate) fn obstacle_points(&self, env: &[f64]) -> Vec<(crate::task::PointObstacle, f64)> {
        let Ok(objs) = self.objectives(env) else {
            return Vec::new();
        };
        self.obstacle_objectives
            .iter()
            .zip(&self.obstacle_clearance)
            .filter_map(|(&i, &c)| match &objs[i].kind {
                Kind::Clearance { point, dofs, .. } if dofs.len() == 2 && point.len() == 2 => {
                    Some((
                        crate::task::PointObstacle {
                            dofs: [dofs[0], dofs[1]],
                            point: [point[0], point[1]],
                        },
                        c,
                    ))
                }
                _ => None,
            })
            .collect()
    }

    /// Simulated demonstrations past the task's obstacles, the example
    /// datasets' generator (`crates/proguide/examples/obstacle_demos.rs`):
    /// `envs` environments drawn from the task's ranges (from
    /// `stream(seed, "obstacle-demos-env", i)`), `demos` demonstrations of
    /// `demonstrator` in each (from `stream(seed, "obstacle-demos", i)`),
    /// from the first `start` objective's point to the first `end`
    /// objective's point through one waypoint beside each obstacle, in the
    /// order they lie along the start-to-goal direction: `clearance + extra`
    /// from its point ([`DeclaredTask::obstacle_clearances`]), square to that
    /// direction, on a side drawn per environment and obstacle with
    /// probability 1/2 (a human goes either way; one environment's
    /// demonstrations go the same way, since they are averaged into one
    /// entry of the mapping). Environment values and points are rounded to
    /// 3 decimals, as the example files store them. Errors unless the task
    /// is 2-D with obstacles and 2-D `start` and `end` objectives.
    pub fn demonstrations_past_obstacles(
        &self,
        demonstrator: &crate::demonstrator::Demonstrator,
        envs: usize,
        demos: usize,
        extra: f64,
        seed: u64,
    ) -> Result<Vec<(Vec<f64>, Vec<crate::promp::Demo>)>> {
        use rand::RngExt as _;
        demonstrator.validate()?;
        if self.dofs != 2 || self.obstacle_objectives.is_empty() {
            return Err(Error::invalid(
                "task",
                "demonstrations past obstacles need a 2-D task with clearance objectives",
            ));
        }
        if !(extra.is_finite() && extra >= 0.0) {
            return Err(Error::invalid(
                "extra",
                format!("must be a finite number >= 0, got {extra}"),
            ));
        }
        let round = |v: f64| (v * 1e3).round() / 1e3;
        let mut out = Vec::with_capacity(envs);
        for i in 0..envs as u64 {
            let env: Vec<f64> = self
                .sample_env(&mut crate::rng::stream(seed, "obstacle-demos-env", i))
                .into_iter()
                .map(round)
                .collect();
            let objs = self.objectives(&env)?;
            let point = |start: bool| {
                objs.iter().find_map(|o| match (&o.kind, start) {
                    (Kind::Start { point }, true) | (Kind::End { point }, false) => {
                        Some([point[0], point[1]])
                    }
                    _ => None,
                })
            };
            let (Some(s), Some(g)) = (point(true), point(false)) else {
                return Err(Error::invalid(
                    "objective",
                    "demonstrations past obstacles need a start and an end objective",
                ));
            };
            let d = [g[0] - s[0], g[1] - s[1]];
            let l = d[0].hypot(d[1]);
            if !(l > 0.0) {
                return Err(Error::invalid(
                    "objective",
                    format!("environment {env:?}: the start and the goal coincide"),
                ));
            }
            let n = [-d[1] / l, d[0] / l];
            let mut obstacles = self.obstacle_points(&env);
            let along = |o: &crate::task::PointObstacle| {
                (o.point[0] - s[0]) * d[0] + (o.point[1] - s[1]) * d[1]
            };
            obstacles.sort_by(|a, b| along(&a.0).total_cmp(&along(&b.0)));
            let mut rng = crate::rng::stream(seed, "obstacle-demos", i);
            let mut waypoints = vec![s];
            for (o, c) in &obstacles {
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let r = sign * (c + extra);
                waypoints.push([o.point[0] + r * n[0], o.point[1] + r * n[1]]);
            }
            waypoints.push(g);
            let set = (0..demos)
                .map(|_| crate::promp::Demo {
                    dofs: 2,
                    points: demonstrator
                        .demonstrate(&waypoints, &mut rng)
                        .into_iter()
                        .flat_map(|p| [round(p[0]), round(p[1])])
                        .collect(),
                    times: None,
                })
                .collect();
            out.push((env, set));
        }
        Ok(out)
    }

    /// The text of the file the task was read from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The smallest and largest value each environment entry can take.
    pub fn env_ranges(&self) -> &[[f64; 2]] {
        &self.ranges
    }

    /// Each objective's `success_max` (in objective order).
    pub fn success_max(&self) -> Vec<Option<f64>> {
        self.templates.iter().map(|t| t.success_max).collect()
    }

    /// The objectives' names (in order).
    pub fn objective_names(&self) -> &[String] {
        &self.objective_names
    }

    /// The demonstration fit settings of the task.
    pub fn fit_config(&self) -> FitConfig {
        self.fit.clone()
    }

    pub(crate) fn check_env(&self, env: &[f64]) -> Result<()> {
        if env.len() != self.env_names.len() {
            return Err(Error::invalid(
                "env",
                format!(
                    "the {} task needs {} values [{}], got {}",
                    self.name,
                    self.env_names.len(),
                    self.env_names.join(", "),
                    env.len()
                ),
            ));
        }
        crate::error::check_finite("env", env)
    }
}

/// The clearance a `clearance` objective with `success_max` asks for (see
/// [`DeclaredTask::obstacle_clearances`]).
pub(crate) fn clearance_of(o: &Objective, success_max: Option<f64>) -> f64 {
    match (&o.kind, success_max) {
        (Kind::Clearance { .. }, Some(max)) if o.add.is_empty() && max < 0.0 => -max,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests;
