//! ProMP JSON (docs/formats.md, contract).
//!
//! ```json
//! {"format": "proguide.promp.v1", "dofs": D, "dof_names": ["x0", ...],
//!  "basis": {"n": N, "width": b, "centers": [...]}, "steps": T,
//!  "mean": [D*N], "cov": [[D*N x D*N]]}
//! ```
//! Weights are DoF-major. A diagonal distribution (PRO's output) writes
//! `"var": [D*N]` instead of `"cov"`; readers accept either (exactly one of
//! them). `dof_names` is optional on reading (default `x0, x1, ...`).
//!
//! Validation on reading: the format string, `dofs >= 1`, `steps >= 2`, the
//! basis ([`Basis::validate`]), `mean` of length `dofs * basis.n`, `cov`
//! square of that size, symmetric within `1e-9` relative to its largest
//! entry and positive semi-definite within `-1e-12 * trace` (the tolerance the
//! sampler uses), `var` non-negative, all values finite. Each error names the
//! file and the field. Numbers are written in serde_json's shortest
//! round-trip form and parsed with full precision, so write -> read is exact.

use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::io::atomic::write_atomic;
use crate::io::demos::number_array;
use crate::io::text::{parse_json, read_bytes, sniff, utf8};
use crate::limits;
use crate::promp::{default_dof_names, ProMp};
use serde_json::{json, Value};
use std::path::Path;

/// The `format` string of ProMP JSON files.
pub const PROMP_FORMAT: &str = "proguide.promp.v1";

pub use crate::gaussian::SYMMETRY_TOLERANCE;

/// Encode a ProMP as JSON (docs/formats.md): `var` for a diagonal covariance,
/// `cov` (rows) for a full one.
pub fn promp_to_json(p: &ProMp) -> Value {
    let mut v = promp_header_json(p);
    let obj = v.as_object_mut().expect("header is an object");
    obj.insert("mean".into(), Value::from(p.weights.mean.clone()));
    match &p.weights.cov {
        Covariance::Diag(var) => {
            obj.insert("var".into(), Value::from(var.clone()));
        }
        Covariance::Full(c) => {
            let w = p.weights.dim().max(1);
            let rows: Vec<Value> = c.chunks(w).map(|r| Value::from(r.to_vec())).collect();
            obj.insert("cov".into(), Value::Array(rows));
        }
    }
    v
}

/// The ProMP JSON without `mean` and `cov`/`var` (`format`, `dofs`,
/// `dof_names`, `basis`, `steps`): the `promp` part of the mapping model
/// (docs/formats.md).
pub fn promp_header_json(p: &ProMp) -> Value {
    json!({
        "format": PROMP_FORMAT,
        "dofs": p.dofs,
        "dof_names": p.dof_names(),
        "basis": {"n": p.basis.n, "width": p.basis.width, "centers": p.basis.centers},
        "steps": p.steps,
    })
}

fn loc(field: &str) -> String {
    format!("field \"{field}\"")
}

fn get<'a>(path: &Path, obj: &'a serde_json::Map<String, Value>, field: &str) -> Result<&'a Value> {
    obj.get(field)
        .ok_or_else(|| Error::parse(path, loc(field), "missing"))
}

fn uint(path: &Path, v: &Value, field: &str) -> Result<usize> {
    v.as_u64()
        .and_then(|x| usize::try_from(x).ok())
        .ok_or_else(|| {
            Error::parse(
                path,
                loc(field),
                format!("expected a non-negative integer, got {v}"),
            )
        })
}

/// Decoded header of a ProMP JSON (everything but the weight distribution).
#[derive(Debug, Clone, PartialEq)]
pub struct PrompHeader {
    /// Number of DoFs.
    pub dofs: usize,
    /// DoF names (default `x0, x1, ...`).
    pub dof_names: Vec<String>,
    /// The basis (validated).
    pub basis: Basis,
    /// Number of time steps (at least 2).
    pub steps: usize,
}

/// Decode and validate the header fields (`format`, `dofs`, `dof_names`,
/// `basis`, `steps`) of a ProMP JSON object; `path` names the file in errors.
pub fn promp_header_from_json(v: &Value, path: &Path) -> Result<PrompHeader> {
    let obj = v
        .as_object()
        .ok_or_else(|| Error::parse(path, "top level", "expected a JSON object (a ProMP)"))?;
    match obj.get("format") {
        Some(Value::String(s)) if s == PROMP_FORMAT => {}
        Some(other) => {
            return Err(Error::parse(
                path,
                loc("format"),
                format!("expected \"{PROMP_FORMAT}\", got {other}"),
            ))
        }
        None => {
            return Err(Error::parse(
                path,
                loc("format"),
                format!("missing (expected \"{PROMP_FORMAT}\")"),
            ))
        }
    }
    let dofs = uint(path, get(path, obj, "dofs")?, "dofs")?;
    if dofs == 0 {
        return Err(Error::parse(path, loc("dofs"), "must be at least 1"));
    }
    limits::check_size("dofs", dofs, limits::MAX_DOFS, "MAX_DOFS").map_err(|e| e.in_file(path))?;
    let dof_names = match obj.get("dof_names") {
        None | Some(Value::Null) => default_dof_names(dofs),
        Some(Value::Array(a)) => {
            let mut names = Vec::with_capacity(a.len());
            for (i, n) in a.iter().enumerate() {
                match n.as_str() {
                    Some(s) => names.push(s.to_string()),
                    None => {
                        return Err(Error::parse(
                            path,
                            loc(&format!("dof_names[{i}]")),
                            format!("expected a string, got {n}"),
                        ))
                    }
                }
            }
            if names.len() != dofs {
                return Err(Error::parse(
                    path,
                    loc("dof_names"),
                    format!("has {} names, but dofs = {dofs}", names.len()),
                ));
            }
            names
        }
        Some(other) => {
            return Err(Error::parse(
                path,
                loc("dof_names"),
                format!("expected an array of strings, got {other}"),
            ))
        }
    };
    let basis_v = get(path, obj, "basis")?;
    let bo = basis_v.as_object().ok_or_else(|| {
        Error::parse(
            path,
            loc("basis"),
            "expected an object {\"n\", \"width\", \"centers\"}",
        )
    })?;
    if let Some(k) = bo
        .keys()
        .find(|k| !matches!(k.as_str(), "n" | "width" | "centers"))
    {
        return Err(Error::parse(
            path,
            loc(&format!("basis.{k}")),
            "unknown field (expected n, width, centers)",
        ));
    }
    let n = uint(
        path,
        get(path, bo, "n").map_err(|_| missing(path, "basis.n"))?,
        "basis.n",
    )?;
    limits::check_size("basis.n", n, limits::MAX_BASIS, "MAX_BASIS")
        .map_err(|e| e.in_file(path))?;
    let width_v = bo
        .get("width")
        .ok_or_else(|| missing(path, "basis.width"))?;
    let width = width_v.as_f64().ok_or_else(|| {
        Error::parse(
            path,
            loc("basis.width"),
            format!("expected a number, got {width_v}"),
        )
    })?;
    limits::check_value(width).map_err(|m| Error::parse(path, loc("basis.width"), m))?;
    let centers = number_array(
        path,
        bo.get("centers")
            .ok_or_else(|| missing(path, "basis.centers"))?,
        "basis.centers",
    )?;
    let basis = Basis { n, width, centers };
    basis.validate().map_err(|e| e.in_file(path))?;
    let steps = uint(path, get(path, obj, "steps")?, "steps")?;
    if steps < 2 {
        return Err(Error::parse(
            path,
            loc("steps"),
            format!("need at least 2 time steps, got {steps}"),
        ));
    }
    // Sizes first (nothing of these sizes is allocated before), then the
    // activations at every step.
    limits::check_promp_shape(dofs, n, steps, false).map_err(|e| e.in_file(path))?;
    basis.check_design(steps).map_err(|e| e.in_file(path))?;
    Ok(PrompHeader {
        dofs,
        dof_names,
        basis,
        steps,
    })
}

fn missing(path: &Path, field: &str) -> Error {
    Error::parse(path, loc(field), "missing")
}

/// Decode and validate a ProMP from JSON (docs/formats.md); `path` names the file
/// in errors.
pub fn promp_from_json(v: &Value, path: &Path) -> Result<ProMp> {
    let h = promp_header_from_json(v, path)?;
    let obj = v.as_object().expect("checked by the header");
    let w = h.dofs * h.basis.n;
    let mean = number_array(path, get(path, obj, "mean")?, "mean")?;
    if mean.len() != w {
        return Err(Error::parse(
            path,
            loc("mean"),
            format!(
                "has {} values, expected dofs x basis.n = {} x {} = {w}",
                mean.len(),
                h.dofs,
                h.basis.n
            ),
        ));
    }
    let cov = match (obj.get("cov"), obj.get("var")) {
        (Some(_), Some(_)) => {
            return Err(Error::parse(
                path,
                loc("cov"),
                "both \"cov\" and \"var\" are given; give exactly one",
            ))
        }
        (None, None) => {
            return Err(Error::parse(
                path,
                loc("cov"),
                "missing: give \"cov\" (a full matrix) or \"var\" (diagonal variances)",
            ))
        }
        (None, Some(var_v)) => {
            let var = number_array(path, var_v, "var")?;
            if var.len() != w {
                return Err(Error::parse(
                    path,
                    loc("var"),
                    format!("has {} values, expected {w} (one per weight)", var.len()),
                ));
            }
            if let Some(i) = var.iter().position(|&x| x < 0.0) {
                return Err(Error::parse(
                    path,
                    loc(&format!("var[{i}]")),
                    format!("variance {} is negative", var[i]),
                ));
            }
            Covariance::Diag(var)
        }
        (Some(cov_v), None) => {
            limits::check_promp_shape(h.dofs, h.basis.n, h.steps, true)
                .map_err(|e| e.in_file(path))?;
            let rows = cov_v.as_array().ok_or_else(|| {
                Error::parse(path, loc("cov"), format!("expected an array of {w} rows"))
            })?;
            if rows.len() != w {
                return Err(Error::parse(
                    path,
                    loc("cov"),
                    format!("has {} rows, expected {w} (a {w} x {w} matrix)", rows.len()),
                ));
            }
            let mut c = Vec::with_capacity(w * w);
            for (i, r) in rows.iter().enumerate() {
                let f = format!("cov[{i}]");
                let row = number_array(path, r, &f)?;
                if row.len() != w {
                    return Err(Error::parse(
                        path,
                        loc(&f),
                        format!(
                            "has {} values, expected {w} (a {w} x {w} matrix)",
                            row.len()
                        ),
                    ));
                }
                c.extend(row);
            }
            crate::gaussian::check_full_covariance(&c, w).map_err(|e| match e {
                Error::Invalid { field, message } => Error::parse(path, loc(&field), message),
                other => other.in_file(path),
            })?;
            Covariance::Full(c)
        }
    };
    let weights = Gaussian::new(mean, cov).map_err(|e| e.in_file(path))?;
    ProMp::new(h.basis, h.steps, h.dof_names, weights).map_err(|e| e.in_file(path))
}

/// The optional `"orientation_ref": [w, x, y, z]` of a ProMP file (a unit
/// quaternion, normalized here; an error names the field if it is not four
/// finite numbers of nonzero norm).
pub fn read_orientation_ref(path: &Path) -> Result<Option<[f64; 4]>> {
    let bytes = read_bytes(path)?;
    let text = utf8(&bytes, path)?;
    let v = parse_json(text.trim_start_matches('\u{feff}'), path)?;
    orientation_ref_from_json(&v, path)
}

/// [`read_orientation_ref`] from parsed JSON.
pub fn orientation_ref_from_json(v: &Value, path: &Path) -> Result<Option<[f64; 4]>> {
    let bad = |m: &str| Error::parse(path, loc("orientation_ref"), m.to_string());
    match v.get("orientation_ref") {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(a)) if a.len() == 4 => {
            let mut q = [0.0; 4];
            for (k, x) in a.iter().enumerate() {
                q[k] = x
                    .as_f64()
                    .filter(|f| f.is_finite())
                    .ok_or_else(|| bad("expected 4 finite numbers w, x, y, z"))?;
            }
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !(n > 1e-9 && n.is_finite()) {
                return Err(bad("the quaternion has (near) zero norm"));
            }
            Ok(Some(q.map(|x| x / n)))
        }
        Some(_) => Err(bad("expected an array of 4 numbers w, x, y, z")),
    }
}

/// Read a ProMP JSON file.
pub fn read_promp(path: &Path) -> Result<ProMp> {
    promp_from_bytes(&read_bytes(path)?, path)
}

/// Parse and validate a ProMP from the bytes of a JSON file (UTF-8 checked
/// with a position, duplicate keys rejected); `path` names the file in errors.
pub fn promp_from_bytes(bytes: &[u8], path: &Path) -> Result<ProMp> {
    if let Some(kind) = sniff(bytes) {
        return Err(Error::parse(
            path,
            "file",
            format!("this is {kind}, but a ProMP JSON file (\"{PROMP_FORMAT}\") is expected"),
        ));
    }
    let text = utf8(bytes, path)?;
    let v = parse_json(text.trim_start_matches('\u{feff}'), path)?;
    promp_from_json(&v, path)
}

/// Write a ProMP JSON file (atomically, pretty-printed).
pub fn write_promp(path: &Path, p: &ProMp) -> Result<()> {
    write_promp_with_ref(path, p, None)
}

/// Names of the DoFs of pose demonstrations (position and a unit quaternion
/// `w, x, y, z` per sample).
pub const POSE_QUAT_NAMES: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];

/// [`write_promp`] for a 6-D pose ProMP (positions and rotation vectors
/// relative to a reference orientation): the reference is stored as
/// `"orientation_ref": [w, x, y, z]` so that samples and guides can give
/// quaternions back. `None` writes a plain ProMP file.
pub fn write_promp_with_ref(
    path: &Path,
    p: &ProMp,
    orientation_ref: Option<[f64; 4]>,
) -> Result<()> {
    p.validate().map_err(|e| e.in_file(path))?;
    let mut v = promp_to_json(p);
    if let Some(q) = orientation_ref {
        v.as_object_mut()
            .expect("a ProMP encodes as an object")
            .insert("orientation_ref".into(), Value::from(q.to_vec()));
    }
    let text = serde_json::to_string_pretty(&v)
        .map_err(|e| Error::parse(path, "writing", e.to_string()))?;
    let mut bytes = text.into_bytes();
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}
