//! Demonstrations: samples of several DoFs, time stamps, phases and
//! resampling onto `T` steps (the input of the fit).

use super::*;

/// One demonstration: `n` samples of `D` DoFs (row-major `n x D`), with
/// optional time stamps.
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// Number of DoFs.
    pub dofs: usize,
    /// Samples, row-major `n x dofs`, in time order.
    pub points: Vec<f64>,
    /// Time stamps of the samples (`n` strictly increasing values), when the
    /// source has them (the CSV `t` column, a dataset's `times`). Used by
    /// [`PhaseRule::Time`]; [`PhaseRule::Index`] ignores them.
    pub times: Option<Vec<f64>>,
}

/// How a demonstration's samples are placed on the phase axis before
/// resampling (docs/math.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseRule {
    /// Sample `i` of `n` is at phase `i / (n - 1)` (the paper's rule; time
    /// stamps only order the samples).
    #[default]
    Index,
    /// Sample `i` is at phase `(t_i - t_0) / (t_{n-1} - t_0)` of its time
    /// stamps: right for recordings sampled unevenly. Needs time stamps.
    Time,
}

impl PhaseRule {
    /// The name used on the command line (`index`, `time`).
    pub fn name(&self) -> &'static str {
        match self {
            PhaseRule::Index => "index",
            PhaseRule::Time => "time",
        }
    }
}

impl std::str::FromStr for PhaseRule {
    type Err = Error;
    /// `index` or `time` (as on the command line).
    fn from_str(s: &str) -> Result<PhaseRule> {
        match s {
            "index" => Ok(PhaseRule::Index),
            "time" => Ok(PhaseRule::Time),
            other => Err(Error::invalid(
                "phase",
                format!("unknown phase rule {other:?} (expected index or time)"),
            )),
        }
    }
}

impl Demo {
    /// A demonstration from rows of `D` values (no time stamps).
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Demo> {
        let dofs = rows.first().map(|r| r.len()).unwrap_or(0);
        if let Some(i) = rows.iter().position(|r| r.len() != dofs) {
            return Err(Error::invalid(
                "demo",
                format!("sample {i} has {} values, expected {dofs}", rows[i].len()),
            ));
        }
        Ok(Demo {
            dofs,
            points: rows.iter().flatten().copied().collect(),
            times: None,
        })
    }

    /// A 2-D demonstration from points (no time stamps).
    pub fn from_points2(points: &[[f64; 2]]) -> Demo {
        Demo {
            dofs: 2,
            points: points.iter().flatten().copied().collect(),
            times: None,
        }
    }

    /// The same demonstration with time stamps: one per sample, finite and
    /// strictly increasing (errors name the first offending index).
    pub fn with_times(mut self, times: Vec<f64>) -> Result<Demo> {
        check_times(&times, self.len())?;
        self.times = Some(times);
        Ok(self)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len().checked_div(self.dofs).unwrap_or(0)
    }

    /// True if there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The first sample (`D` values), if any.
    pub fn first_point(&self) -> Option<&[f64]> {
        self.points.get(..self.dofs).filter(|_| self.dofs > 0)
    }

    /// Resample to `steps` samples by linear interpolation over the sample index
    /// normalized to `i / (n - 1)` (docs/math.md). Needs `n >= 2`. Row-major `steps x D`.
    pub fn resample(&self, steps: usize) -> Result<Vec<f64>> {
        self.resample_with(steps, PhaseRule::Index)
    }

    /// The phase of every sample under `rule`: `i / (n - 1)`, or
    /// `(t_i - t_0) / (t_{n-1} - t_0)` of the time stamps.
    pub fn phases(&self, rule: PhaseRule) -> Result<Vec<f64>> {
        let n = self.len();
        if n < 2 {
            return Err(Error::invalid(
                "demo",
                format!("a demonstration needs at least 2 samples, got {n}"),
            ));
        }
        match rule {
            PhaseRule::Index => Ok((0..n).map(|i| phase(i, n)).collect()),
            PhaseRule::Time => {
                let t = self.times.as_ref().ok_or_else(|| {
                    Error::invalid(
                        "times",
                        "the phase rule `time` needs time stamps, and this demonstration has none \
                         (NPY files and datasets without \"times\" carry none; use the phase rule `index`)",
                    )
                })?;
                check_times(t, n)?;
                let (t0, span) = (t[0], t[n - 1] - t[0]);
                Ok(t.iter()
                    .enumerate()
                    .map(|(i, &ti)| if i == n - 1 { 1.0 } else { (ti - t0) / span })
                    .collect())
            }
        }
    }

    /// Resample to `steps` samples by linear interpolation over the phases of
    /// `rule` ([`Demo::phases`]). Needs `n >= 2`. Row-major `steps x D`.
    pub fn resample_with(&self, steps: usize, rule: PhaseRule) -> Result<Vec<f64>> {
        let n = self.len();
        let d = self.dofs;
        if n < 2 {
            return Err(Error::invalid(
                "demo",
                format!("a demonstration needs at least 2 samples, got {n}"),
            ));
        }
        if rule == PhaseRule::Index {
            return self.resample_on(&index_stencil(n, steps));
        }
        check_finite("demo", &self.points)?;
        let mut out = vec![0.0; steps * d];
        let s = self.phases(rule)?;
        let mut i0 = 0;
        for t in 0..steps {
            let z = phase(t, steps);
            while i0 < n - 2 && s[i0 + 1] <= z {
                i0 += 1;
            }
            let width = s[i0 + 1] - s[i0];
            let a = if width > 0.0 {
                ((z - s[i0]) / width).clamp(0.0, 1.0)
            } else {
                1.0
            };
            for k in 0..d {
                let p0 = self.points[i0 * d + k];
                let p1 = self.points[(i0 + 1) * d + k];
                out[t * d + k] = p0 + a * (p1 - p0);
            }
        }
        check_resampled(&out, d)?;
        Ok(out)
    }

    /// Resample by linear interpolation at the points of a stencil of
    /// [`index_stencil`] made for this demonstration's length (`n >= 2`):
    /// one row of `D` values per entry.
    pub(super) fn resample_on(&self, stencil: &[(usize, f64)]) -> Result<Vec<f64>> {
        check_finite("demo", &self.points)?;
        let d = self.dofs;
        let mut out = vec![0.0; stencil.len() * d];
        for (row, &(i0, a)) in out.chunks_exact_mut(d.max(1)).zip(stencil) {
            for (k, o) in row.iter_mut().enumerate() {
                let p0 = self.points[i0 * d + k];
                let p1 = self.points[(i0 + 1) * d + k];
                *o = p0 + a * (p1 - p0);
            }
        }
        check_resampled(&out, d)?;
        Ok(out)
    }
}

/// Where step `t` of `steps` falls among `n >= 2` samples under the index
/// phase rule: `(i0, a)`, the sample before it and the fraction of the way
/// to the next (docs/math.md). The same for every demonstration of length
/// `n`, so a fit computes it once per length.
pub(super) fn index_stencil(n: usize, steps: usize) -> Vec<(usize, f64)> {
    (0..steps)
        .map(|t| {
            let u = phase(t, steps) * (n - 1) as f64;
            let i0 = (u.floor() as usize).min(n - 2);
            (i0, u - i0 as f64)
        })
        .collect()
}

/// The error for a resampled value that is not finite.
fn check_resampled(out: &[f64], d: usize) -> Result<()> {
    if let Some(i) = out.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "demo",
            format!(
                "resampling gives a non-finite value at step {} (DoF {}): the values are too large",
                i / d.max(1),
                i % d.max(1)
            ),
        ));
    }
    Ok(())
}

/// Check time stamps: `n` of them, finite, strictly increasing.
pub(super) fn check_times(times: &[f64], n: usize) -> Result<()> {
    if times.len() != n {
        return Err(Error::invalid(
            "times",
            format!("has {} time stamps for {n} samples", times.len()),
        ));
    }
    for (i, &t) in times.iter().enumerate() {
        crate::limits::check_value(t).map_err(|m| Error::invalid(format!("times[{i}]"), m))?;
        if i > 0 && !(t > times[i - 1]) {
            return Err(Error::invalid(
                format!("times[{i}]"),
                format!(
                    "time {t} does not increase (the previous sample has {}): time stamps must be strictly increasing",
                    times[i - 1]
                ),
            ));
        }
    }
    if n >= 2 && !(times[n - 1] - times[0]).is_finite() {
        return Err(Error::invalid("times", "the time span is not finite"));
    }
    Ok(())
}

/// Count the demonstrations whose first point lies farther than `tol`
/// (Euclidean distance) from `start` (one value per DoF).
pub fn count_far_from_start(demos: &[Demo], start: &[f64], tol: f64) -> Result<usize> {
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(Error::invalid(
            "tolerance",
            format!("must be a finite number >= 0, got {tol}"),
        ));
    }
    check_finite("start", start)?;
    let mut far = 0;
    for (i, d) in demos.iter().enumerate() {
        let p = d
            .first_point()
            .ok_or_else(|| Error::invalid(format!("demos[{i}]"), "has no samples"))?;
        if p.len() != start.len() {
            return Err(Error::invalid(
                "start",
                format!(
                    "has {} values, but demonstration {i} has {} DoFs",
                    start.len(),
                    p.len()
                ),
            ));
        }
        let d2: f64 = p.iter().zip(start).map(|(a, b)| (a - b) * (a - b)).sum();
        if d2.sqrt() > tol {
            far += 1;
        }
    }
    Ok(far)
}
