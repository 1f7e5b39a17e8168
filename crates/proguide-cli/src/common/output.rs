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

/// `yes`, or a bold `**no**` that stands out in a report's Markdown table.
pub fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "**no**"
    }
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

/// Write a results folder as a unit: `fill` writes into a fresh staging
/// folder beside `dir`; on success the staging folder replaces `dir` (an
/// existing `dir` is first renamed aside, then removed), on failure it is
/// removed and `dir` is left as it was ([`proguide::io::Staged`]). A reader
/// never sees old and new files mixed; a crash between the two renames leaves
/// the old folder under a `.pg-*.tmp` name beside it.
pub fn write_dir(dir: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let stage = proguide::io::Staged::folder(dir)?;
    if let Err(e) = fill(stage.path()) {
        // Name the folder the user asked for, not the staging folder.
        let msg = format!("{e:#}").replace(
            &stage.path().display().to_string(),
            &dir.display().to_string(),
        );
        return Err(anyhow::anyhow!(msg));
    }
    Ok(stage.commit()?)
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Silence [`note`] for the rest of the run (`--quiet`).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, std::sync::atomic::Ordering::Relaxed);
}

/// Whether `--quiet` was given.
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// A progress or summary line on stderr, unless `--quiet` (errors are
/// printed by `main` whatever the setting).
pub fn note(line: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("{line}");
    }
}

/// `--alpha A|auto`: a positive number or `auto` (the error names the value).
pub fn parse_alpha(s: &str) -> std::result::Result<proguide::mapping::AlphaSetting, String> {
    proguide::mapping::AlphaSetting::parse(s).map_err(|e| match e {
        proguide::Error::Invalid { message, .. } => message,
        other => other.to_string(),
    })
}

/// How the report describes the kernel's `alpha`: the fixed value, or the
/// values chosen by leave-one-out per mode (at the start and at the end).
pub fn alpha_text(
    kernel: Option<&proguide::mapping::KernelReport>,
    mapping: &proguide::mapping::ModalMapping,
) -> String {
    let Some(k) = kernel else {
        return format!("`alpha = {}`", g(mapping.config().alpha));
    };
    let parts: Vec<String> = k
        .alpha_chosen
        .iter()
        .map(|(name, last)| {
            let first = k
                .alpha_history
                .iter()
                .find(|r| &r.mode == name && r.iteration.is_none());
            let shown = if k.alpha_chosen.len() == 1 && name == "single" {
                String::new()
            } else {
                format!("{name}: ")
            };
            match first {
                Some(r) if r.alpha != *last => {
                    format!(
                        "{shown}{} at the start, {} at the end",
                        g(r.alpha),
                        g(*last)
                    )
                }
                Some(_) => format!("{shown}{} throughout", g(*last)),
                None => format!("{shown}{} at the end", g(*last)),
            }
        })
        .collect();
    format!(
        "`alpha` chosen by leave-one-out (`--alpha auto`, docs/math.md; {} choices, {:.1} s): {}",
        k.alpha_history.len(),
        k.alpha_selection_seconds,
        parts.join("; ")
    )
}

/// The report's table of the choices of `alpha` (empty with a fixed `alpha`).
pub fn alpha_history_table(kernel: Option<&proguide::mapping::KernelReport>) -> String {
    let Some(k) = kernel else {
        return String::new();
    };
    let mut r = String::from(
        "## Kernel choices\n\nEach choice is the smallest `alpha` (the smoothest mapping) whose leave-one-out \
         log-likelihood is within one standard error of the highest found (the peak).\n\n\
         | mode | after iteration | entries | alpha | before | LOO log-likelihood | peak alpha | standard error | candidates |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for h in &k.alpha_history {
        r.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            h.mode,
            h.iteration.map_or("start".to_string(), |i| i.to_string()),
            h.entries,
            g(h.alpha),
            h.previous.map_or("-".to_string(), g),
            g(h.loo_log_likelihood),
            g(h.peak_alpha),
            g(h.std_error),
            h.evaluations
        ));
    }
    r.push('\n');
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leftovers(d: &Path) -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".pg-"))
            .collect()
    }

    #[test]
    fn a_failed_fill_names_the_folder_asked_for_and_leaves_no_staging_folder() {
        let d = std::env::temp_dir().join(format!("pg-write-dir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let out = d.join("results");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("old.txt"), "old").unwrap();
        // A file that cannot be written inside the staging folder (its
        // parent is missing): the error names `results/...`, not `.pg-*`.
        let err = write_dir(&out, |stage| {
            write_json(&stage.join("sub").join("summary.json"), &1)?;
            Ok(())
        })
        .unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains(&out.join("sub").display().to_string()),
            "{msg}"
        );
        assert!(!msg.contains(".pg-"), "{msg}");
        assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
        assert_eq!(std::fs::read_to_string(out.join("old.txt")).unwrap(), "old");
        // A successful fill replaces the folder as a unit.
        write_dir(&out, |stage| write_json(&stage.join("summary.json"), &2)).unwrap();
        assert!(!out.join("old.txt").exists());
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json"))
                .unwrap()
                .trim(),
            "2"
        );
        assert!(leftovers(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
