//! The CSV long format: header `demo,t,<dof names...>`, one row per sample.

use super::{check_set, DemoSet};
use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::text::{read_bytes, sniff, utf8};
use crate::limits::{check_value, MAX_DOFS};
use crate::promp::Demo;
use std::path::Path;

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
