//! Small helpers for writing result files atomically.

use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Write bytes atomically.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    proguide::io::write_atomic(path, bytes).map_err(anyhow::Error::from)
}

/// Write a value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut s = serde_json::to_string_pretty(value).context("serializing JSON")?;
    s.push('\n');
    write(path, s.as_bytes())
}

/// Write a CSV from a header and rows of numbers (shortest round-trip formatting).
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> Result<()> {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    write(path, s.as_bytes())
}

/// Format a float for CSV/markdown with full precision.
pub fn f(v: f64) -> String {
    format!("{v}")
}

/// Format a float for a human table (4 significant digits, scientific when small).
pub fn g(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-3 && v.abs() < 1e5 {
        let mut s = String::new();
        let digits = (4 - 1 - v.abs().log10().floor() as i32).max(0) as usize;
        let _ = write!(s, "{v:.digits$}");
        s
    } else {
        format!("{v:.3e}")
    }
}

/// Create a folder (and parents) with a clear error.
pub fn mkdir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create folder", dir.display()))
}

/// Format a duration in seconds with a readable unit (µs, ms or s).
pub fn secs(v: f64) -> String {
    if !v.is_finite() {
        "n/a".into()
    } else if v < 1e-3 {
        format!("{} µs", g(v * 1e6))
    } else if v < 1.0 {
        format!("{} ms", g(v * 1e3))
    } else {
        format!("{} s", g(v))
    }
}
