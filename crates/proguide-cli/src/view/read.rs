//! Reading the files `proguide plot` draws: each recognised by its
//! `format` field or its shape, loaded into plain data, with one error
//! naming the file (and the field or line) when it is not one of them.

use crate::plot::files::{self, plan::PlanFig, relevance::RelevanceFig};
use anyhow::{anyhow, bail, Context, Result};
use proguide::io::{self, DemoSet};
use proguide::mapping::MappingModel;
use proguide::ProMp;
use serde_json::Value;
use std::path::Path;

/// What `proguide plot` draws, for the error of an unknown file.
pub const KNOWN: &str = "expected a ProMP (fit, condition, query), a trajectory CSV (sample), \
an optimize result, a relevance JSON, a mapping model (train), a modes file (query --all-modes) \
or a plan CSV";

/// A file `proguide plot` knows, loaded.
pub enum Loaded {
    /// A ProMP and its reference orientation (a pose ProMP).
    Promp {
        p: ProMp,
        pose: Option<[f64; 4]>,
    },
    Samples(DemoSet),
    Optimize(OptimizeData),
    Relevance(RelevanceFig),
    Model(Box<MappingModel>),
    Modes(files::model::Modes),
    Plan(PlanFig),
}

/// An optimize result's content.
pub struct OptimizeData {
    /// The start distribution, if recorded.
    pub start: Option<ProMp>,
    /// The optimized distribution.
    pub result: ProMp,
    /// A 6-D pose ProMP.
    pub pose: bool,
    /// The algorithm's name.
    pub algo: String,
    /// Iterations run.
    pub iterations: usize,
    /// Why it stopped.
    pub stopped: String,
    /// Every objective's trace.
    pub traces: Vec<files::optimize::Trace>,
}

impl Loaded {
    pub fn kind(&self) -> &'static str {
        match self {
            Loaded::Promp { .. } => "a ProMP",
            Loaded::Samples(_) => "a trajectory CSV",
            Loaded::Optimize(_) => "an optimize result",
            Loaded::Relevance(_) => "a relevance JSON",
            Loaded::Model(_) => "a mapping model",
            Loaded::Modes(_) => "a modes file",
            Loaded::Plan(_) => "a plan CSV",
        }
    }
}

pub fn unknown(path: &Path) -> anyhow::Error {
    anyhow!(
        "{}: not a file proguide plot knows ({KNOWN})",
        path.display()
    )
}

/// Read a file and recognise it by its `format` field or its shape.
pub fn load(path: &Path) -> Result<Loaded> {
    let bytes = io::read_bytes(path)?;
    let body = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
    let first = body.iter().find(|b| !b.is_ascii_whitespace()).copied();
    if first == Some(b'{') {
        let text = io::text::utf8(body, path)?;
        let v = io::parse_json(text, path)?;
        return load_json(path, text, &v);
    }
    let head: String = String::from_utf8_lossy(&body[..body.len().min(256)])
        .lines()
        .next()
        .unwrap_or_default()
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect::<String>()
        .to_ascii_lowercase();
    if head.starts_with("demo,t,") {
        return Ok(Loaded::Samples(io::parse_demos_csv_bytes(&bytes, path)?));
    }
    if head.starts_with("t,q1,") {
        return Ok(Loaded::Plan(parse_plan(path, io::text::utf8(body, path)?)?));
    }
    Err(unknown(path))
}

fn load_json(path: &Path, text: &str, v: &Value) -> Result<Loaded> {
    let format = v.get("format").and_then(Value::as_str);
    match format {
        Some(io::PROMP_FORMAT) => {
            let p = io::promp_from_json(v, path)?;
            let pose = io::orientation_ref_from_json(v, path)?;
            return Ok(Loaded::Promp { p, pose });
        }
        Some(f) if f.starts_with("proguide.mapping.") => {
            return Ok(Loaded::Model(Box::new(MappingModel::from_json(
                text, path,
            )?)));
        }
        Some("proguide.modes.v1") => return Ok(Loaded::Modes(parse_modes(path, v)?)),
        Some(other) => bail!(
            "{}: format \"{other}\" is not a file proguide plot knows ({KNOWN})",
            path.display()
        ),
        None => {}
    }
    if v.get("promp").is_some() && v.get("trace").is_some() {
        return Ok(Loaded::Optimize(parse_result(path, v)?));
    }
    if v.get("objectives").is_some() && v.get("relevance").is_some() {
        return Ok(Loaded::Relevance(parse_relevance(path, v)?));
    }
    Err(unknown(path))
}

/// A field's error naming the file and the field.
fn field(path: &Path, at: &str, what: &str) -> anyhow::Error {
    anyhow!("{}: field \"{at}\": {what}", path.display())
}

fn numbers(path: &Path, at: &str, v: &Value) -> Result<Vec<f64>> {
    let a = v
        .as_array()
        .ok_or_else(|| field(path, at, "expected an array of numbers"))?;
    a.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| field(path, &format!("{at}[{i}]"), "expected a finite number"))
        })
        .collect()
}

fn parse_relevance(path: &Path, v: &Value) -> Result<RelevanceFig> {
    let objectives: Vec<String> = v["objectives"]
        .as_array()
        .ok_or_else(|| field(path, "objectives", "expected an array of names"))?
        .iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_str()
                .map(String::from)
                .ok_or_else(|| field(path, &format!("objectives[{i}]"), "expected a name"))
        })
        .collect::<Result<_>>()?;
    let rows = v["relevance"]
        .as_array()
        .ok_or_else(|| field(path, "relevance", "expected one array per objective"))?;
    if rows.len() != objectives.len() || rows.is_empty() {
        return Err(field(
            path,
            "relevance",
            &format!(
                "{} arrays for {} objectives (expected one per objective, at least one)",
                rows.len(),
                objectives.len()
            ),
        ));
    }
    let relevance = rows
        .iter()
        .enumerate()
        .map(|(k, r)| numbers(path, &format!("relevance[{k}]"), r))
        .collect::<Result<Vec<_>>>()?;
    if relevance
        .iter()
        .any(|r| r.len() != relevance[0].len() || r.is_empty())
    {
        return Err(field(
            path,
            "relevance",
            "every objective needs the same number (at least 1) of weights",
        ));
    }
    Ok(RelevanceFig {
        name: files::file_name(path),
        objectives,
        relevance,
        samples: v.get("samples").and_then(Value::as_u64),
    })
}

fn parse_result(path: &Path, v: &Value) -> Result<OptimizeData> {
    let result = io::promp_from_json(&v["promp"], path)
        .with_context(|| format!("{}: field \"promp\"", path.display()))?;
    let start = match v.get("start") {
        Some(s) => Some(
            io::promp_from_json(s, path)
                .with_context(|| format!("{}: field \"start\"", path.display()))?,
        ),
        None => None,
    };
    let pose = v["promp"].get("orientation_ref").is_some() && result.dofs() == 6;
    let trace = v["trace"]
        .as_array()
        .ok_or_else(|| field(path, "trace", "expected an array"))?;
    let mut names: Vec<String> = Vec::new();
    if let Some(o) = trace.first().and_then(|r| r["objectives"].as_object()) {
        names.extend(o.keys().cloned());
    }
    let traces = names
        .into_iter()
        .map(|n| {
            let get = |key: &str| -> Result<Vec<f64>> {
                trace
                    .iter()
                    .enumerate()
                    .map(|(i, r)| {
                        r[key][&n].as_f64().ok_or_else(|| {
                            field(path, &format!("trace[{i}].{key}.{n}"), "expected a number")
                        })
                    })
                    .collect()
            };
            Ok(files::optimize::Trace {
                sampled: get("objectives")?,
                on_mean: get("mean_trajectory_objectives")?,
                name: n,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(OptimizeData {
        start,
        result,
        pose,
        algo: v["algo"].as_str().unwrap_or("?").to_string(),
        iterations: v["iterations"].as_u64().unwrap_or(trace.len() as u64) as usize,
        stopped: v["stopped"].as_str().unwrap_or("?").to_string(),
        traces,
    })
}

fn parse_modes(path: &Path, v: &Value) -> Result<files::model::Modes> {
    let env = numbers(path, "env", &v["env"])?;
    let modes = v["modes"]
        .as_array()
        .filter(|m| !m.is_empty())
        .ok_or_else(|| field(path, "modes", "expected a non-empty array"))?;
    let alternatives = modes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let promp = io::promp_from_json(&m["promp"], path)
                .with_context(|| format!("{}: field \"modes[{i}].promp\"", path.display()))?;
            Ok(files::model::Alternative {
                name: m["name"].as_str().unwrap_or("?").to_string(),
                solved: m["solved"].as_bool(),
                cost: m["cost"].as_f64().unwrap_or(f64::NAN),
                promp,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if alternatives
        .iter()
        .any(|a| a.promp.dofs() != alternatives[0].promp.dofs())
    {
        return Err(field(path, "modes", "the modes' ProMPs differ in DoFs"));
    }
    Ok(files::model::Modes {
        env,
        alternatives,
        scene: Default::default(),
    })
}

/// A plan CSV: `t, q1..qn, qd1..qdn, qdd1..qddn`.
fn parse_plan(path: &Path, text: &str) -> Result<PlanFig> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| unknown(path))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let n = (cols.len() - 1) / 3;
    let expected: Vec<String> = std::iter::once("t".to_string())
        .chain(
            ["q", "qd", "qdd"]
                .iter()
                .flat_map(|p| (1..=n).map(move |j| format!("{p}{j}"))),
        )
        .collect();
    if n == 0 || cols.len() != 3 * n + 1 || cols != expected {
        bail!(
            "{}: line 1: a plan CSV's header is t,q1..qn,qd1..qdn,qdd1..qddn, got {header:?}",
            path.display()
        );
    }
    let mut t = Vec::new();
    let mut q = vec![Vec::new(); n];
    let mut qd = vec![Vec::new(); n];
    let mut qdd = vec![Vec::new(); n];
    for (i, line) in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<Vec<_>>>()
            .filter(|v| v.len() == cols.len())
            .ok_or_else(|| {
                anyhow!(
                    "{}: line {}: expected {} finite numbers",
                    path.display(),
                    i + 1,
                    cols.len()
                )
            })?;
        t.push(v[0]);
        for j in 0..n {
            q[j].push(v[1 + j]);
            qd[j].push(v[1 + n + j]);
            qdd[j].push(v[1 + 2 * n + j]);
        }
    }
    if t.len() < 2 {
        bail!("{}: a plan needs at least 2 rows", path.display());
    }
    Ok(PlanFig {
        name: files::file_name(path),
        t,
        q,
        qd,
        qdd,
        limits: None,
    })
}
