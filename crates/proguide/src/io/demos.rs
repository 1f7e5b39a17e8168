//! Demonstration files (SPEC §6.1, contract): CSV long format, the
//! environment-tagged JSON dataset, and NPY arrays.
//!
//! Every reader validates what it reads and reports problems as
//! [`Error::Parse`] naming the file and the line (CSV), the field (JSON, e.g.
//! `environments[3].demos[1][17]`) or the array element (NPY). Readers never
//! panic on malformed input.
//!
//! * **CSV**: header `demo,t,<dof names...>`; `demo` is an integer id, the
//!   rows of one demonstration are consecutive; `t` is any strictly increasing
//!   number within a demonstration (it only orders samples). Every
//!   demonstration needs at least 2 samples. Lines are 1-based, the header is
//!   line 1. Blank lines are skipped.
//! * **JSON dataset**: `{"dof_names": [..], "environments": [{"env": [..],
//!   "demos": [[[x, y], ...], ...]}, ...]}`. `dof_names` is optional (default
//!   `x0, x1, ...`, with the DoF count taken from the first point). Keys other
//!   than these are ignored, so writers may add metadata.
//! * **NPY**: a float64 (`<f8` or `>f8`) array of shape
//!   `(n_demos, n_steps, n_dofs)`, C or Fortran order; DoF names `x0, x1, ...`.

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::promp::{default_dof_names, Demo};
use serde_json::Value;
use std::path::Path;

/// Demonstrations that share DoF names (one task, no environment tags).
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSet {
    /// Names of the DoFs, one per column.
    pub dof_names: Vec<String>,
    /// The demonstrations, in file order.
    pub demos: Vec<Demo>,
}

/// Environment-tagged demonstrations (paper §4): for each environment its
/// vector `e_m` and its demonstrations.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvDemoSet {
    /// Names of the DoFs.
    pub dof_names: Vec<String>,
    /// `(environment vector, demonstrations)` per environment, in file order.
    pub envs: Vec<(Vec<f64>, Vec<Demo>)>,
}

impl EnvDemoSet {
    /// All demonstrations of all environments, flattened in file order.
    pub fn flatten(&self) -> DemoSet {
        DemoSet {
            dof_names: self.dof_names.clone(),
            demos: self
                .envs
                .iter()
                .flat_map(|(_, d)| d.iter().cloned())
                .collect(),
        }
    }
}

/// Read demonstrations, choosing the format by the file extension:
/// `.csv` (long format), `.json` (environment dataset; the demonstrations of
/// all environments are flattened) or `.npy`.
pub fn read_demos(path: &Path) -> Result<DemoSet> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "csv" => read_demos_csv(path),
        "json" => Ok(read_env_dataset(path)?.flatten()),
        "npy" => read_demos_npy(path),
        _ => Err(Error::parse(
            path,
            "file name",
            format!(
                "unknown demonstration format {:?}: expected a .csv, .json or .npy file",
                ext
            ),
        )),
    }
}

fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        Error::parse(
            path,
            "file",
            format!(
                "not valid UTF-8 text (byte {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

fn line_loc(line: u64) -> String {
    format!("line {line}")
}

/// Read the CSV long format (SPEC §6.1): header `demo,t,<dof names...>`.
pub fn read_demos_csv(path: &Path) -> Result<DemoSet> {
    let text = read_text(path)?;
    parse_demos_csv(&text, path)
}

/// Parse CSV long-format text; `path` only names the file in errors.
pub fn parse_demos_csv(text: &str, path: &Path) -> Result<DemoSet> {
    // Spreadsheet programs often start UTF-8 files with a byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let csv_err = |e: csv::Error| {
        let line = e.position().map(|p| p.line()).unwrap_or(1);
        Error::parse(path, line_loc(line), format!("malformed CSV: {e}"))
    };
    let header = match records.next() {
        None => {
            return Err(Error::parse(
                path,
                "line 1",
                "empty file: expected a header `demo,t,<dof names...>`",
            ))
        }
        Some(r) => r.map_err(csv_err)?,
    };
    let hline = header.position().map(|p| p.line()).unwrap_or(1);
    let names: Vec<&str> = header.iter().collect();
    if names.len() < 2
        || !names[0].eq_ignore_ascii_case("demo")
        || !names[1].eq_ignore_ascii_case("t")
    {
        return Err(Error::parse(
            path,
            line_loc(hline),
            format!(
                "the header must start with `demo,t`, followed by one column per DoF; got `{}`",
                names.join(",")
            ),
        ));
    }
    if names.len() < 3 {
        return Err(Error::parse(
            path,
            line_loc(hline),
            "the header has no DoF columns after `demo,t`",
        ));
    }
    let dof_names: Vec<String> = names[2..].iter().map(|s| s.to_string()).collect();
    for (i, n) in dof_names.iter().enumerate() {
        if n.is_empty() {
            return Err(Error::parse(
                path,
                line_loc(hline),
                format!("DoF column {} (column {}) has an empty name", i, i + 3),
            ));
        }
        if dof_names[..i].contains(n) {
            return Err(Error::parse(
                path,
                line_loc(hline),
                format!("DoF name {n:?} appears twice in the header"),
            ));
        }
    }
    let d = dof_names.len();
    let fields = d + 2;

    struct Current {
        id: i64,
        first_line: u64,
        last_t: f64,
        points: Vec<f64>,
    }
    let mut demos: Vec<Demo> = Vec::new();
    let mut seen: Vec<(i64, u64)> = Vec::new(); // finished demo ids and their first line
    let mut cur: Option<Current> = None;
    let finish = |c: Current, demos: &mut Vec<Demo>, seen: &mut Vec<(i64, u64)>| -> Result<()> {
        let n = c.points.len() / d;
        if n < 2 {
            return Err(Error::parse(
                path,
                line_loc(c.first_line),
                format!(
                    "demo {} has {n} sample; a demonstration needs at least 2 samples",
                    c.id
                ),
            ));
        }
        seen.push((c.id, c.first_line));
        demos.push(Demo {
            dofs: d,
            points: c.points,
        });
        Ok(())
    };
    let mut row = vec![0.0; d];
    for rec in records {
        let rec = rec.map_err(csv_err)?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        if rec.len() == 1 && rec.get(0).is_some_and(|s| s.is_empty()) {
            continue; // a blank (whitespace-only) line
        }
        if rec.len() != fields {
            return Err(Error::parse(
                path,
                line_loc(line),
                format!(
                    "expected {fields} fields (demo, t and {d} DoF values), got {}",
                    rec.len()
                ),
            ));
        }
        let id_text = &rec[0];
        let id: i64 = id_text.parse().map_err(|_| {
            Error::parse(
                path,
                line_loc(line),
                format!("column `demo`: {id_text:?} is not an integer demo id"),
            )
        })?;
        let number = |k: usize, col: &str| -> Result<f64> {
            let s = &rec[k];
            let v: f64 = s.parse().map_err(|_| {
                Error::parse(
                    path,
                    line_loc(line),
                    format!("column `{col}`: {s:?} is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::parse(
                    path,
                    line_loc(line),
                    format!("column `{col}`: value {s:?} is not finite (NaN and infinity are not allowed)"),
                ));
            }
            Ok(v)
        };
        let t = number(1, "t")?;
        for k in 0..d {
            row[k] = number(k + 2, &dof_names[k])?;
        }
        match &mut cur {
            Some(c) if c.id == id => {
                if t <= c.last_t {
                    return Err(Error::parse(
                        path,
                        line_loc(line),
                        format!(
                            "column `t`: {t} does not increase within demo {id} (previous sample has t = {}); rows of a demo must be in time order",
                            c.last_t
                        ),
                    ));
                }
                c.last_t = t;
                c.points.extend_from_slice(&row);
            }
            _ => {
                if let Some(c) = cur.take() {
                    finish(c, &mut demos, &mut seen)?;
                }
                if let Some(&(_, first)) = seen.iter().find(|(s, _)| *s == id) {
                    return Err(Error::parse(
                        path,
                        line_loc(line),
                        format!(
                            "demo {id} reappears after other demos (it started at line {first}); the rows of one demo must be consecutive"
                        ),
                    ));
                }
                cur = Some(Current {
                    id,
                    first_line: line,
                    last_t: t,
                    points: row.clone(),
                });
            }
        }
    }
    match cur.take() {
        Some(c) => finish(c, &mut demos, &mut seen)?,
        None => {
            return Err(Error::parse(
                path,
                line_loc(hline + 1),
                "no data rows after the header: the file has no demonstrations",
            ))
        }
    }
    Ok(DemoSet { dof_names, demos })
}

fn check_set(field: &str, dof_names: &[String], demos: &[Demo]) -> Result<()> {
    let d = dof_names.len();
    if d == 0 {
        return Err(Error::invalid(format!("{field}dof_names"), "no DoF names"));
    }
    for (i, demo) in demos.iter().enumerate() {
        if demo.dofs != d || demo.points.len() % d != 0 {
            return Err(Error::invalid(
                format!("{field}demos[{i}]"),
                format!(
                    "has {} DoFs ({} values), expected {d} (one per DoF name)",
                    demo.dofs,
                    demo.points.len()
                ),
            ));
        }
        if let Some(k) = demo.points.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("{field}demos[{i}][{}]", k / d),
                format!("value {} is not finite", demo.points[k]),
            ));
        }
    }
    Ok(())
}

/// Write the CSV long format (atomically): header `demo,t,<dof names>`, demo
/// ids `0, 1, ...`, `t` = the sample index, values with Rust's shortest
/// round-trip formatting (reading the file back gives the same `f64`s).
pub fn write_demos_csv(path: &Path, set: &DemoSet) -> Result<()> {
    check_set("", &set.dof_names, &set.demos).map_err(|e| e.in_file(path))?;
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let csv_err = |e: csv::Error| Error::parse(path, "writing", e.to_string());
    let mut header = vec!["demo".to_string(), "t".to_string()];
    header.extend(set.dof_names.iter().cloned());
    w.write_record(&header).map_err(csv_err)?;
    let d = set.dof_names.len();
    let mut rec: Vec<String> = Vec::with_capacity(d + 2);
    for (i, demo) in set.demos.iter().enumerate() {
        for (t, p) in demo.points.chunks_exact(d).enumerate() {
            rec.clear();
            rec.push(i.to_string());
            rec.push(t.to_string());
            rec.extend(p.iter().map(|v| format!("{v}")));
            w.write_record(&rec).map_err(csv_err)?;
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::parse(path, "writing", e.to_string()))?;
    write_atomic(path, &bytes)
}

// ---------------------------------------------------------------------------
// JSON dataset

fn json_err(path: &Path, e: serde_json::Error) -> Error {
    Error::parse(
        path,
        format!("line {}, column {}", e.line(), e.column()),
        format!("malformed JSON: {e}"),
    )
}

fn field_loc(field: &str) -> String {
    format!("field \"{field}\"")
}

fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn as_array<'a>(path: &Path, v: &'a Value, field: &str) -> Result<&'a Vec<Value>> {
    v.as_array().ok_or_else(|| {
        Error::parse(
            path,
            field_loc(field),
            format!("expected an array, got {}", kind_of(v)),
        )
    })
}

fn as_number(path: &Path, v: &Value, field: &str) -> Result<f64> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(Error::parse(
            path,
            field_loc(field),
            format!(
                "expected a finite number, got {}{}",
                kind_of(v),
                if v.is_null() {
                    " (NaN and infinity are written as null and are not allowed)"
                } else {
                    ""
                }
            ),
        )),
    }
}

/// An array of finite numbers at `field`.
pub(crate) fn number_array(path: &Path, v: &Value, field: &str) -> Result<Vec<f64>> {
    as_array(path, v, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| as_number(path, x, &format!("{field}[{i}]")))
        .collect()
}

/// Read the environment-tagged JSON dataset (SPEC §6.1).
pub fn read_env_dataset(path: &Path) -> Result<EnvDemoSet> {
    let text = read_text(path)?;
    let v: Value = serde_json::from_str(&text).map_err(|e| json_err(path, e))?;
    env_dataset_from_json(&v, path)
}

/// Decode an environment dataset from a parsed JSON value; `path` names the
/// file in errors.
pub fn env_dataset_from_json(v: &Value, path: &Path) -> Result<EnvDemoSet> {
    let obj = v.as_object().ok_or_else(|| {
        Error::parse(
            path,
            "top level",
            format!(
                "expected an object with \"environments\", got {}",
                kind_of(v)
            ),
        )
    })?;
    let mut dof_names: Option<Vec<String>> = match obj.get("dof_names") {
        None | Some(Value::Null) => None,
        Some(names) => {
            let arr = as_array(path, names, "dof_names")?;
            let mut out = Vec::with_capacity(arr.len());
            for (i, n) in arr.iter().enumerate() {
                match n.as_str() {
                    Some(s) if !s.is_empty() => out.push(s.to_string()),
                    _ => {
                        return Err(Error::parse(
                            path,
                            field_loc(&format!("dof_names[{i}]")),
                            format!("expected a non-empty string, got {}", kind_of(n)),
                        ))
                    }
                }
            }
            if out.is_empty() {
                return Err(Error::parse(
                    path,
                    field_loc("dof_names"),
                    "must list at least one DoF",
                ));
            }
            Some(out)
        }
    };
    let envs_v = obj.get("environments").ok_or_else(|| {
        Error::parse(
            path,
            field_loc("environments"),
            "missing: the dataset needs an \"environments\" array",
        )
    })?;
    let envs_a = as_array(path, envs_v, "environments")?;
    if envs_a.is_empty() {
        return Err(Error::parse(
            path,
            field_loc("environments"),
            "is empty: the dataset needs at least one environment",
        ));
    }
    let mut env_len: Option<usize> = None;
    let mut envs = Vec::with_capacity(envs_a.len());
    for (m, ev) in envs_a.iter().enumerate() {
        let ef = format!("environments[{m}]");
        let eo = ev.as_object().ok_or_else(|| {
            Error::parse(
                path,
                field_loc(&ef),
                format!(
                    "expected an object with \"env\" and \"demos\", got {}",
                    kind_of(ev)
                ),
            )
        })?;
        let env_field = format!("{ef}.env");
        let env = number_array(
            path,
            eo.get("env").ok_or_else(|| {
                Error::parse(path, field_loc(&env_field), "missing environment vector")
            })?,
            &env_field,
        )?;
        if env.is_empty() {
            return Err(Error::parse(
                path,
                field_loc(&env_field),
                "the environment vector is empty",
            ));
        }
        match env_len {
            None => env_len = Some(env.len()),
            Some(l) if l != env.len() => {
                return Err(Error::parse(
                    path,
                    field_loc(&env_field),
                    format!(
                        "has {} values, but environments[0].env has {l}: all environments must have the same length",
                        env.len()
                    ),
                ))
            }
            _ => {}
        }
        let demos_field = format!("{ef}.demos");
        let demos_v = eo
            .get("demos")
            .ok_or_else(|| Error::parse(path, field_loc(&demos_field), "missing demonstrations"))?;
        let demos_a = as_array(path, demos_v, &demos_field)?;
        if demos_a.is_empty() {
            return Err(Error::parse(
                path,
                field_loc(&demos_field),
                "is empty: every environment needs at least one demonstration",
            ));
        }
        let mut demos = Vec::with_capacity(demos_a.len());
        for (k, dv) in demos_a.iter().enumerate() {
            let df = format!("{demos_field}[{k}]");
            let pts = as_array(path, dv, &df)?;
            if pts.len() < 2 {
                return Err(Error::parse(
                    path,
                    field_loc(&df),
                    format!(
                        "has {} sample(s); a demonstration needs at least 2",
                        pts.len()
                    ),
                ));
            }
            let mut points = Vec::new();
            for (t, pv) in pts.iter().enumerate() {
                let pf = format!("{df}[{t}]");
                let p = number_array(path, pv, &pf)?;
                let d = match &dof_names {
                    Some(n) => n.len(),
                    None => {
                        if p.is_empty() {
                            return Err(Error::parse(
                                path,
                                field_loc(&pf),
                                "a point needs at least one coordinate",
                            ));
                        }
                        dof_names = Some(default_dof_names(p.len()));
                        p.len()
                    }
                };
                if p.len() != d {
                    return Err(Error::parse(
                        path,
                        field_loc(&pf),
                        format!(
                            "has {} coordinates, expected {d} (one per DoF{})",
                            p.len(),
                            if obj.contains_key("dof_names") {
                                " in dof_names"
                            } else {
                                ", as the first point"
                            }
                        ),
                    ));
                }
                points.extend(p);
            }
            demos.push(Demo {
                dofs: dof_names.as_ref().map(|n| n.len()).unwrap_or(0),
                points,
            });
        }
        envs.push((env, demos));
    }
    Ok(EnvDemoSet {
        dof_names: dof_names.unwrap_or_default(),
        envs,
    })
}

/// Encode an environment dataset as JSON (the inverse of [`env_dataset_from_json`]).
pub fn env_dataset_to_json(set: &EnvDemoSet) -> Value {
    let d = set.dof_names.len().max(1);
    let envs: Vec<Value> = set
        .envs
        .iter()
        .map(|(env, demos)| {
            let demos: Vec<Value> = demos
                .iter()
                .map(|demo| {
                    Value::Array(
                        demo.points
                            .chunks(d)
                            .map(|p| Value::from(p.to_vec()))
                            .collect(),
                    )
                })
                .collect();
            serde_json::json!({ "env": env, "demos": demos })
        })
        .collect();
    serde_json::json!({ "dof_names": set.dof_names, "environments": envs })
}

/// Write the environment-tagged JSON dataset (atomically). Checks that every
/// value is finite and every demonstration has one value per DoF name.
pub fn write_env_dataset(path: &Path, set: &EnvDemoSet) -> Result<()> {
    let e_len = set.envs.first().map(|e| e.0.len()).unwrap_or(0);
    for (m, (env, demos)) in set.envs.iter().enumerate() {
        let ef = format!("environments[{m}].");
        if env.len() != e_len {
            return Err(Error::invalid(
                format!("{ef}env"),
                format!("has {} values, environment 0 has {e_len}", env.len()),
            )
            .in_file(path));
        }
        crate::error::check_finite(&format!("{ef}env"), env).map_err(|e| e.in_file(path))?;
        check_set(&ef, &set.dof_names, demos).map_err(|e| e.in_file(path))?;
    }
    let text = serde_json::to_string(&env_dataset_to_json(set))
        .map_err(|e| Error::parse(path, "writing", e.to_string()))?;
    write_atomic(path, text.as_bytes())
}

// ---------------------------------------------------------------------------
// NPY

/// Read an NPY float64 array of shape `(n_demos, n_steps, n_dofs)`; DoF names
/// are `x0, x1, ...`.
pub fn read_demos_npy(path: &Path) -> Result<DemoSet> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_demos_npy(&bytes, path)
}

fn parse_demos_npy(bytes: &[u8], path: &Path) -> Result<DemoSet> {
    let npy = npyz::NpyFile::new(bytes)
        .map_err(|e| Error::parse(path, "NPY header", format!("not a valid NPY file: {e}")))?;
    let dtype = npy.dtype();
    let ok = matches!(&dtype, npyz::DType::Plain(ts)
        if ts.type_char() == npyz::TypeChar::Float && ts.size_field() == 8);
    if !ok {
        return Err(Error::parse(
            path,
            "NPY header",
            format!(
                "dtype is {}, expected float64 ('<f8'); convert with arr.astype(np.float64)",
                dtype.descr()
            ),
        ));
    }
    let shape: Vec<u64> = npy.shape().to_vec();
    if shape.len() != 3 {
        return Err(Error::parse(
            path,
            "NPY header",
            format!(
                "array has {} dimensions (shape {shape:?}), expected 3: (n_demos, n_steps, n_dofs)",
                shape.len()
            ),
        ));
    }
    let names = ["n_demos", "n_steps", "n_dofs"];
    for (k, &s) in shape.iter().enumerate() {
        if s == 0 {
            return Err(Error::parse(
                path,
                "NPY header",
                format!(
                    "shape {shape:?} has a zero-sized dimension ({} = 0)",
                    names[k]
                ),
            ));
        }
    }
    if shape[1] < 2 {
        return Err(Error::parse(
            path,
            "NPY header",
            format!(
                "shape {shape:?}: n_steps = {}, a demonstration needs at least 2 samples",
                shape[1]
            ),
        ));
    }
    let (m, n, d) = (shape[0] as usize, shape[1] as usize, shape[2] as usize);
    let fortran = npy.order() == npyz::Order::Fortran;
    let data: Vec<f64> = npy
        .into_vec()
        .map_err(|e| Error::parse(path, "NPY data", format!("cannot read the array data: {e}")))?;
    if data.len() != m * n * d {
        return Err(Error::parse(
            path,
            "NPY data",
            format!(
                "expected {} values for shape {shape:?}, got {}",
                m * n * d,
                data.len()
            ),
        ));
    }
    let mut demos = Vec::with_capacity(m);
    for i in 0..m {
        let mut points = Vec::with_capacity(n * d);
        for t in 0..n {
            for k in 0..d {
                let idx = if fortran {
                    i + m * (t + n * k)
                } else {
                    (i * n + t) * d + k
                };
                let v = data[idx];
                if !v.is_finite() {
                    return Err(Error::parse(
                        path,
                        format!("element [{i}, {t}, {k}]"),
                        format!("value {v} is not finite (NaN and infinity are not allowed)"),
                    ));
                }
                points.push(v);
            }
        }
        demos.push(Demo { dofs: d, points });
    }
    Ok(DemoSet {
        dof_names: default_dof_names(d),
        demos,
    })
}

/// Write demonstrations as an NPY float64 array `(n_demos, n_steps, n_dofs)`
/// (atomically). All demonstrations must have the same number of samples and
/// DoFs; otherwise use the CSV format.
pub fn write_demos_npy(path: &Path, demos: &[Demo]) -> Result<()> {
    use npyz::WriterBuilder;
    let first = demos
        .first()
        .ok_or_else(|| Error::invalid("demos", "no demonstrations to write").in_file(path))?;
    let (n, d) = (first.len(), first.dofs);
    if d == 0 || n == 0 {
        return Err(Error::invalid("demos[0]", "is empty (no samples or no DoFs)").in_file(path));
    }
    for (i, demo) in demos.iter().enumerate() {
        if demo.dofs != d || demo.len() != n || demo.points.len() != n * d {
            return Err(Error::invalid(
                format!("demos[{i}]"),
                format!(
                    "has {} samples of {} DoFs, demos[0] has {n} of {d}: an NPY array needs equal lengths (write CSV instead)",
                    demo.len(),
                    demo.dofs
                ),
            )
            .in_file(path));
        }
        crate::error::check_finite(&format!("demos[{i}]"), &demo.points)
            .map_err(|e| e.in_file(path))?;
    }
    let mut buf: Vec<u8> = Vec::new();
    let io_err = |e: std::io::Error| Error::io(path, e);
    {
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[demos.len() as u64, n as u64, d as u64])
            .writer(&mut buf)
            .begin_nd()
            .map_err(io_err)?;
        for demo in demos {
            w.extend(demo.points.iter().copied()).map_err(io_err)?;
        }
        w.finish().map_err(io_err)?;
    }
    write_atomic(path, &buf)
}
