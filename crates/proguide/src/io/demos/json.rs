//! The environment-tagged JSON dataset (`dof_names`, `environments` with
//! `env`, `demos` and optional `times`).

use super::{check_set, EnvDemoSet};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::text::{parse_json, read_bytes, sniff, utf8};
use crate::limits::{check_value, MAX_DOFS};
use crate::promp::{default_dof_names, Demo};
use serde_json::Value;
use std::path::Path;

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
