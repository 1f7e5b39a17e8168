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

use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::io::task::line_of_offset;
use crate::mapping::{AlphaSetting, GpConfig, KernelSelection, PrompShape};
use crate::objective::{objectives_from_specs, Kind, Objective, ObjectiveSpec};
use crate::optimizer::OptimConfig;
use crate::relevance::RelevanceConfig;
use crate::rng::Rng;
use crate::task::{Metrics, Task};
use rand::RngExt;
use serde::Deserialize;
use std::path::Path;

/// The keys of the file (before validation).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    dofs: usize,
    steps: usize,
    basis: Option<usize>,
    width: Option<f64>,
    ridge: Option<f64>,
    phase: Option<crate::promp::PhaseRule>,
    dof_names: Option<Vec<String>>,
    beta: f64,
    samples: Option<usize>,
    max_iterations: Option<usize>,
    relevance_samples: Option<usize>,
    sigma_rel2: Option<f64>,
    z_rel: Option<f64>,
    epsilon: Option<f64>,
    cov: Option<crate::optimizer::CovChoice>,
    alpha: Option<AlphaSetting>,
    var_floor: Option<f64>,
    environment: RawEnv,
    #[serde(rename = "objective", default)]
    objectives: Vec<toml::Table>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnv {
    names: Vec<String>,
    low: Vec<toml::Value>,
    high: Vec<toml::Value>,
}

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
    fn value(&self, env: &[f64]) -> f64 {
        match *self {
            Bound::Const(v) => v,
            Bound::Entry { index, offset } => env[index] + offset,
        }
    }

    /// The smallest and largest value over the entries' possible ranges.
    fn interval(&self, ranges: &[[f64; 2]]) -> [f64; 2] {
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
enum Slot {
    Point,
    From,
    To,
    Env,
}

/// One substitution: `term` (`None`: the objective itself, `Some(j)`: its
/// `add[j]`), the parameter, the coordinate, the environment entry.
#[derive(Debug, Clone, Copy)]
struct Subst {
    term: Option<usize>,
    slot: Slot,
    coord: usize,
    entry: usize,
}

/// One `[[objective]]` table with its environment substitutions.
#[derive(Debug, Clone)]
struct Template {
    spec: ObjectiveSpec,
    subst: Vec<Subst>,
    success_max: Option<f64>,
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
    /// Time steps `T`.
    pub steps: usize,
    /// The basis (`N`, width).
    pub basis: Basis,
    /// Ridge of the demonstration fit.
    pub ridge: f64,
    /// How demonstrations are resampled (`phase = "index"` or `"time"`).
    pub phase: crate::promp::PhaseRule,
    /// PRO settings.
    pub optim: OptimConfig,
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
    order: Vec<usize>,
    /// The smallest and largest value each entry can take.
    ranges: Vec<[f64; 2]>,
    templates: Vec<Template>,
    objective_names: Vec<String>,
    /// Indices of the objectives that are obstacles for the modes: every
    /// `clearance` objective over two DoFs.
    obstacle_objectives: Vec<usize>,
    /// Per obstacle (in the order of `obstacle_objectives`): the clearance
    /// the success test asks of it ([`DeclaredTask::obstacle_clearances`]).
    obstacle_clearance: Vec<f64>,
    /// The file's text (a model records it so the task can be rebuilt).
    source: String,
}

fn is_name(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

fn parse_bound(v: &toml::Value, names: &[String], field: &str) -> Result<Bound> {
    let lookup = |n: &str| -> Result<usize> {
        names.iter().position(|x| x == n).ok_or_else(|| {
            Error::invalid(
                field,
                format!(
                    "unknown environment entry {n:?} (known: {})",
                    names.join(", ")
                ),
            )
        })
    };
    let number = |x: f64| -> Result<Bound> {
        crate::limits::check_value(x).map_err(|m| Error::invalid(field, m))?;
        Ok(Bound::Const(x))
    };
    match v {
        toml::Value::Float(x) => number(*x),
        toml::Value::Integer(i) => number(*i as f64),
        toml::Value::String(s) => {
            let t = s.trim();
            let split = t
                .char_indices()
                .skip(1)
                .find(|&(_, c)| c == '+' || c == '-')
                .map(|(i, _)| i);
            let (name, offset) = match split {
                None => (t, 0.0),
                Some(i) => {
                    let num: f64 = t[i + 1..].trim().parse().map_err(|_| {
                        Error::invalid(
                            field,
                            format!(
                                "expected `name`, `name + number` or `name - number`, got {s:?}"
                            ),
                        )
                    })?;
                    (t[..i].trim(), if &t[i..=i] == "-" { -num } else { num })
                }
            };
            crate::limits::check_value(offset)
                .map_err(|m| Error::invalid(field, format!("the offset in {s:?}: {m}")))?;
            Ok(Bound::Entry {
                index: lookup(name)?,
                offset,
            })
        }
        other => Err(Error::invalid(
            field,
            format!(
                "expected a number or an entry name, found {}",
                other.type_str()
            ),
        )),
    }
}

/// Take the numbers of an array parameter, recording names as substitutions.
fn numbers(
    v: &toml::Value,
    names: &[String],
    field: &str,
    slot: Slot,
    term: Option<usize>,
    subst: &mut Vec<Subst>,
) -> Result<toml::Value> {
    let arr = v.as_array().ok_or_else(|| {
        Error::invalid(field, format!("expected an array, found {}", v.type_str()))
    })?;
    let mut out = Vec::with_capacity(arr.len());
    for (k, x) in arr.iter().enumerate() {
        match x {
            toml::Value::String(n) => {
                let entry = names.iter().position(|e| e == n).ok_or_else(|| {
                    Error::invalid(
                        format!("{field}[{k}]"),
                        format!(
                            "unknown environment entry {n:?} (known: {})",
                            names.join(", ")
                        ),
                    )
                })?;
                subst.push(Subst {
                    term,
                    slot,
                    coord: k,
                    entry,
                });
                out.push(toml::Value::Float(0.0));
            }
            toml::Value::Integer(i) => out.push(toml::Value::Float(*i as f64)),
            other => out.push(other.clone()),
        }
    }
    Ok(toml::Value::Array(out))
}

/// Replace names in a table's array parameters by placeholders, recording
/// the substitutions.
fn strip_names(
    table: &mut toml::Table,
    names: &[String],
    field: &str,
    term: Option<usize>,
    subst: &mut Vec<Subst>,
) -> Result<()> {
    for (key, slot) in [
        ("point", Slot::Point),
        ("from", Slot::From),
        ("to", Slot::To),
        ("env", Slot::Env),
    ] {
        if let Some(v) = table.get(key) {
            let f = format!("{field}.{key}");
            let new = numbers(v, names, &f, slot, term, subst)?;
            table.insert(key.to_string(), new);
        }
    }
    Ok(())
}

fn template(mut table: toml::Table, names: &[String], field: &str) -> Result<Template> {
    let success_max = match table.remove("success_max") {
        None => None,
        Some(toml::Value::Float(x)) => Some(x),
        Some(toml::Value::Integer(i)) => Some(i as f64),
        Some(other) => {
            return Err(Error::invalid(
                format!("{field}.success_max"),
                format!("expected a number, found {}", other.type_str()),
            ))
        }
    };
    if let Some(v) = success_max {
        crate::limits::check_value(v)
            .map_err(|m| Error::invalid(format!("{field}.success_max"), m))?;
    }
    let mut subst = Vec::new();
    strip_names(&mut table, names, field, None, &mut subst)?;
    if let Some(toml::Value::Array(terms)) = table.get_mut("add") {
        for (j, t) in terms.iter_mut().enumerate() {
            if let toml::Value::Table(tt) = t {
                strip_names(tt, names, &format!("{field}.add[{j}]"), Some(j), &mut subst)?;
            }
        }
    }
    let spec: ObjectiveSpec =
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| {
                Error::invalid(field, e.message().trim().replace('\n', " "))
            })?;
    Ok(Template {
        spec,
        subst,
        success_max,
    })
}

fn set_coord(spec: &mut ObjectiveSpec, slot: Slot, coord: usize, v: f64) {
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
        let raw: Raw = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => format!("line {}", line_of_offset(text, span.start)),
                None => "TOML".to_string(),
            };
            let message = e.message().trim().replace('\n', " ");
            Error::parse(path, location, format!("invalid task file: {message}"))
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "task".into());
        let mut task = DeclaredTask::from_raw(raw, &stem).map_err(|e| e.in_file(path))?;
        task.source = text.to_string();
        Ok(task)
    }

    fn from_raw(raw: Raw, default_name: &str) -> Result<DeclaredTask> {
        if raw.dofs == 0 {
            return Err(Error::invalid("dofs", "need at least one DoF"));
        }
        // Sizes are checked before anything of that size is built.
        crate::limits::check_promp_shape(raw.dofs, raw.basis.unwrap_or(10), raw.steps, false)?;
        use crate::limits::{check_size, MAX_ENV_DIM, MAX_ITERATIONS, MAX_SAMPLES};
        check_size(
            "environment.names",
            raw.environment.names.len(),
            MAX_ENV_DIM,
            "MAX_ENV_DIM",
        )?;
        for (field, v, max, name) in [
            ("samples", raw.samples, MAX_SAMPLES, "MAX_SAMPLES"),
            (
                "relevance_samples",
                raw.relevance_samples,
                MAX_SAMPLES,
                "MAX_SAMPLES",
            ),
            (
                "max_iterations",
                raw.max_iterations,
                MAX_ITERATIONS,
                "MAX_ITERATIONS",
            ),
        ] {
            if let Some(v) = v {
                check_size(field, v, max, name)?;
            }
        }
        if raw.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", raw.steps),
            ));
        }
        let basis = Basis::new(raw.basis.unwrap_or(10), raw.width)?;
        let ridge = raw.ridge.unwrap_or(1e-6);
        if !(ridge.is_finite() && ridge >= 0.0) {
            return Err(Error::invalid(
                "ridge",
                format!("must be a non-negative number, got {ridge}"),
            ));
        }
        let dof_names = match raw.dof_names {
            Some(n) => {
                if n.len() != raw.dofs {
                    return Err(Error::invalid(
                        "dof_names",
                        format!("{} names for {} DoFs", n.len(), raw.dofs),
                    ));
                }
                n
            }
            None => crate::promp::default_dof_names(raw.dofs),
        };
        let d = OptimConfig::default();
        let r = RelevanceConfig::default();
        let optim = OptimConfig {
            beta: raw.beta,
            samples: raw.samples.unwrap_or(d.samples),
            relevance: RelevanceConfig {
                samples: raw.relevance_samples.unwrap_or(r.samples),
                sigma2: raw.sigma_rel2.unwrap_or(r.sigma2),
                z_rel: raw.z_rel.unwrap_or(r.z_rel),
            },
            max_iterations: raw.max_iterations.unwrap_or(d.max_iterations),
            epsilon: raw.epsilon.unwrap_or(d.epsilon),
            full_covariance: raw.cov.is_some_and(|c| c.is_full()),
            trace_mean: false,
            ..d
        };
        optim.validate()?;
        let g = GpConfig::default();
        let (alpha, auto_alpha) = raw
            .alpha
            .unwrap_or(AlphaSetting::Fixed(g.alpha))
            .split(g.alpha);
        let gp = GpConfig {
            alpha,
            var_floor: raw.var_floor.unwrap_or(g.var_floor),
        };
        gp.validate()?;

        // The environment.
        let env = raw.environment;
        let names = env.names;
        if names.is_empty() {
            return Err(Error::invalid(
                "environment.names",
                "need at least one entry",
            ));
        }
        for (i, n) in names.iter().enumerate() {
            if !is_name(n) {
                return Err(Error::invalid(
                    format!("environment.names[{i}]"),
                    format!(
                        "{n:?} is not a name (letters, digits and _, not starting with a digit)"
                    ),
                ));
            }
            if names[..i].contains(n) {
                return Err(Error::invalid(
                    format!("environment.names[{i}]"),
                    format!("{n:?} appears twice"),
                ));
            }
        }
        for (key, v) in [("low", &env.low), ("high", &env.high)] {
            if v.len() != names.len() {
                return Err(Error::invalid(
                    format!("environment.{key}"),
                    format!("{} bounds for {} entries", v.len(), names.len()),
                ));
            }
        }
        let parse_all = |v: &[toml::Value], key: &str| -> Result<Vec<Bound>> {
            v.iter()
                .enumerate()
                .map(|(i, b)| parse_bound(b, &names, &format!("environment.{key}[{i}]")))
                .collect()
        };
        let low = parse_all(&env.low, "low")?;
        let high = parse_all(&env.high, "high")?;
        // Draw order: repeatedly the first entry (in declaration order) whose
        // bounds' entries are drawn.
        let deps = |b: &Bound| match b {
            Bound::Const(_) => None,
            Bound::Entry { index, .. } => Some(*index),
        };
        let e = names.len();
        let mut done = vec![false; e];
        let mut order = Vec::with_capacity(e);
        let mut ranges = vec![[0.0, 0.0]; e];
        while order.len() < e {
            let next = (0..e).find(|&i| {
                !done[i]
                    && [deps(&low[i]), deps(&high[i])]
                        .iter()
                        .flatten()
                        .all(|&j| done[j])
            });
            let Some(i) = next else {
                let stuck: Vec<&str> = (0..e)
                    .filter(|&i| !done[i])
                    .map(|i| names[i].as_str())
                    .collect();
                return Err(Error::invalid(
                    "environment",
                    format!(
                        "the bounds of {} depend on each other in a circle",
                        stuck.join(", ")
                    ),
                ));
            };
            let lo = low[i].interval(&ranges);
            let hi = high[i].interval(&ranges);
            for (k, v) in [("low", lo), ("high", hi)] {
                if !(v[0].is_finite() && v[1].is_finite()) {
                    return Err(Error::invalid(
                        format!("environment.{k}[{i}]"),
                        "must be finite",
                    ));
                }
            }
            if lo[1] > hi[0] {
                return Err(Error::invalid(
                    format!("environment.low[{i}]"),
                    format!(
                        "{} can be as large as {} while its high bound can be as small as {}",
                        names[i], lo[1], hi[0]
                    ),
                ));
            }
            ranges[i] = [lo[0], hi[1]];
            done[i] = true;
            order.push(i);
        }

        // The objectives.
        if raw.objectives.is_empty() {
            return Err(Error::invalid(
                "objective",
                "no objectives: add at least one [[objective]] table",
            ));
        }
        let templates: Vec<Template> = raw
            .objectives
            .into_iter()
            .enumerate()
            .map(|(i, t)| template(t, &names, &format!("objective[{i}]")))
            .collect::<Result<_>>()?;
        let specs: Vec<ObjectiveSpec> = templates.iter().map(|t| t.spec.clone()).collect();
        crate::io::task::check_specs(&specs)?;
        if templates.iter().all(|t| t.success_max.is_none()) {
            return Err(Error::invalid(
                "objective",
                "no objective has `success_max`: say when an environment counts as solved",
            ));
        }
        let mut task = DeclaredTask {
            name: raw.name.unwrap_or_else(|| default_name.to_string()),
            dofs: raw.dofs,
            dof_names,
            steps: raw.steps,
            basis,
            ridge,
            phase: raw.phase.unwrap_or_default(),
            optim,
            gp,
            auto_alpha,
            env_names: names,
            low,
            high,
            order,
            ranges,
            templates,
            objective_names: Vec::new(),
            obstacle_objectives: Vec::new(),
            obstacle_clearance: Vec::new(),
            source: String::new(),
        };
        // Instantiate once at the middle of the ranges: checks every kind,
        // parameter and DoF index, and fixes the objective names.
        let mid: Vec<f64> = task.ranges.iter().map(|r| 0.5 * (r[0] + r[1])).collect();
        let objs = task.objectives(&mid)?;
        task.objective_names = objs.iter().map(|o| o.name.clone()).collect();
        task.obstacle_objectives = objs
            .iter()
            .enumerate()
            .filter(|(_, o)| matches!(&o.kind, Kind::Clearance { dofs, .. } if dofs.len() == 2))
            .map(|(i, _)| i)
            .collect();
        // A clearance objective's value is at least -clip: a success_max
        // below that can never be met.
        for (i, (o, t)) in objs.iter().zip(&task.templates).enumerate() {
            if let (Kind::Clearance { clip, .. }, Some(max)) = (&o.kind, t.success_max) {
                if o.add.is_empty() && max < -clip {
                    return Err(Error::invalid(
                        format!("objective[{i}].success_max"),
                        format!(
                            "{max} can never be met: a clearance objective's value is at least \
                             -clip = {}; raise `clip` to at least {} or `success_max` to at least {}",
                            -clip, -max, -clip
                        ),
                    ));
                }
            }
        }
        task.obstacle_clearance = task
            .obstacle_objectives
            .iter()
            .map(|&i| clearance_of(&objs[i], task.templates[i].success_max))
            .collect();
        if task.obstacle_objectives.len() > crate::mapping::MAX_OBSTACLES {
            return Err(Error::invalid(
                "objective",
                format!(
                    "{} clearance objectives: at most {} obstacles are supported for the modes",
                    task.obstacle_objectives.len(),
                    crate::mapping::MAX_OBSTACLES
                ),
            ));
        }
        Ok(task)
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
    fn obstacle_points(&self, env: &[f64]) -> Vec<(crate::task::PointObstacle, f64)> {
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
    pub fn fit_config(&self) -> crate::promp::FitConfig {
        crate::promp::FitConfig {
            basis: self.basis.n,
            width: Some(self.basis.width),
            ridge: self.ridge,
            steps: self.steps,
            phase: self.phase,
        }
    }

    fn check_env(&self, env: &[f64]) -> Result<()> {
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

impl Task for DeclaredTask {
    fn name(&self) -> &str {
        &self.name
    }

    /// The task's name, the environment's names and ranges, and the file's
    /// text (to rebuild the task where the model is used).
    fn task_info(&self) -> Option<crate::mapping::TaskInfo> {
        Some(crate::mapping::TaskInfo {
            name: self.name.clone(),
            layout: None,
            env_names: self.env_names.clone(),
            env_ranges: self.ranges.clone(),
            source: Some(self.source.clone()),
        })
    }

    fn env_dim(&self) -> usize {
        self.env_names.len()
    }

    /// Uniform draws in the draw order (one `random_range(lo..=hi)` per entry).
    fn sample_env(&self, rng: &mut Rng) -> Vec<f64> {
        let mut env = vec![0.0; self.env_names.len()];
        for &i in &self.order {
            let lo = self.low[i].value(&env);
            let hi = self.high[i].value(&env);
            env[i] = if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            };
        }
        env
    }

    fn objectives(&self, env: &[f64]) -> Result<Vec<Objective>> {
        self.check_env(env)?;
        let specs: Vec<ObjectiveSpec> = self
            .templates
            .iter()
            .map(|t| {
                let mut spec = t.spec.clone();
                for s in &t.subst {
                    match s.term {
                        None => set_coord(&mut spec, s.slot, s.coord, env[s.entry]),
                        Some(j) => {
                            if let Some(a) = spec.add.get_mut(j) {
                                set_coord(a, s.slot, s.coord, env[s.entry]);
                            }
                        }
                    }
                }
                spec
            })
            .collect();
        let objs = objectives_from_specs(&specs)?;
        for (i, o) in objs.iter().enumerate() {
            o.kind.validate(self.dofs, &format!("objective[{i}]"))?;
            for (j, t) in o.add.iter().enumerate() {
                t.kind
                    .validate(self.dofs, &format!("objective[{i}].add[{j}]"))?;
            }
        }
        Ok(objs)
    }

    /// `values`: every objective's value on the trajectory (with its
    /// additive terms). `start_error`, `end_error`: the main term of the
    /// first `start` / `end` objective; `clearance`: minus the first
    /// `walls` or `clearance` objective's main term (NaN when the task has
    /// no such objective).
    fn metrics(&self, env: &[f64], mean_traj: &[f64]) -> Metrics {
        let Ok(objs) = self.objectives(env) else {
            return Metrics::nan();
        };
        let mut m = Metrics::nan();
        let main =
            |o: &Objective| Objective::new(o.kind.clone()).eval_trajectory(mean_traj, self.dofs);
        for o in &objs {
            match o.kind {
                Kind::Start { .. } if m.start_error.is_nan() => m.start_error = main(o),
                Kind::End { .. } if m.end_error.is_nan() => m.end_error = main(o),
                Kind::Walls { .. } | Kind::Clearance { .. } if m.clearance.is_nan() => {
                    m.clearance = -main(o)
                }
                _ => {}
            }
        }
        m.values = objs
            .iter()
            .map(|o| o.eval_trajectory(mean_traj, self.dofs))
            .collect();
        m
    }

    fn solved(&self, m: &Metrics) -> bool {
        m.values.len() == self.templates.len()
            && self
                .templates
                .iter()
                .zip(&m.values)
                .all(|(t, v)| t.success_max.is_none_or(|max| *v <= max))
    }

    fn optim_config(&self) -> OptimConfig {
        self.optim.clone()
    }

    fn shape(&self) -> PrompShape {
        PrompShape {
            dofs: self.dofs,
            dof_names: self.dof_names.clone(),
            basis: self.basis.clone(),
            steps: self.steps,
        }
    }

    fn value_names(&self) -> Vec<String> {
        self.objective_names.clone()
    }

    /// Every `clearance` objective over two DoFs is an obstacle, named by
    /// the objective's name.
    fn obstacles(&self) -> Vec<String> {
        self.obstacle_objectives
            .iter()
            .map(|&i| self.objective_names[i].clone())
            .collect()
    }

    /// The side of each obstacle's point the trajectory passes on, in the
    /// objective's two DoFs ([`crate::task::side_of`]).
    fn mode(&self, env: &[f64], traj: &[f64]) -> crate::mapping::Mode {
        let obstacles: Vec<crate::task::PointObstacle> = self
            .obstacle_points(env)
            .into_iter()
            .map(|(o, _)| o)
            .collect();
        crate::task::modes_of(traj, self.dofs, &obstacles)
    }

    /// Each obstacle's point at `env` with the clearance its objective's
    /// `success_max` asks for ([`DeclaredTask::obstacle_clearances`]; 0 for
    /// an obstacle the success test asks nothing of, which is then never
    /// bent around).
    fn point_obstacles(&self, env: &[f64]) -> Vec<(crate::task::PointObstacle, f64)> {
        self.obstacle_points(env)
    }

    /// Closer to an obstacle's point than its clearance
    /// ([`DeclaredTask::obstacle_clearances`]) at some time step: the
    /// obstacle's objective then fails its `success_max`.
    fn through_obstacle(&self, env: &[f64], traj: &[f64]) -> bool {
        let d = self.dofs;
        self.obstacle_points(env).iter().any(|(o, c)| {
            let [a, b] = o.dofs;
            *c > 0.0
                && traj
                    .chunks_exact(d)
                    .any(|q| (q[a] - o.point[0]).hypot(q[b] - o.point[1]) < *c)
        })
    }
}

/// The clearance a `clearance` objective with `success_max` asks for (see
/// [`DeclaredTask::obstacle_clearances`]).
fn clearance_of(o: &Objective, success_max: Option<f64>) -> f64 {
    match (&o.kind, success_max) {
        (Kind::Clearance { .. }, Some(max)) if o.add.is_empty() && max < 0.0 => -max,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARTICLE: &str = r#"
dofs = 2
dof_names = ["x", "y"]
steps = 200
basis = 10
beta = 20.0
samples = 100
max_iterations = 200
relevance_samples = 100
alpha = 1e-3

[environment]
names = ["xc", "yc", "xg", "yg"]
low = [2.0, 1.0, "xc + 1.5", 0.0]
high = [8.0, 9.0, 10.0, 10.0]

[[objective]]
kind = "start"
point = [0.5, 5.0]
success_max = 0.1

[[objective]]
kind = "walls"
env = ["xc", "yc", "xg", "yg"]
success_max = 0.0

[[objective]]
kind = "end"
point = ["xg", "yg"]
success_max = 0.1
"#;

    #[test]
    fn the_particle_task_as_a_file_matches_the_built_in_one() {
        use crate::tasks::particle::ParticleTask;
        let t = DeclaredTask::parse(PARTICLE, Path::new("particle.toml")).unwrap();
        let b = ParticleTask::default();
        assert_eq!(t.env_dim(), 4);
        assert_eq!(t.shape(), b.shape());
        assert_eq!(t.name(), "particle");
        let (ft, fb) = (t.fit_config(), b.fit_config());
        assert_eq!(ft.validate().unwrap(), fb.validate().unwrap());
        assert_eq!((ft.ridge, ft.steps), (fb.ridge, fb.steps));
        assert_eq!(t.optim_config(), b.optim_config());
        // Same draws, same environments.
        for i in 0..50 {
            let mut r1 = crate::rng::stream(1, "env", i);
            let mut r2 = crate::rng::stream(1, "env", i);
            let e = t.sample_env(&mut r1);
            assert_eq!(e, b.sample_env(&mut r2));
            assert_eq!(t.objectives(&e).unwrap(), b.objectives(&e).unwrap());
        }
        // Same success test.
        let env = [5.0, 5.0, 8.0, 2.0];
        let traj: Vec<f64> = (0..200)
            .flat_map(|k| {
                let z = k as f64 / 199.0;
                // start (0.5, 5) -> hole (5, 5) -> goal (8, 2)
                if z < 0.5 {
                    [0.5 + 9.0 * z, 5.0]
                } else {
                    [5.0 + 6.0 * (z - 0.5), 5.0 - 6.0 * (z - 0.5)]
                }
            })
            .collect();
        let mt = t.metrics(&env, &traj);
        let mb = b.metrics(&env, &traj);
        assert_eq!(t.solved(&mt), b.solved(&mb));
        assert_eq!(mt.start_error, mb.start_error);
        assert_eq!(mt.end_error, mb.end_error);
        assert_eq!(mt.clearance, mb.clearance);
        assert_eq!(mt.values.len(), 3);
        assert_eq!(t.value_names(), ["start", "walls", "end"]);
    }

    #[test]
    fn cov_full_matches_the_particle_task_with_a_full_covariance() {
        use crate::optimizer::CovChoice;
        use crate::tasks::particle::ParticleTask;
        let text = format!("cov = \"full\"\n{PARTICLE}");
        let t = DeclaredTask::parse(&text, Path::new("particle.toml")).unwrap();
        assert!(t.optim_config().full_covariance);
        let b = ParticleTask {
            cov: CovChoice::Full,
            ..ParticleTask::default()
        };
        assert_eq!(t.optim_config(), b.optim_config());
        // The default stays diagonal, and a bad value names the line.
        let d = DeclaredTask::parse(PARTICLE, Path::new("particle.toml")).unwrap();
        assert!(!d.optim_config().full_covariance);
        let e = DeclaredTask::parse(&format!("cov = \"dense\"\n{PARTICLE}"), Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p.toml") && e.contains("line 1") && e.contains("dense"),
            "{e}"
        );
    }

    #[test]
    fn dependent_bounds_and_names() {
        let text = PARTICLE
            .replace(
                r#"names = ["xc", "yc", "xg", "yg"]
low = [2.0, 1.0, "xc + 1.5", 0.0]
high = [8.0, 9.0, 10.0, 10.0]"#,
                r#"names = ["xs", "ys", "xc", "yc", "xg", "yg"]
low = [0.0, 0.0, 2.0, 1.0, "xc + 1.5", 0.0]
high = ["xc - 1.5", 10.0, 8.0, 9.0, 10.0, 10.0]"#,
            )
            .replace("point = [0.5, 5.0]", r#"point = ["xs", "ys"]"#)
            .replace(
                r#"env = ["xc", "yc", "xg", "yg"]"#,
                r#"env = ["xc", "yc", 0, 0]"#,
            );
        let t = DeclaredTask::parse(&text, Path::new("free.toml")).unwrap();
        assert_eq!(t.order, vec![1, 2, 0, 3, 4, 5]);
        for i in 0..2000 {
            let e = t.sample_env(&mut crate::rng::stream(0, "env", i));
            assert!(e[0] >= 0.0 && e[0] <= e[2] - 1.5, "{e:?}");
            assert!(e[4] >= e[2] + 1.5 && e[4] <= 10.0, "{e:?}");
            let objs = t.objectives(&e).unwrap();
            assert_eq!(
                objs[0].kind,
                Kind::Start {
                    point: vec![e[0], e[1]]
                }
            );
        }
        assert_eq!(t.env_ranges()[0], [0.0, 6.5]);
    }

    #[test]
    fn errors_name_the_field() {
        let bad = |from: &str, to: &str| -> String {
            let text = PARTICLE.replacen(from, to, 1);
            assert_ne!(text, PARTICLE, "{from:?} not found");
            DeclaredTask::parse(&text, Path::new("t.toml"))
                .unwrap_err()
                .to_string()
        };
        let e = bad(r#"point = ["xg", "yg"]"#, r#"point = ["xg", "zg"]"#);
        assert!(
            e.contains("objective[2].point[1]")
                && e.contains("zg")
                && e.contains("known: xc, yc, xg, yg"),
            "{e}"
        );
        let e = bad(r#""xc + 1.5""#, r#""xc * 1.5""#);
        assert!(e.contains("environment.low[2]"), "{e}");
        let e = bad(r#""xc + 1.5""#, r#""xq + 1.5""#);
        assert!(e.contains("environment.low[2]") && e.contains("xq"), "{e}");
        let e = bad(
            "high = [8.0, 9.0, 10.0, 10.0]",
            "high = [8.0, 9.0, 9.0, 10.0]",
        );
        assert!(e.contains("environment.low[2]") && e.contains("9.5"), "{e}");
        let e = bad(
            "high = [8.0, 9.0, 10.0, 10.0]",
            r#"high = ["yc", "xc", 10.0, 10.0]"#,
        );
        assert!(e.contains("circle"), "{e}");
        let e = bad("high = [8.0, 9.0, 10.0, 10.0]", "high = [8.0, 9.0, 10.0]");
        assert!(
            e.contains("environment.high") && e.contains("3 bounds for 4"),
            "{e}"
        );
        let e = bad(
            r#"names = ["xc", "yc", "xg", "yg"]"#,
            r#"names = ["xc", "yc", "xc", "yg"]"#,
        );
        assert!(
            e.contains("environment.names[2]") && e.contains("twice"),
            "{e}"
        );
        let e = bad(
            "success_max = 0.1\n\n[[objective]]\nkind = \"walls\"",
            "success_max = \"a\"\n\n[[objective]]\nkind = \"walls\"",
        );
        assert!(e.contains("objective[0].success_max"), "{e}");
        let e = bad("kind = \"end\"", "kind = \"finish\"");
        assert!(
            e.contains("objective[2].kind") && e.contains("finish"),
            "{e}"
        );
        let e = bad("point = [0.5, 5.0]", "point = [0.5, 5.0, 1.0]");
        assert!(
            e.contains("objective[0].point") && e.contains("expected 2"),
            "{e}"
        );
        let e = bad("dofs = 2", "dofs = 2\nbogus = 1");
        assert!(e.contains("line") && e.contains("bogus"), "{e}");
        let e = bad("beta = 20.0", "beta = -1.0");
        assert!(e.contains("field \"beta\""), "{e}");
        let only = PARTICLE
            .replace("success_max = 0.1\n", "")
            .replace("success_max = 0.0\n", "");
        let e = DeclaredTask::parse(&only, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("success_max"), "{e}");
        let t = DeclaredTask::parse(PARTICLE, Path::new("t.toml")).unwrap();
        let e = t.objectives(&[1.0, 2.0]).unwrap_err().to_string();
        assert!(e.contains("needs 4 values") && e.contains("got 2"), "{e}");
    }
}
