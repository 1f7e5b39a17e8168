//! The mapping model file (docs/formats.md, a contract) and its `.npz` export.
//!
//! A model with one mode and no obstacles (the paper's single GP) is
//! written as `proguide.mapping.v1`; a multimodal one as
//! `proguide.mapping.v2`, which carries the task's obstacle names and, per
//! mode, its kernel `alpha` and its entries. Both are read.

use super::{GpConfig, Mapping, ModalMapping, Mode};
use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

/// The `format` string of a single-GP mapping model file.
pub const MAPPING_FORMAT: &str = "proguide.mapping.v1";
/// The `format` string of a multimodal mapping model file.
pub const MAPPING_FORMAT_V2: &str = "proguide.mapping.v2";

/// The shape of the ProMPs a mapping produces: the ProMP JSON (docs/formats.md)
/// without `mean`/`cov`. Weights are DoF-major, `W = dofs * basis.n`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PrompShape {
    /// Number of degrees of freedom `D`.
    pub dofs: usize,
    /// Optional DoF names (empty or `dofs` long).
    #[serde(default)]
    pub dof_names: Vec<String>,
    /// The basis functions (`N = basis.n` per DoF).
    pub basis: Basis,
    /// Number of time steps `T` of a trajectory.
    pub steps: usize,
}

impl crate::promp::FitConfig {
    /// The shape of the task's ProMPs: one DoF per name, this basis (two
    /// basis functions of the default width if the settings are invalid,
    /// which [`FitConfig::check`](crate::promp::FitConfig::check) reports), `steps` time steps.
    pub fn shape(&self, dof_names: Vec<String>) -> PrompShape {
        PrompShape {
            dofs: dof_names.len(),
            dof_names,
            basis: self
                .basis_functions()
                .unwrap_or_else(|_| crate::basis::Basis::new(2, None).expect("2 basis functions")),
            steps: self.steps,
        }
    }
}

impl PrompShape {
    /// Number of weights `D * N`.
    pub fn weights(&self) -> usize {
        self.dofs * self.basis.n
    }

    /// The DoF names (`x0, x1, ...` when none are recorded).
    pub fn names(&self) -> Vec<String> {
        if self.dof_names.len() == self.dofs {
            self.dof_names.clone()
        } else {
            crate::promp::default_dof_names(self.dofs)
        }
    }

    /// A ProMP of this shape with weight means `mean` and the diagonal
    /// variances `var` (a GP inference, Eqs. 6–7).
    pub fn promp(&self, mean: Vec<f64>, var: Vec<f64>) -> Result<crate::promp::ProMp> {
        crate::promp::ProMp::new(
            self.basis.clone(),
            self.steps,
            self.names(),
            crate::gaussian::Gaussian::new(mean, crate::gaussian::Covariance::Diag(var))?,
        )
    }

    /// Check `dofs >= 1`, the sizes against [`crate::limits`], the names, the
    /// basis (activations finite at every step) and `steps >= 2`; field
    /// names are prefixed with `promp.`.
    pub fn validate(&self) -> Result<()> {
        if self.dofs == 0 {
            return Err(Error::invalid("promp.dofs", "need at least one DoF"));
        }
        if self.steps < 2 {
            return Err(Error::invalid(
                "promp.steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        let prefixed = |e: Error| match e {
            Error::Invalid { field, message } => Error::invalid(format!("promp.{field}"), message),
            other => other,
        };
        crate::limits::check_promp_shape(self.dofs, self.basis.n, self.steps, false)
            .map_err(prefixed)?;
        if !self.dof_names.is_empty() && self.dof_names.len() != self.dofs {
            return Err(Error::invalid(
                "promp.dof_names",
                format!("{} names for {} DoFs", self.dof_names.len(), self.dofs),
            ));
        }
        self.basis.validate().map_err(prefixed)?;
        self.basis.check_design(self.steps).map_err(prefixed)?;
        Ok(())
    }
}

/// What a mapping was trained for (the optional `"task"` object of a model
/// file): the task's name, its environment layout and the names and
/// sampling ranges of the environment vector's entries. Readers that do
/// not know it ignore it; `query` uses it in its messages.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskInfo {
    /// Task name, e.g. `"particle"`.
    pub name: String,
    /// Layout of the environment vector, e.g. `"fixed"` or `"free"` (start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
    /// Names of the environment vector's entries, in order.
    pub env_names: Vec<String>,
    /// Sampling range `[lo, hi]` of each entry.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub env_ranges: Vec<[f64; 2]>,
    /// The task file's text, for a task declared in a file: `query` and
    /// `plan` rebuild the task from it to score the modes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

impl TaskInfo {
    /// Check the names and ranges against the environment dimension `e`.
    pub fn validate(&self, e: usize) -> Result<()> {
        if self.env_names.len() != e {
            return Err(Error::invalid(
                "task.env_names",
                format!(
                    "{} names for environments of {e} values",
                    self.env_names.len()
                ),
            ));
        }
        if !self.env_ranges.is_empty() && self.env_ranges.len() != e {
            return Err(Error::invalid(
                "task.env_ranges",
                format!(
                    "{} ranges for environments of {e} values",
                    self.env_ranges.len()
                ),
            ));
        }
        if let Some(i) = self
            .env_ranges
            .iter()
            .position(|r| !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]))
        {
            return Err(Error::invalid(
                format!("task.env_ranges[{i}]"),
                format!("must be finite with lo <= hi, got {:?}", self.env_ranges[i]),
            ));
        }
        Ok(())
    }
}

/// A mapping together with the shape of the ProMPs it produces: the content
/// of a `proguide.mapping.v1` or `.v2` file (docs/formats.md). The GP state
/// is rebuilt from the data when loaded.
#[derive(Clone, Debug)]
pub struct MappingModel {
    /// The ProMP shape (basis, DoFs, steps).
    pub shape: PrompShape,
    /// The GP mapping, one GP per mode.
    pub mapping: ModalMapping,
    /// What the mapping was trained for, if recorded.
    pub task: Option<TaskInfo>,
}

#[derive(Serialize)]
struct ModeOut<'a> {
    mode: Mode,
    name: String,
    alpha: f64,
    envs: &'a [Vec<f64>],
    means: &'a [Vec<f64>],
    vars: &'a [Vec<f64>],
}

#[derive(Serialize)]
struct ModelOutV2<'a> {
    format: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    task: Option<&'a TaskInfo>,
    alpha: f64,
    var_floor: f64,
    promp: &'a PrompShape,
    obstacles: &'a [String],
    modes: Vec<ModeOut<'a>>,
}

#[derive(Serialize)]
struct ModelOut<'a> {
    format: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    task: Option<&'a TaskInfo>,
    alpha: f64,
    var_floor: f64,
    promp: &'a PrompShape,
    envs: &'a [Vec<f64>],
    means: &'a [Vec<f64>],
    vars: &'a [Vec<f64>],
}

fn type_name(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(s) => format!("string {s:?}"),
        Value::Array(_) => "an array".into(),
        Value::Object(_) => "an object".into(),
    }
}

fn field_err(path: &Path, field: &str, msg: impl Into<String>) -> Error {
    Error::parse(path, format!("field \"{field}\""), msg)
}

fn number(path: &Path, field: &str, v: &Value) -> Result<f64> {
    let x = v.as_f64().ok_or_else(|| {
        field_err(
            path,
            field,
            format!("expected a number, found {}", type_name(v)),
        )
    })?;
    crate::limits::check_value(x).map_err(|m| field_err(path, field, m))?;
    Ok(x)
}

fn matrix(path: &Path, field: &str, v: Option<&Value>) -> Result<Vec<Vec<f64>>> {
    let v = v.ok_or_else(|| field_err(path, field, "missing"))?;
    let rows = v.as_array().ok_or_else(|| {
        field_err(
            path,
            field,
            format!(
                "expected an array of arrays of numbers, found {}",
                type_name(v)
            ),
        )
    })?;
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let row = row.as_array().ok_or_else(|| {
                field_err(
                    path,
                    field,
                    format!(
                        "row {i}: expected an array of numbers, found {}",
                        type_name(row)
                    ),
                )
            })?;
            row.iter()
                .enumerate()
                .map(|(j, x)| {
                    let v = x.as_f64().ok_or_else(|| {
                        field_err(
                            path,
                            field,
                            format!(
                                "row {i}, column {j}: expected a number, found {}",
                                type_name(x)
                            ),
                        )
                    })?;
                    crate::limits::check_value(v)
                        .map_err(|m| field_err(path, field, format!("row {i}, column {j}: {m}")))?;
                    Ok(v)
                })
                .collect()
        })
        .collect()
}

impl MappingModel {
    /// Pair a mapping with its ProMP shape, checking the shape and that the
    /// mapping has `shape.dofs * shape.basis.n` weights.
    pub fn new(shape: PrompShape, mapping: ModalMapping) -> Result<MappingModel> {
        shape.validate()?;
        if mapping.weights() != shape.weights() {
            return Err(Error::invalid(
                "promp",
                format!(
                    "the mapping has {} weights, the ProMP shape {} (dofs * basis.n)",
                    mapping.weights(),
                    shape.weights()
                ),
            ));
        }
        Ok(MappingModel {
            shape,
            mapping,
            task: None,
        })
    }

    /// [`MappingModel::new`] for the paper's single GP.
    pub fn single(shape: PrompShape, mapping: Mapping) -> Result<MappingModel> {
        Self::new(shape, ModalMapping::single(mapping))
    }

    /// Whether the model is the paper's single GP (one mode, no obstacles):
    /// written as `proguide.mapping.v1`.
    pub fn is_single(&self) -> bool {
        self.mapping.obstacles().is_empty() && self.mapping.modes().len() == 1
    }

    /// The model as JSON (one line, then a newline): `proguide.mapping.v1`
    /// for a single GP, else `proguide.mapping.v2`. Numbers use the shortest
    /// representation that round-trips exactly.
    pub fn to_json(&self) -> String {
        let mut s = if let (true, Some(single)) = (self.is_single(), self.mapping.as_single()) {
            let c = single.config();
            let out = ModelOut {
                format: MAPPING_FORMAT,
                task: self.task.as_ref(),
                alpha: c.alpha,
                var_floor: c.var_floor,
                promp: &self.shape,
                envs: single.envs(),
                means: single.means(),
                vars: single.vars(),
            };
            serde_json::to_string(&out)
        } else {
            let c = self.mapping.config();
            let out = ModelOutV2 {
                format: MAPPING_FORMAT_V2,
                task: self.task.as_ref(),
                alpha: c.alpha,
                var_floor: c.var_floor,
                promp: &self.shape,
                obstacles: self.mapping.obstacles(),
                modes: self
                    .mapping
                    .modes()
                    .iter()
                    .map(|(m, g)| ModeOut {
                        mode: *m,
                        name: self.mapping.mode_name(*m),
                        alpha: g.config().alpha,
                        envs: g.envs(),
                        means: g.means(),
                        vars: g.vars(),
                    })
                    .collect(),
            };
            serde_json::to_string(&out)
        }
        .expect("model serialization cannot fail");
        s.push('\n');
        s
    }

    /// Parse and validate a model; `path` is only used in error messages,
    /// which name the offending field. `alpha` and `var_floor` default to
    /// [`GpConfig::default`] when absent; everything else is required.
    pub fn from_json(text: &str, path: &Path) -> Result<MappingModel> {
        let v: Value = crate::io::text::parse_json(text.trim_start_matches('\u{feff}'), path)?;
        let obj = v
            .as_object()
            .ok_or_else(|| Error::parse(path, "top level", "expected a JSON object"))?;
        let v2 = match obj.get("format") {
            Some(Value::String(s)) if s == MAPPING_FORMAT => false,
            Some(Value::String(s)) if s == MAPPING_FORMAT_V2 => true,
            Some(other) => {
                return Err(field_err(
                    path,
                    "format",
                    format!(
                        "expected \"{MAPPING_FORMAT}\" or \"{MAPPING_FORMAT_V2}\", found {}",
                        type_name(other)
                    ),
                ))
            }
            None => {
                return Err(field_err(
                    path,
                    "format",
                    format!("missing (expected \"{MAPPING_FORMAT}\" or \"{MAPPING_FORMAT_V2}\")"),
                ))
            }
        };
        let d = GpConfig::default();
        let alpha = match obj.get("alpha") {
            Some(x) => number(path, "alpha", x)?,
            None => d.alpha,
        };
        let var_floor = match obj.get("var_floor") {
            Some(x) => number(path, "var_floor", x)?,
            None => d.var_floor,
        };
        let config = GpConfig { alpha, var_floor };
        config.validate().map_err(|e| e.in_file(path))?;
        let shape: PrompShape = match obj.get("promp") {
            Some(p) => serde_json::from_value(p.clone())
                .map_err(|e| field_err(path, "promp", e.to_string()))?,
            None => return Err(field_err(path, "promp", "missing")),
        };
        shape.validate().map_err(|e| e.in_file(path))?;
        let w = shape.weights();
        // (prefix for field names, object holding envs/means/vars, mode, alpha)
        let mut groups: Vec<(String, &serde_json::Map<String, Value>, Mode, f64)> = Vec::new();
        let mut obstacles: Vec<String> = Vec::new();
        if v2 {
            obstacles = match obj.get("obstacles") {
                Some(o) => serde_json::from_value(o.clone())
                    .map_err(|e| field_err(path, "obstacles", e.to_string()))?,
                None => return Err(field_err(path, "obstacles", "missing")),
            };
            if obstacles.len() > super::MAX_OBSTACLES {
                return Err(field_err(
                    path,
                    "obstacles",
                    format!(
                        "{} obstacles, at most {}",
                        obstacles.len(),
                        super::MAX_OBSTACLES
                    ),
                ));
            }
            let modes = match obj.get("modes") {
                Some(Value::Array(a)) if !a.is_empty() => a,
                Some(Value::Array(_)) => {
                    return Err(field_err(path, "modes", "no modes (need at least one)"))
                }
                Some(other) => {
                    return Err(field_err(
                        path,
                        "modes",
                        format!("expected an array of modes, found {}", type_name(other)),
                    ))
                }
                None => return Err(field_err(path, "modes", "missing")),
            };
            let mut seen = std::collections::BTreeSet::new();
            for (k, m) in modes.iter().enumerate() {
                let at = format!("modes[{k}]");
                let o = m.as_object().ok_or_else(|| {
                    field_err(
                        path,
                        &at,
                        format!("expected an object, found {}", type_name(m)),
                    )
                })?;
                let mode = match o.get("mode").and_then(|x| x.as_u64()) {
                    Some(b) if b < (1u64 << obstacles.len()) => Mode(b as u32),
                    Some(b) => {
                        return Err(field_err(
                            path,
                            &format!("{at}.mode"),
                            format!(
                                "mode {b} does not exist with {} obstacle(s)",
                                obstacles.len()
                            ),
                        ))
                    }
                    None => {
                        return Err(field_err(
                            path,
                            &format!("{at}.mode"),
                            "missing or not a non-negative integer",
                        ))
                    }
                };
                if !seen.insert(mode) {
                    return Err(field_err(
                        path,
                        &format!("{at}.mode"),
                        format!("mode {} appears twice", mode.0),
                    ));
                }
                let a = match o.get("alpha") {
                    Some(x) => number(path, &format!("{at}.alpha"), x)?,
                    None => alpha,
                };
                GpConfig {
                    alpha: a,
                    var_floor,
                }
                .validate()
                .map_err(|e| field_err(path, &format!("{at}.alpha"), e.to_string()))?;
                groups.push((format!("{at}."), o, mode, a));
            }
        } else {
            groups.push((String::new(), obj, Mode::SINGLE, alpha));
        }
        let mut total = 0usize;
        let (mut envs, mut means, mut vars, mut labels, mut alphas) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (prefix, o, mode, a) in groups {
            for field in ["envs", "means", "vars"] {
                if let Some(n) = o.get(field).and_then(|r| r.as_array()).map(|r| r.len()) {
                    total += if field == "envs" { n } else { 0 };
                    crate::limits::check_size(
                        &format!("{prefix}{field}"),
                        n.max(total),
                        crate::limits::MAX_ENVIRONMENTS,
                        "MAX_ENVIRONMENTS",
                    )
                    .map_err(|e| e.in_file(path))?;
                }
            }
            let e_rows = matrix(path, &format!("{prefix}envs"), o.get("envs"))?;
            let m_rows = matrix(path, &format!("{prefix}means"), o.get("means"))?;
            let v_rows = matrix(path, &format!("{prefix}vars"), o.get("vars"))?;
            if e_rows.is_empty() {
                return Err(field_err(
                    path,
                    &format!("{prefix}envs"),
                    "no environments (need at least one)",
                ));
            }
            for (field, rows) in [("means", &m_rows), ("vars", &v_rows)] {
                if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != w) {
                    return Err(field_err(
                        path,
                        &format!("{prefix}{field}"),
                        format!(
                            "row {i} has {} values, expected promp.dofs * promp.basis.n = {w}",
                            r.len()
                        ),
                    ));
                }
            }
            for (field, rows) in [("means", &m_rows), ("vars", &v_rows)] {
                if rows.len() != e_rows.len() {
                    return Err(field_err(
                        path,
                        &format!("{prefix}{field}"),
                        format!("{} rows for {} environments", rows.len(), e_rows.len()),
                    ));
                }
            }
            if let Some(first) = envs.first().map(|e: &Vec<f64>| e.len()) {
                if let Some(i) = e_rows.iter().position(|e| e.len() != first) {
                    return Err(field_err(
                        path,
                        &format!("{prefix}envs"),
                        format!(
                            "row {i} has {} values, the other modes' environments {first}",
                            e_rows[i].len()
                        ),
                    ));
                }
            }
            labels.extend(std::iter::repeat_n(mode, e_rows.len()));
            alphas.push((mode, a));
            envs.extend(e_rows);
            means.extend(m_rows);
            vars.extend(v_rows);
        }
        let task: Option<TaskInfo> = match obj.get("task") {
            Some(t) => Some(
                serde_json::from_value(t.clone())
                    .map_err(|e| field_err(path, "task", e.to_string()))?,
            ),
            None => None,
        };
        if let Some(t) = &task {
            let e = envs[0].len();
            t.validate(e).map_err(|e| e.in_file(path))?;
        }
        let numerical = |e: Error| match e {
            Error::Numerical(msg) => Error::Numerical(format!("{}: {msg}", path.display())),
            Error::NotPositiveDefinite { matrix, detail } => Error::NotPositiveDefinite {
                matrix: format!("{}: {matrix}", path.display()),
                detail,
            },
            other => other.in_file(path),
        };
        let mapping = if v2 {
            let config_of = |m: Mode| GpConfig {
                alpha: alphas
                    .iter()
                    .find(|(x, _)| *x == m)
                    .map_or(alpha, |(_, a)| *a),
                var_floor,
            };
            ModalMapping::fit_per_mode(config_of, config, obstacles, envs, means, vars, labels)
                .map_err(numerical)?
        } else {
            ModalMapping::single(Mapping::fit(config, envs, means, vars).map_err(numerical)?)
        };
        Ok(MappingModel {
            shape,
            mapping,
            task,
        })
    }

    /// Write the model JSON atomically (docs/choices.md).
    pub fn save(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_json().as_bytes())
    }

    /// Read and validate a model file (see [`MappingModel::from_json`]).
    pub fn load(path: &Path) -> Result<MappingModel> {
        Self::from_bytes(&crate::io::text::read_bytes(path)?, path)
    }

    /// Parse and validate a model from the bytes of a file (UTF-8 checked
    /// with a position); `path` names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<MappingModel> {
        if let Some(kind) = crate::io::text::sniff(bytes) {
            return Err(Error::parse(
                path,
                "file",
                format!("this is {kind}, but a mapping model JSON file (\"{MAPPING_FORMAT}\") is expected"),
            ));
        }
        Self::from_json(crate::io::text::utf8(bytes, path)?, path)
    }

    /// Write the arrays `envs` (`M x E`), `means` (`M x W`) and `vars`
    /// (`M x W`, floored) as float64 to a NumPy `.npz` archive, atomically.
    /// The archive's members carry the ZIP format's earliest time stamp
    /// (1980-01-01 00:00) instead of the time of writing, so the same model
    /// gives the same file, byte for byte.
    pub fn save_npz(&self, path: &Path) -> Result<()> {
        use npyz::WriterBuilder;
        let member = || {
            npyz::zip::write::FileOptions::default()
                .last_modified_time(npyz::zip::DateTime::default())
        };
        let m = &self.mapping;
        let io = |e: std::io::Error| Error::io(path, e);
        let (mut envs, mut means, mut vars, mut modes) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (mode, e, mu, v) in m.entries() {
            envs.push(e);
            means.push(mu);
            vars.push(v);
            modes.push(i64::from(mode.0));
        }
        let mut cursor = std::io::Cursor::new(Vec::new());
        {
            let mut npz = npyz::npz::NpzWriter::new(&mut cursor);
            for (name, rows, cols) in [
                ("envs", &envs, m.env_dim()),
                ("means", &means, m.weights()),
                ("vars", &vars, m.weights()),
            ] {
                let mut wr = npz
                    .array::<f64>(name, member())
                    .map_err(io)?
                    .default_dtype()
                    .shape(&[rows.len() as u64, cols as u64])
                    .begin_nd()
                    .map_err(io)?;
                for r in rows.iter() {
                    wr.extend(r.iter().copied()).map_err(io)?;
                }
                wr.finish().map_err(io)?;
            }
            if !self.is_single() {
                let mut wr = npz
                    .array::<i64>("modes", member())
                    .map_err(io)?
                    .default_dtype()
                    .shape(&[modes.len() as u64])
                    .begin_nd()
                    .map_err(io)?;
                wr.extend(modes.iter().copied()).map_err(io)?;
                wr.finish().map_err(io)?;
            }
            npz.zip_writer().finish().map_err(|e| io(e.into()))?;
        }
        write_atomic(path, &cursor.into_inner())
    }
}
