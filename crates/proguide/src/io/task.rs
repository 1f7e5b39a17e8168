//! Task files for `relevance` and `optimize` (docs/cli.md, contract).
//!
//! ```toml
//! steps = 100
//! beta = 100.0
//! relevance_samples = 200     # optional; also sigma_rel2, z_rel, samples,
//!                             # max_iterations, epsilon, var_floor,
//!                             # cov = "diag" | "full"
//! [[objective]]
//! kind = "start"
//! point = [0.1, 0.1]
//!
//! [[objective]]
//! kind = "via"
//! point = [0.5, 0.5]
//! add = [{ kind = "length", weight = 0.1 }]
//! ```
//!
//! Unknown keys (top level or in an objective), unknown objective kinds and
//! invalid values (zero or negative `beta`, `epsilon`, `sigma_rel2`,
//! `var_floor`, `clip`, term weights; a `phase` outside `[0, 1]`; non-finite
//! coordinates; too few samples) are errors naming the file and the line (TOML
//! syntax and type errors) or the field (validation). Checks that need the
//! ProMP (the number of DoFs, `steps` equal to the ProMP's) are in
//! [`TaskFile::objectives_for`].

use crate::error::{Error, Result};
use crate::objective::{objectives_from_specs, Objective, ObjectiveSpec};
use crate::optimizer::{CovChoice, OptimConfig};
use crate::promp::ProMp;
use crate::settings::ProSettings;
use serde::Deserialize;
use std::path::Path;

/// A parsed and validated task file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    /// Number of time steps `T` (must equal the ProMP's).
    pub steps: usize,
    /// Reward temperature `beta` (`R = exp(-beta o)`).
    pub beta: f64,
    /// The `[[objective]]` tables, in optimization order.
    #[serde(rename = "objective", default)]
    pub objectives: Vec<ObjectiveSpec>,
    /// Relevance perturbation variance `sigma_rel^2` (default `1e-5`).
    pub sigma_rel2: Option<f64>,
    /// Chance-correlation threshold `z_rel` (default 0, the paper's Algorithm 1).
    pub z_rel: Option<f64>,
    /// Samples per objective per iteration `S` (default 100).
    pub samples: Option<usize>,
    /// Relevance samples `S_rel` (default 100).
    pub relevance_samples: Option<usize>,
    /// Maximum number of iterations (default 200).
    pub max_iterations: Option<usize>,
    /// Convergence threshold `epsilon` (default `1e-3`).
    pub epsilon: Option<f64>,
    /// Variance floor after Eq. 5 (default `1e-10`).
    pub var_floor: Option<f64>,
    /// The covariance `optimize` learns: `"diag"` (default, the paper's) or
    /// `"full"` (PRO and RWR; docs/math.md, "Full-covariance PRO").
    pub cov: Option<CovChoice>,
}

/// 1-based line number of byte `offset` in `text`.
pub fn line_of_offset(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    let end = (0..=end)
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    text[..end].bytes().filter(|&b| b == b'\n').count() + 1
}

impl TaskFile {
    /// Read, parse and validate a task file.
    pub fn read(path: &Path) -> Result<TaskFile> {
        TaskFile::from_bytes(&crate::io::text::read_bytes(path)?, path)
    }

    /// Parse and validate a task file from its bytes (UTF-8 checked with a
    /// position); `path` names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<TaskFile> {
        if let Some(kind) = crate::io::text::sniff(bytes) {
            return Err(Error::parse(
                path,
                "file",
                format!("this is {kind}, but a task TOML file is expected"),
            ));
        }
        let text = crate::io::text::utf8(bytes, path)?;
        TaskFile::parse(text.trim_start_matches('\u{feff}'), path)
    }

    /// Parse and validate task-file text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<TaskFile> {
        let task: TaskFile = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => format!("line {}", line_of_offset(text, span.start)),
                None => "TOML".to_string(),
            };
            let message = e.message().trim().replace('\n', " ");
            Error::parse(path, location, format!("invalid task file: {message}"))
        })?;
        task.validate().map_err(|e| e.in_file(path))?;
        Ok(task)
    }

    /// Check every value that does not depend on the ProMP; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        crate::limits::check_size("steps", self.steps, crate::limits::MAX_STEPS, "MAX_STEPS")?;
        self.optim_config().validate()?;
        if self.objectives.is_empty() {
            return Err(Error::invalid(
                "objective",
                "no objectives: add at least one [[objective]] table",
            ));
        }
        check_specs(&self.objectives)?;
        self.objectives()?;
        Ok(())
    }

    /// The PRO settings: the file's values where given, the defaults
    /// ([`ProSettings::default`], those of [`OptimConfig::default`])
    /// otherwise.
    pub fn pro_settings(&self) -> ProSettings {
        ProSettings::from_keys(
            self.beta,
            self.samples,
            self.max_iterations,
            self.relevance_samples,
            self.sigma_rel2,
            self.z_rel,
            self.epsilon,
            self.cov,
        )
    }

    /// The optimizer settings: [`TaskFile::pro_settings`], the file's
    /// `var_floor` (default `1e-10`), and the trace of the mean that
    /// `optimize` reports.
    pub fn optim_config(&self) -> OptimConfig {
        let d = OptimConfig::default();
        OptimConfig {
            var_floor: self.var_floor.unwrap_or(d.var_floor),
            trace_mean: d.trace_mean,
            ..self.pro_settings().optim_config()
        }
    }

    /// The named objectives (docs/formats.md naming), without the DoF checks.
    pub fn objectives(&self) -> Result<Vec<Objective>> {
        objectives_from_specs(&self.objectives)
    }

    /// The objectives checked against a ProMP: `steps` must equal the ProMP's
    /// (docs/cli.md) and every objective's points and DoF indices must fit its
    /// DoFs. Errors name `path` and the field.
    pub fn objectives_for(&self, promp: &ProMp, path: &Path) -> Result<Vec<Objective>> {
        if self.steps != promp.steps {
            return Err(Error::invalid(
                "steps",
                format!(
                    "the task has steps = {}, but the ProMP has {} steps",
                    self.steps, promp.steps
                ),
            )
            .in_file(path));
        }
        let objs = self.objectives().map_err(|e| e.in_file(path))?;
        for (i, o) in objs.iter().enumerate() {
            let field = format!("objective[{i}]");
            o.kind
                .validate(promp.dofs, &field)
                .map_err(|e| e.in_file(path))?;
            for (j, t) in o.add.iter().enumerate() {
                t.kind
                    .validate(promp.dofs, &format!("{field}.add[{j}]"))
                    .map_err(|e| e.in_file(path))?;
            }
        }
        Ok(objs)
    }
}

/// The parameters each objective kind uses (besides `kind`, `name`,
/// `weight` and `add`).
fn parameters_of(kind: &str) -> Option<&'static [&'static str]> {
    Some(match kind {
        "start" | "end" => &["point"],
        "via" => &["point", "dofs"],
        "via_at" => &["point", "phase"],
        "walls" => &["env"],
        "clearance" => &["point", "clip", "dofs"],
        "length" | "jerk" => &["dofs"],
        "direct_path" => &["from", "to"],
        _ => return None,
    })
}

/// Checks of one objective spec that need no DoF count.
/// The checks of `[[objective]]` tables that need no ProMP: parameters the
/// kind uses, values within the limits, positive term weights, no names on
/// additive terms. Errors name `objective[i]` (and `.add[j]`).
pub(crate) fn check_specs(specs: &[ObjectiveSpec]) -> Result<()> {
    for (i, s) in specs.iter().enumerate() {
        let field = format!("objective[{i}]");
        check_spec(s, &field)?;
        for (j, a) in s.add.iter().enumerate() {
            let f = format!("{field}.add[{j}]");
            check_spec(a, &f)?;
            if let Some(w) = a.weight {
                if !(w.is_finite() && w > 0.0 && w <= crate::limits::MAX_ABS_VALUE) {
                    return Err(Error::invalid(
                        format!("{f}.weight"),
                        format!(
                            "must be a positive number of at most {:e}, got {w}",
                            crate::limits::MAX_ABS_VALUE
                        ),
                    ));
                }
            }
            if a.name.is_some() {
                return Err(Error::invalid(
                    format!("{f}.name"),
                    "an additive term has no name of its own (it is part of its objective)",
                ));
            }
        }
    }
    Ok(())
}

fn check_spec(s: &ObjectiveSpec, field: &str) -> Result<()> {
    if let Some(allowed) = parameters_of(&s.kind) {
        let given = [
            ("point", s.point.is_some()),
            ("dofs", s.dofs.is_some()),
            ("phase", s.phase.is_some()),
            ("clip", s.clip.is_some()),
            ("from", s.from.is_some()),
            ("to", s.to.is_some()),
            ("env", s.env.is_some()),
        ];
        if let Some((p, _)) = given.iter().find(|(p, g)| *g && !allowed.contains(p)) {
            return Err(Error::invalid(
                format!("{field}.{p}"),
                format!(
                    "objective kind {:?} does not use `{p}` (its parameters: {})",
                    s.kind,
                    allowed.join(", ")
                ),
            ));
        }
    }
    for (what, v) in [
        ("point", &s.point),
        ("from", &s.from),
        ("to", &s.to),
        ("env", &s.env),
    ] {
        if let Some(v) = v {
            if v.is_empty() {
                return Err(Error::invalid(
                    format!("{field}.{what}"),
                    "must not be empty",
                ));
            }
            crate::limits::check_values(&format!("{field}.{what}"), v)?;
        }
    }
    if let Some(ds) = &s.dofs {
        if let Some(d) = ds.iter().find(|&&d| d >= crate::limits::MAX_DOFS) {
            return Err(Error::invalid(
                format!("{field}.dofs"),
                format!(
                    "DoF index {d} is above the limit of {} DoFs (proguide::limits::MAX_DOFS)",
                    crate::limits::MAX_DOFS
                ),
            ));
        }
    }
    if let Some(c) = s.clip {
        if !(c.is_finite() && c > 0.0 && c <= crate::limits::MAX_ABS_VALUE) {
            return Err(Error::invalid(
                format!("{field}.clip"),
                format!("must be a positive number, got {c}"),
            ));
        }
    }
    if let Some(z) = s.phase {
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            return Err(Error::invalid(
                format!("{field}.phase"),
                format!("must be in [0, 1], got {z}"),
            ));
        }
    }
    if let Some(ds) = &s.dofs {
        if ds.is_empty() {
            return Err(Error::invalid(format!("{field}.dofs"), "must not be empty"));
        }
    }
    Ok(())
}
