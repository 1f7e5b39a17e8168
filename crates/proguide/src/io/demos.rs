//! Demonstration files (docs/formats.md, contract): CSV long format, the
//! environment-tagged JSON dataset, and NPY arrays.
//!
//! Every reader validates what it reads and reports problems as
//! [`Error::Parse`] naming the file and the line (CSV), the field (JSON, e.g.
//! `environments[3].demos[1][17]`) or the array element (NPY). Readers never
//! panic on malformed input.
//!
//! * **CSV**: header `demo,t,<dof names...>`; `demo` is an integer id, the
//!   rows of one demonstration are consecutive; `t` is any strictly increasing
//!   number within a demonstration (the time stamps, kept in [`Demo::times`]:
//!   with [`PhaseRule::Index`](crate::promp::PhaseRule) they only order the
//!   samples). Every demonstration needs at least 2 samples. Lines are
//!   1-based, the header is line 1. Blank lines are skipped.
//! * **JSON dataset**: `{"dof_names": [..], "environments": [{"env": [..],
//!   "demos": [[[x, y], ...], ...], "times": [[t, ...], ...]}, ...]}`.
//!   `dof_names` is optional (default `x0, x1, ...`, with the DoF count taken
//!   from the first point); `times` is optional (one strictly increasing
//!   array per demonstration). Entries with identical `env` vectors are
//!   merged into one environment ([`EnvDemoSet::merged`] counts them).
//!   Duplicate keys are errors; other keys are ignored, so writers may add
//!   metadata.
//! * **NPY**: a float64 (`<f8` or `>f8`) array of shape
//!   `(n_demos, n_steps, n_dofs)`, C or Fortran order; DoF names `x0, x1, ...`;
//!   no time stamps.
//!
//! Sizes are checked against [`crate::limits`] before anything of that size
//! is allocated; numbers must be finite and at most
//! [`MAX_ABS_VALUE`](crate::limits::MAX_ABS_VALUE) in magnitude.

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::text::{parse_json, read_bytes, sniff, utf8};
use crate::limits::{self, check_value, MAX_DOFS};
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
    /// `(environment vector, demonstrations)` per distinct environment, in
    /// the order of first appearance in the file.
    pub envs: Vec<(Vec<f64>, Vec<Demo>)>,
    /// How many entries of the file repeated an earlier entry's environment
    /// vector and were merged into it (their demonstrations appended).
    pub merged: usize,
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

fn line_loc(line: u64) -> String {
    format!("line {line}")
}

/// Read the CSV long format (docs/formats.md): header `demo,t,<dof names...>`.
pub fn read_demos_csv(path: &Path) -> Result<DemoSet> {
    parse_demos_csv_bytes(&read_bytes(path)?, path)
}

/// Parse CSV long-format bytes (checked as UTF-8 first, with the position of
/// a bad byte); `path` only names the file in errors.
pub fn parse_demos_csv_bytes(bytes: &[u8], path: &Path) -> Result<DemoSet> {
    if let Some(kind) = sniff(bytes).filter(|k| *k != "a demonstration CSV") {
        return Err(Error::parse(
            path,
            "file",
            format!("this is {kind}, not a demonstration CSV (`demo,t,<dof names...>`)"),
        ));
    }
    parse_demos_csv(utf8(bytes, path)?, path)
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
    if names.len() - 2 > MAX_DOFS {
        return Err(Error::parse(
            path,
            line_loc(hline),
            format!(
                "the header has {} DoF columns, above the limit of {MAX_DOFS} (proguide::limits::MAX_DOFS)",
                names.len() - 2
            ),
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
        times: Vec<f64>,
    }
    let mut demos: Vec<Demo> = Vec::new();
    let mut cur: Option<Current> = None;
    let finish = |c: Current, demos: &mut Vec<Demo>| -> Result<()> {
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
        demos.push(Demo {
            dofs: d,
            points: c.points,
            times: Some(c.times),
        });
        Ok(())
    };
    let mut row = vec![0.0; d];
    // Finished demo ids, for the "reappears" check without a quadratic scan.
    let mut seen_ids: std::collections::HashMap<i64, u64> = std::collections::HashMap::new();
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
                    format!("line {line}, column {}", k + 1),
                    format!("column `{col}`: {s:?} is not a number"),
                )
            })?;
            check_value(v).map_err(|m| {
                Error::parse(
                    path,
                    format!("line {line}, column {}", k + 1),
                    format!("column `{col}`: {s:?}: {m}"),
                )
            })?;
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
                c.times.push(t);
            }
            _ => {
                if let Some(c) = cur.take() {
                    seen_ids.insert(c.id, c.first_line);
                    finish(c, &mut demos)?;
                }
                if let Some(&first) = seen_ids.get(&id) {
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
                    times: vec![t],
                });
            }
        }
    }
    match cur.take() {
        Some(c) => finish(c, &mut demos)?,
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
        if let Some(ts) = &demo.times {
            if ts.len() != demo.len() || ts.windows(2).any(|w| !(w[1] > w[0])) {
                return Err(Error::invalid(
                    format!("{field}demos[{i}].times"),
                    "time stamps must be one per sample and strictly increasing",
                ));
            }
            crate::error::check_finite(&format!("{field}demos[{i}].times"), ts)?;
        }
    }
    Ok(())
}

/// Write the CSV long format (atomically): header `demo,t,<dof names>`, demo
/// ids `0, 1, ...`, `t` = the demonstration's time stamps if it has them,
/// else the sample index, values with Rust's shortest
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
            match demo.times.as_ref().and_then(|ts| ts.get(t)) {
                Some(ts) => rec.push(format!("{ts}")),
                None => rec.push(t.to_string()),
            }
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
        Some(x) => {
            check_value(x).map_err(|m| Error::parse(path, field_loc(field), m))?;
            Ok(x)
        }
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

/// An array of finite numbers, each at most
/// [`MAX_ABS_VALUE`](crate::limits::MAX_ABS_VALUE) in magnitude, at `field`.
pub(crate) fn number_array(path: &Path, v: &Value, field: &str) -> Result<Vec<f64>> {
    as_array(path, v, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| as_number(path, x, &format!("{field}[{i}]")))
        .collect()
}

/// Read the environment-tagged JSON dataset (docs/formats.md).
pub fn read_env_dataset(path: &Path) -> Result<EnvDemoSet> {
    env_dataset_from_bytes(&read_bytes(path)?, path)
}

/// Parse an environment-tagged JSON dataset from the bytes of a file (a
/// file of another kind, e.g. an NPY array or a CSV, is named as such);
/// `path` names the file in errors.
pub fn env_dataset_from_bytes(bytes: &[u8], path: &Path) -> Result<EnvDemoSet> {
    if let Some(kind) = sniff(bytes) {
        return Err(Error::parse(
            path,
            "file",
            format!(
                "this is {kind}, but an environment-tagged JSON dataset is expected \
                 ({{\"environments\": [{{\"env\": [...], \"demos\": [...]}}, ...]}})"
            ),
        ));
    }
    let text = utf8(bytes, path)?;
    let first = text
        .trim_start_matches('\u{feff}')
        .trim_start()
        .chars()
        .next();
    if first.is_some_and(|c| c != '{' && c != '[') {
        return Err(Error::parse(
            path,
            "line 1",
            "expected an environment-tagged JSON dataset (a JSON object starting with `{`)",
        ));
    }
    let v = parse_json(text.trim_start_matches('\u{feff}'), path)?;
    env_dataset_from_json(&v, path)
}

/// Decode an environment dataset from a parsed JSON value; `path` names the
/// file in errors. Entries with identical `env` vectors are merged.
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
            if arr.len() > MAX_DOFS {
                return Err(Error::parse(
                    path,
                    field_loc("dof_names"),
                    format!(
                        "has {} names, above the limit of {MAX_DOFS} DoFs (proguide::limits::MAX_DOFS)",
                        arr.len()
                    ),
                ));
            }
            let mut out: Vec<String> = Vec::with_capacity(arr.len());
            for (i, n) in arr.iter().enumerate() {
                match n.as_str() {
                    Some(s) if !s.is_empty() => {
                        if let Some(j) = out.iter().position(|o| o == s) {
                            return Err(Error::parse(
                                path,
                                field_loc(&format!("dof_names[{i}]")),
                                format!("DoF name {s:?} appears twice (also dof_names[{j}]); names must be unique"),
                            ));
                        }
                        out.push(s.to_string())
                    }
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
    let mut envs: Vec<(Vec<f64>, Vec<Demo>)> = Vec::new();
    // Environment vector (bit patterns, -0 as 0) -> index in `envs`.
    let mut index: std::collections::HashMap<Vec<u64>, usize> = std::collections::HashMap::new();
    let mut merged = 0;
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
        let times_field = format!("{ef}.times");
        let times_a = match eo.get("times") {
            None | Some(Value::Null) => None,
            Some(t) => {
                let a = as_array(path, t, &times_field)?;
                if a.len() != demos_a.len() {
                    return Err(Error::parse(
                        path,
                        field_loc(&times_field),
                        format!(
                            "has {} arrays of time stamps for {} demonstrations (one per demonstration)",
                            a.len(),
                            demos_a.len()
                        ),
                    ));
                }
                Some(a)
            }
        };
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
                        if p.len() > MAX_DOFS {
                            return Err(Error::parse(
                                path,
                                field_loc(&pf),
                                format!(
                                    "has {} coordinates, above the limit of {MAX_DOFS} DoFs (proguide::limits::MAX_DOFS)",
                                    p.len()
                                ),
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
            let times = match times_a {
                None => None,
                Some(ta) => {
                    let tf = format!("{times_field}[{k}]");
                    let ts = number_array(path, &ta[k], &tf)?;
                    if ts.len() != pts.len() {
                        return Err(Error::parse(
                            path,
                            field_loc(&tf),
                            format!(
                                "has {} time stamps, but {df} has {} samples (one per sample)",
                                ts.len(),
                                pts.len()
                            ),
                        ));
                    }
                    if let Some(i) = (1..ts.len()).find(|&i| !(ts[i] > ts[i - 1])) {
                        return Err(Error::parse(
                            path,
                            field_loc(&format!("{tf}[{i}]")),
                            format!(
                                "time {} does not increase (the previous sample has {}): time stamps must be strictly increasing",
                                ts[i],
                                ts[i - 1]
                            ),
                        ));
                    }
                    if !(ts[ts.len() - 1] - ts[0]).is_finite() {
                        return Err(Error::parse(
                            path,
                            field_loc(&tf),
                            "the time span is not finite",
                        ));
                    }
                    Some(ts)
                }
            };
            demos.push(Demo {
                dofs: dof_names.as_ref().map(|n| n.len()).unwrap_or(0),
                points,
                times,
            });
        }
        let key: Vec<u64> = env
            .iter()
            .map(|&x| if x == 0.0 { 0u64 } else { x.to_bits() })
            .collect();
        match index.get(&key) {
            Some(&i) => {
                envs[i].1.extend(demos);
                merged += 1;
            }
            None => {
                index.insert(key, envs.len());
                envs.push((env, demos));
            }
        }
    }
    Ok(EnvDemoSet {
        dof_names: dof_names.unwrap_or_default(),
        envs,
        merged,
    })
}

/// Encode an environment dataset as JSON (the inverse of
/// [`env_dataset_from_json`]); `times` is written for an environment whose
/// demonstrations all have time stamps.
pub fn env_dataset_to_json(set: &EnvDemoSet) -> Value {
    let d = set.dof_names.len().max(1);
    let envs: Vec<Value> = set
        .envs
        .iter()
        .map(|(env, demos)| {
            let pts: Vec<Value> = demos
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
            let mut e = serde_json::json!({ "env": env, "demos": pts });
            if !demos.is_empty() && demos.iter().all(|x| x.times.is_some()) {
                e["times"] = Value::Array(
                    demos
                        .iter()
                        .map(|x| Value::from(x.times.clone().unwrap_or_default()))
                        .collect(),
                );
            }
            e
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
    parse_demos_npy(&read_bytes(path)?, path)
}

/// One value of the NPY header's Python literal.
#[derive(Debug, Clone, PartialEq)]
enum PyLit {
    Str(String),
    Int(u64),
    Bool(bool),
    NoneLit,
    Tuple(Vec<PyLit>),
    Dict(Vec<(PyLit, PyLit)>),
}

/// A parser of the small Python-literal subset NPY headers use (a dict of
/// strings, booleans and tuples of integers), bounded in depth.
struct PyParser<'a> {
    s: &'a [u8],
    i: usize,
}

impl PyParser<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }
    fn err<T>(&self, msg: &str) -> std::result::Result<T, String> {
        Err(format!("{msg} at header byte {}", self.i))
    }
    fn value(&mut self, depth: usize) -> std::result::Result<PyLit, String> {
        if depth > 8 {
            return self.err("nested too deeply");
        }
        self.ws();
        let Some(&c) = self.s.get(self.i) else {
            return self.err("unexpected end");
        };
        match c {
            b'\'' | b'"' => {
                self.i += 1;
                let start = self.i;
                while self.i < self.s.len() && self.s[self.i] != c {
                    if self.s[self.i] == b'\\' {
                        return self.err("escapes are not supported in strings");
                    }
                    self.i += 1;
                }
                if self.i >= self.s.len() {
                    return self.err("unterminated string");
                }
                let text = std::str::from_utf8(&self.s[start..self.i])
                    .map_err(|_| format!("string is not UTF-8 at header byte {start}"))?
                    .to_string();
                self.i += 1;
                Ok(PyLit::Str(text))
            }
            b'0'..=b'9' => {
                let start = self.i;
                while self.i < self.s.len() && self.s[self.i].is_ascii_digit() {
                    self.i += 1;
                }
                // Python 2 headers may write longs as `3L`.
                if self.s.get(self.i) == Some(&b'L') {
                    self.i += 1;
                }
                let digits = std::str::from_utf8(&self.s[start..self.i])
                    .unwrap_or("")
                    .trim_end_matches('L');
                digits
                    .parse::<u64>()
                    .map(PyLit::Int)
                    .map_err(|_| format!("integer {digits} is too large at header byte {start}"))
            }
            b'(' | b'[' | b'{' => {
                let close = match c {
                    b'(' => b')',
                    b'[' => b']',
                    _ => b'}',
                };
                self.i += 1;
                let mut items = Vec::new();
                let mut pairs = Vec::new();
                loop {
                    self.ws();
                    if self.s.get(self.i) == Some(&close) {
                        self.i += 1;
                        break;
                    }
                    let v = self.value(depth + 1)?;
                    if c == b'{' {
                        self.ws();
                        if self.s.get(self.i) != Some(&b':') {
                            return self.err("expected `:`");
                        }
                        self.i += 1;
                        let val = self.value(depth + 1)?;
                        pairs.push((v, val));
                    } else {
                        items.push(v);
                    }
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(x) if *x == close => {}
                        _ => return self.err("expected `,` or a closing bracket"),
                    }
                }
                Ok(if c == b'{' {
                    PyLit::Dict(pairs)
                } else {
                    PyLit::Tuple(items)
                })
            }
            _ => {
                for (word, v) in [
                    ("True", PyLit::Bool(true)),
                    ("False", PyLit::Bool(false)),
                    ("None", PyLit::NoneLit),
                ] {
                    if self.s[self.i..].starts_with(word.as_bytes()) {
                        self.i += word.len();
                        return Ok(v);
                    }
                }
                self.err("unexpected character")
            }
        }
    }
}

/// Parse NPY bytes: `(n_demos, n_steps, n_dofs)` float64. The header
/// length, the declared shape and the data length are checked (with checked
/// arithmetic) before anything of those sizes is allocated.
pub fn parse_demos_npy(bytes: &[u8], path: &Path) -> Result<DemoSet> {
    let hdr = |m: String| Error::parse(path, "NPY header", m);
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(hdr(format!(
            "not a valid NPY file: it does not start with the NPY magic string \\x93NUMPY{}",
            match sniff(bytes) {
                Some(k) => format!(" (this is {k})"),
                None => String::new(),
            }
        )));
    }
    if bytes.len() < 10 {
        return Err(hdr(
            "not a valid NPY file: truncated before the header length".into(),
        ));
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10usize),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(hdr(
                    "not a valid NPY file: truncated before the header length".into(),
                ));
            }
            let l = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(l).unwrap_or(usize::MAX), 12usize)
        }
        v => {
            return Err(hdr(format!(
                "unsupported NPY format version {v}.{} (versions 1, 2 and 3 are read)",
                bytes[7]
            )))
        }
    };
    if hlen > limits::MAX_NPY_HEADER_BYTES {
        return Err(hdr(format!(
            "the header declares {hlen} bytes, above the limit of {} (proguide::limits::MAX_NPY_HEADER_BYTES)",
            limits::MAX_NPY_HEADER_BYTES
        )));
    }
    let data_start = start + hlen;
    if data_start > bytes.len() {
        return Err(hdr(format!(
            "the header declares {hlen} bytes, but the file has only {} after the header length",
            bytes.len() - start
        )));
    }
    let header = &bytes[start..data_start];
    let mut parser = PyParser { s: header, i: 0 };
    let dict = match parser.value(0) {
        Ok(PyLit::Dict(d)) => d,
        Ok(_) => return Err(hdr("the header is not a Python dict".into())),
        Err(m) => return Err(hdr(format!("malformed header: {m}"))),
    };
    parser.ws();
    if parser.i != header.len() {
        return Err(hdr(format!(
            "malformed header: unexpected text after the dict at header byte {}",
            parser.i
        )));
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    for (k, v) in dict {
        let PyLit::Str(k) = k else {
            return Err(hdr("malformed header: a key is not a string".into()));
        };
        let slot = match k.as_str() {
            "descr" => &mut descr,
            "fortran_order" => &mut fortran,
            "shape" => &mut shape,
            other => {
                return Err(hdr(format!(
                    "unknown header key {other:?} (expected descr, fortran_order, shape)"
                )))
            }
        };
        if slot.is_some() {
            return Err(hdr(format!("duplicate header key {k:?}")));
        }
        *slot = Some(v);
    }
    let descr = match descr {
        Some(PyLit::Str(s)) => s,
        Some(other) => {
            return Err(hdr(format!(
                "dtype is {other:?}, expected float64 ('<f8'); convert with arr.astype(np.float64)"
            )))
        }
        None => return Err(hdr("missing header key 'descr'".into())),
    };
    let little = match descr.as_str() {
        "<f8" | "f8" => true,
        ">f8" => false,
        "=f8" => cfg!(target_endian = "little"),
        other => {
            return Err(hdr(format!(
                "dtype is {other:?}, expected float64 ('<f8'); convert with arr.astype(np.float64)"
            )))
        }
    };
    let fortran = match fortran {
        Some(PyLit::Bool(b)) => b,
        Some(other) => {
            return Err(hdr(format!(
                "fortran_order is {other:?}, expected True or False"
            )))
        }
        None => return Err(hdr("missing header key 'fortran_order'".into())),
    };
    let shape: Vec<u64> = match shape {
        Some(PyLit::Tuple(items)) => items
            .into_iter()
            .map(|x| match x {
                PyLit::Int(n) => Ok(n),
                other => Err(hdr(format!(
                    "shape entry {other:?} is not a non-negative integer"
                ))),
            })
            .collect::<Result<_>>()?,
        Some(other) => {
            return Err(hdr(format!(
                "shape is {other:?}, expected a tuple of integers"
            )))
        }
        None => return Err(hdr("missing header key 'shape'".into())),
    };
    if shape.len() != 3 {
        return Err(hdr(format!(
            "array has {} dimensions (shape {shape:?}), expected 3: (n_demos, n_steps, n_dofs)",
            shape.len()
        )));
    }
    let names = ["n_demos", "n_steps", "n_dofs"];
    for (k, &s) in shape.iter().enumerate() {
        if s == 0 {
            return Err(hdr(format!(
                "shape {shape:?} has a zero-sized dimension ({} = 0)",
                names[k]
            )));
        }
    }
    if shape[1] < 2 {
        return Err(hdr(format!(
            "shape {shape:?}: n_steps = {}, a demonstration needs at least 2 samples",
            shape[1]
        )));
    }
    if shape[2] > MAX_DOFS as u64 {
        return Err(hdr(format!(
            "shape {shape:?}: n_dofs = {} is above the limit of {MAX_DOFS} (proguide::limits::MAX_DOFS)",
            shape[2]
        )));
    }
    let data = &bytes[data_start..];
    let count = shape
        .iter()
        .try_fold(1u64, |a, &s| a.checked_mul(s))
        .and_then(|c| c.checked_mul(8))
        .filter(|&b| b == data.len() as u64)
        .map(|b| (b / 8) as usize);
    let Some(count) = count else {
        return Err(Error::parse(
            path,
            "NPY data",
            format!(
                "shape {shape:?} needs {} bytes of float64 data, but the file has {} after the header",
                shape
                    .iter()
                    .try_fold(1u64, |a, &s| a.checked_mul(s))
                    .and_then(|c| c.checked_mul(8))
                    .map(|b| b.to_string())
                    .unwrap_or_else(|| "more than 2^64".into()),
                data.len()
            ),
        ));
    };
    let (m, n, d) = (shape[0] as usize, shape[1] as usize, shape[2] as usize);
    debug_assert_eq!(m * n * d, count);
    let value = |idx: usize| -> f64 {
        let b: [u8; 8] = data[idx * 8..idx * 8 + 8].try_into().expect("8 bytes");
        if little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        }
    };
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
                let v = value(idx);
                check_value(v)
                    .map_err(|msg| Error::parse(path, format!("element [{i}, {t}, {k}]"), msg))?;
                points.push(v);
            }
        }
        demos.push(Demo {
            dofs: d,
            points,
            times: None,
        });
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
