//! The TOML file of a declared task ([`crate::tasks::declared`], whose
//! module documentation describes the keys): parsed with the line of every
//! syntax and type error, then validated into a
//! [`DeclaredTask`](crate::tasks::declared::DeclaredTask) with the field of
//! every other error. The PRO keys become the task's
//! [`ProSettings`](crate::settings::ProSettings), the fit keys its
//! [`FitConfig`](crate::promp::FitConfig).

use crate::error::{Error, Result};
use crate::io::task::line_of_offset;
use crate::mapping::{AlphaSetting, GpConfig};
use crate::objective::{Kind, ObjectiveSpec};
use crate::promp::FitConfig;
use crate::settings::ProSettings;
use crate::task::Task;
use crate::tasks::declared::{clearance_of, Bound, DeclaredTask, Slot, Subst, Template};
use serde::Deserialize;
use std::path::Path;

/// The keys of the file (before validation).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Raw {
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

/// Parse and validate task-file text; `path` names the file in errors
/// and its stem is the task's name when the file has no `name`. Syntax
/// and type errors give the line, validation errors the field.
pub(crate) fn parse_declared(text: &str, path: &Path) -> Result<DeclaredTask> {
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
    let mut task = from_raw(raw, &stem).map_err(|e| e.in_file(path))?;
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
    let d = FitConfig::default();
    let fit = FitConfig {
        steps: raw.steps,
        basis: raw.basis.unwrap_or(d.basis),
        width: raw.width,
        ridge: raw.ridge.unwrap_or(d.ridge),
        phase: raw.phase.unwrap_or_default(),
    };
    fit.check()?;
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
    let pro = ProSettings::from_keys(
        raw.beta,
        raw.samples,
        raw.max_iterations,
        raw.relevance_samples,
        raw.sigma_rel2,
        raw.z_rel,
        raw.epsilon,
        raw.cov,
    );
    pro.validate()?;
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
                format!("{n:?} is not a name (letters, digits and _, not starting with a digit)"),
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
        pro,
        fit,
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
