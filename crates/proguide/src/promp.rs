//! Probabilistic Movement Primitives (docs/math.md; paper §3.1 and §4).
//!
//! A [`ProMp`] is a [`Basis`] plus a Gaussian over the weight vector, in
//! DoF-major order (all `N` weights of DoF 0, then DoF 1, ...). The trajectory
//! for weights `w` is `tau_d(t) = sum_n Phi[t, n] w[d N + n]`.

use crate::basis::{phase, Basis};
use crate::error::{check_finite, Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::linalg;

mod params;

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
        check_finite("demo", &self.points)?;
        let mut out = vec![0.0; steps * d];
        if rule == PhaseRule::Index {
            for t in 0..steps {
                let u = phase(t, steps) * (n - 1) as f64;
                let i0 = (u.floor() as usize).min(n - 2);
                let a = u - i0 as f64;
                for k in 0..d {
                    let p0 = self.points[i0 * d + k];
                    let p1 = self.points[(i0 + 1) * d + k];
                    out[t * d + k] = p0 + a * (p1 - p0);
                }
            }
        } else {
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
        }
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
        Ok(out)
    }
}

/// Check time stamps: `n` of them, finite, strictly increasing.
fn check_times(times: &[f64], n: usize) -> Result<()> {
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

/// Settings for fitting a ProMP to demonstrations (docs/math.md).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitConfig {
    /// Basis functions per DoF (`N`, default 10).
    pub basis: usize,
    /// Basis width `b` (default `0.7 / (N - 1)`).
    pub width: Option<f64>,
    /// Ridge parameter `lambda` (default `1e-6`).
    pub ridge: f64,
    /// Time steps `T` (default 100).
    pub steps: usize,
    /// How samples are placed on the phase axis before resampling (default
    /// [`PhaseRule::Index`], the paper's rule).
    pub phase: PhaseRule,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            basis: 10,
            width: None,
            ridge: 1e-6,
            steps: 100,
            phase: PhaseRule::Index,
        }
    }
}

impl FitConfig {
    /// Validate the settings (sizes within [`crate::limits`] before anything is
    /// allocated; a basis whose activations are finite at every step).
    /// Errors name the field: `basis.n`, `basis.width`, `ridge`, `steps`.
    pub fn validate(&self) -> Result<Basis> {
        let basis = self.validate_settings()?;
        basis.check_design(self.steps)?;
        Ok(basis)
    }

    /// [`FitConfig::validate`] without the design check (for callers that
    /// compute the design anyway: [`Basis::checked_design`]).
    fn validate_settings(&self) -> Result<Basis> {
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        crate::limits::check_size("steps", self.steps, crate::limits::MAX_STEPS, "MAX_STEPS")?;
        crate::limits::check_size("basis.n", self.basis, crate::limits::MAX_BASIS, "MAX_BASIS")?;
        crate::limits::checked_product(
            "steps",
            &[self.steps, self.basis],
            crate::limits::MAX_DESIGN_ENTRIES,
            "MAX_DESIGN_ENTRIES (steps x basis functions)",
        )?;
        if !(self.ridge.is_finite()
            && self.ridge >= 0.0
            && self.ridge <= crate::limits::MAX_ABS_VALUE)
        {
            return Err(Error::invalid(
                "ridge",
                format!(
                    "must be a finite number in [0, {:e}], got {}",
                    crate::limits::MAX_ABS_VALUE,
                    self.ridge
                ),
            ));
        }
        Basis::new(self.basis, self.width)
    }
}

/// Ridge-regression weights of demonstrations (docs/math.md): the solve
/// `w_d = (Phi^T Phi + lambda I)^-1 Phi^T y_d` is factored once (Cholesky) and
/// reused for every demonstration and DoF.
#[derive(Debug, Clone)]
pub struct WeightFitter {
    basis: Basis,
    steps: usize,
    phase: PhaseRule,
    phi: Vec<f64>,
    /// `(Phi^T Phi + lambda I)^-1 Phi^T`, `N x T`, computed by a Cholesky solve.
    projector: Vec<f64>,
}

impl WeightFitter {
    /// Prepare the regression for a configuration.
    pub fn new(config: &FitConfig) -> Result<Self> {
        let basis = config.validate_settings()?;
        let n = basis.n;
        let steps = config.steps;
        let phi = basis.checked_design(steps)?;
        let mut gram = vec![0.0; n * n];
        for t in 0..steps {
            let row = &phi[t * n..(t + 1) * n];
            for i in 0..n {
                for j in 0..n {
                    gram[i * n + j] += row[i] * row[j];
                }
            }
        }
        for i in 0..n {
            gram[i * n + i] += config.ridge;
        }
        // Phi^T as N x T.
        let mut phit = vec![0.0; n * steps];
        for t in 0..steps {
            for i in 0..n {
                phit[i * steps + t] = phi[t * n + i];
            }
        }
        let projector = linalg::spd_solve(
            &gram,
            n,
            &phit,
            steps,
            "ridge regression (Phi^T Phi + lambda I)",
        )
        .map_err(|_| {
            Error::invalid(
                "ridge",
                "Phi^T Phi + lambda I is not positive definite; increase --ridge",
            )
        })?;
        Ok(WeightFitter {
            basis,
            steps,
            phase: config.phase,
            phi,
            projector,
        })
    }

    /// The basis.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// The `T x N` design matrix.
    pub fn design(&self) -> &[f64] {
        &self.phi
    }

    /// Weights (length `D N`, DoF-major) of one demonstration.
    pub fn weights(&self, demo: &Demo) -> Result<Vec<f64>> {
        let y = demo.resample_with(self.steps, self.phase)?;
        let d = demo.dofs;
        let n = self.basis.n;
        let mut w = vec![0.0; d * n];
        for k in 0..d {
            for i in 0..n {
                let row = &self.projector[i * self.steps..(i + 1) * self.steps];
                w[k * n + i] = (0..self.steps).map(|t| row[t] * y[t * d + k]).sum();
            }
        }
        if let Some(i) = w.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "weights",
                format!("the ridge regression gives a non-finite weight {i} (values too large, or increase the ridge)"),
            ));
        }
        Ok(w)
    }
}

/// Sample mean and MLE covariance (divisor `M`) of weight vectors (row-major `M x W`).
pub fn mean_and_covariance(ws: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let m = ws.len();
    let dim = ws.first().map(|w| w.len()).unwrap_or(0);
    let mut mean = vec![0.0; dim];
    for w in ws {
        for (a, b) in mean.iter_mut().zip(w) {
            *a += b;
        }
    }
    for a in mean.iter_mut() {
        *a /= m as f64;
    }
    let mut cov = vec![0.0; dim * dim];
    for w in ws {
        for i in 0..dim {
            let di = w[i] - mean[i];
            for j in i..dim {
                cov[i * dim + j] += di * (w[j] - mean[j]);
            }
        }
    }
    for i in 0..dim {
        for j in i..dim {
            let v = cov[i * dim + j] / m as f64;
            cov[i * dim + j] = v;
            cov[j * dim + i] = v;
        }
    }
    (mean, cov)
}

/// Per-weight mean and variance (divisor = number of vectors), for the
/// environment-tagged statistics `mu_{w,m}`, `sigma^2_{w,m}` of paper §4.
pub fn mean_and_variance(ws: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let m = ws.len() as f64;
    let dim = ws.first().map(|w| w.len()).unwrap_or(0);
    let mut mean = vec![0.0; dim];
    for w in ws {
        for (a, b) in mean.iter_mut().zip(w) {
            *a += b / m;
        }
    }
    let mut var = vec![0.0; dim];
    for w in ws {
        for i in 0..dim {
            var[i] += (w[i] - mean[i]).powi(2) / m;
        }
    }
    (mean, var)
}

/// A trajectory distribution: basis, number of steps, DoFs and a weight Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub struct ProMp {
    /// The basis (shared by all DoFs).
    pub basis: Basis,
    /// Number of time steps `T`.
    pub steps: usize,
    /// Number of DoFs `D`.
    pub dofs: usize,
    /// DoF names (default `x0`, `x1`, ...).
    pub dof_names: Vec<String>,
    /// Gaussian over the `D N` weights (DoF-major).
    pub weights: Gaussian,
}

/// Default DoF names `x0, x1, ...`.
pub fn default_dof_names(d: usize) -> Vec<String> {
    (0..d).map(|i| format!("x{i}")).collect()
}

impl ProMp {
    /// Build and validate a ProMP.
    pub fn new(
        basis: Basis,
        steps: usize,
        dof_names: Vec<String>,
        weights: Gaussian,
    ) -> Result<Self> {
        let p = ProMp {
            basis,
            steps,
            dofs: dof_names.len(),
            dof_names,
            weights,
        };
        p.validate()?;
        Ok(p)
    }

    /// Check shapes (within [`crate::limits`]) and values.
    pub fn validate(&self) -> Result<()> {
        self.validate_fields()?;
        self.basis.check_design(self.steps)
    }

    /// [`ProMp::validate`] without the design check (for a basis whose
    /// design over `steps` was checked already).
    fn validate_fields(&self) -> Result<()> {
        crate::limits::check_promp_shape(
            self.dofs,
            self.basis.n,
            self.steps,
            matches!(self.weights.cov, Covariance::Full(_)),
        )?;
        self.basis.validate()?;
        if self.dofs == 0 {
            return Err(Error::invalid("dofs", "must be at least 1"));
        }
        if self.dof_names.len() != self.dofs {
            return Err(Error::invalid(
                "dof_names",
                format!("expected {} names, got {}", self.dofs, self.dof_names.len()),
            ));
        }
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        let w = self.dofs * self.basis.n;
        if self.weights.dim() != w {
            return Err(Error::invalid(
                "mean",
                format!(
                    "expected {w} weights (dofs {} x basis {}), got {}",
                    self.dofs,
                    self.basis.n,
                    self.weights.dim()
                ),
            ));
        }
        self.weights.validate()
    }

    /// Fit to demonstrations by ridge regression and MLE (docs/math.md, paper §3.1).
    ///
    /// All demonstrations must have the same number of DoFs and at least 2
    /// samples. One demonstration gives a zero covariance (allowed).
    pub fn fit(demos: &[Demo], dof_names: Option<Vec<String>>, config: &FitConfig) -> Result<Self> {
        if let Some(d) = demos.first().map(|d| d.dofs) {
            crate::limits::check_promp_shape(d, config.basis, config.steps, true)?;
        }
        let (fitter, ws) = fit_weights(demos, config)?;
        let (mean, cov) = mean_and_covariance(&ws);
        if cov.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "demos",
                "the covariance of the fitted weights is not finite (the values are too large)",
            ));
        }
        let d = demos[0].dofs;
        let names = dof_names.unwrap_or_else(|| default_dof_names(d));
        // The fitter checked the design over `config.steps` already.
        let p = ProMp {
            basis: fitter.basis.clone(),
            steps: config.steps,
            dofs: names.len(),
            dof_names: names,
            weights: Gaussian::new(mean, Covariance::Full(cov))?,
        };
        p.validate_fields()?;
        Ok(p)
    }

    /// Number of weights `D N`.
    pub fn num_weights(&self) -> usize {
        self.dofs * self.basis.n
    }

    /// The `T x N` design matrix.
    pub fn design(&self) -> Vec<f64> {
        self.basis.design(self.steps)
    }

    /// Trajectory (row-major `T x D`) for a weight vector.
    #[track_caller]
    pub fn trajectory(&self, w: &[f64]) -> Vec<f64> {
        assert_eq!(
            w.len(),
            self.num_weights(),
            "weight vector has the wrong length"
        );
        trajectory_from_design(&self.design(), self.steps, self.basis.n, self.dofs, w)
    }

    /// Mean trajectory (row-major `T x D`).
    pub fn mean_trajectory(&self) -> Vec<f64> {
        self.trajectory(&self.weights.mean)
    }

    /// The mean at phase `z` (clamped to `[0, 1]`), one value per DoF:
    /// `sum_n phi_n(z) mu_{d N + n}`.
    pub fn mean_trajectory_at(&self, z: f64) -> Vec<f64> {
        let a = self.basis.activations(z.clamp(0.0, 1.0));
        let n = self.basis.n;
        (0..self.dofs)
            .map(|d| {
                a.iter()
                    .zip(&self.weights.mean[d * n..(d + 1) * n])
                    .map(|(x, w)| x * w)
                    .sum()
            })
            .collect()
    }

    /// Per-step standard deviation of each DoF (row-major `T x D`), from the full covariance:
    /// `sd_d(t) = sqrt(phi_t^T Sigma_dd phi_t)`.
    pub fn std_trajectory(&self) -> Vec<f64> {
        let n = self.basis.n;
        let w = self.num_weights();
        let cov = self.weights.full_cov();
        let phi = self.design();
        let mut out = vec![0.0; self.steps * self.dofs];
        for t in 0..self.steps {
            let p = &phi[t * n..(t + 1) * n];
            for d in 0..self.dofs {
                let mut v = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        v += p[i] * cov[(d * n + i) * w + d * n + j] * p[j];
                    }
                }
                out[t * self.dofs + d] = v.max(0.0).sqrt();
            }
        }
        out
    }

    /// Full trajectory covariance `Psi Sigma_w Psi^T` (`T D x T D`, row-major,
    /// index `t * D + d`).
    pub fn trajectory_covariance(&self) -> Vec<f64> {
        let n = self.basis.n;
        let (t_, d_) = (self.steps, self.dofs);
        let w = self.num_weights();
        let cov = self.weights.full_cov();
        let phi = self.design();
        // B = Psi Sigma (TD x W), then B Psi^T.
        let mut b = vec![0.0; t_ * d_ * w];
        for t in 0..t_ {
            for d in 0..d_ {
                let row = (t * d_ + d) * w;
                for j in 0..w {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += phi[t * n + i] * cov[(d * n + i) * w + j];
                    }
                    b[row + j] = s;
                }
            }
        }
        let dim = t_ * d_;
        let mut out = vec![0.0; dim * dim];
        for r in 0..dim {
            for t in 0..t_ {
                for d in 0..d_ {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += b[r * w + d * n + i] * phi[t * n + i];
                    }
                    out[r * dim + t * d_ + d] = s;
                }
            }
        }
        linalg::symmetrize(&mut out, dim);
        out
    }

    /// Velocity `d tau / d z` per unit phase (row-major `T x D`) from the basis
    /// derivatives. Divide by the movement duration for velocity per second;
    /// multiply by `1 / (T - 1)` for displacement per step.
    pub fn velocity(&self, w: &[f64]) -> Vec<f64> {
        let n = self.basis.n;
        let mut out = vec![0.0; self.steps * self.dofs];
        for t in 0..self.steps {
            let dphi = self.basis.derivatives(phase(t, self.steps));
            for d in 0..self.dofs {
                out[t * self.dofs + d] = (0..n).map(|i| dphi[i] * w[d * n + i]).sum();
            }
        }
        out
    }

    /// Velocity per second (row-major `T x D`): [`ProMp::velocity`] divided by
    /// the movement's `duration` in seconds (the phase runs from 0 to 1 in
    /// that time, so `d tau / d t = (d tau / d z) / duration`).
    pub fn velocity_per_second(&self, w: &[f64], duration: f64) -> Result<Vec<f64>> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(
                "duration",
                format!("must be a positive number of seconds, got {duration}"),
            ));
        }
        if w.len() != self.num_weights() {
            return Err(Error::invalid(
                "weights",
                format!("expected {} weights, got {}", self.num_weights(), w.len()),
            ));
        }
        let mut v = self.velocity(w);
        for x in v.iter_mut() {
            *x /= duration;
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(
                "velocity",
                format!("value at step {} is not finite", i / self.dofs),
            ));
        }
        Ok(v)
    }

    /// Draw `k` weight vectors (row-major `k x D N`).
    pub fn sample_weights<R: rand::Rng + ?Sized>(&self, k: usize, rng: &mut R) -> Result<Vec<f64>> {
        self.weights.sample(k, rng)
    }

    /// Draw `k` trajectories (each row-major `T x D`).
    pub fn sample_trajectories<R: rand::Rng + ?Sized>(
        &self,
        k: usize,
        rng: &mut R,
    ) -> Result<Vec<Vec<f64>>> {
        let w = self.sample_weights(k, rng)?;
        let phi = self.design();
        let nw = self.num_weights();
        Ok(w.chunks(nw)
            .map(|wi| trajectory_from_design(&phi, self.steps, self.basis.n, self.dofs, wi))
            .collect())
    }

    /// `Psi` at phase `z` (`D N x D`, row-major): the activations block-wise.
    fn psi(&self, z: f64) -> Vec<f64> {
        let n = self.basis.n;
        let d_ = self.dofs;
        let a = self.basis.activations(z);
        let mut psi = vec![0.0; d_ * n * d_];
        for d in 0..d_ {
            for i in 0..n {
                psi[(d * n + i) * d_ + d] = a[i];
            }
        }
        psi
    }

    /// Condition on a via point (Paraschos et al.; docs/math.md): the trajectory
    /// passes through `y` (length `D`) at phase `z` with observation covariance
    /// `sigma_y` (row-major `D x D`; `None` = `1e-6 I`).
    ///
    /// `L = Sigma Psi (Sigma_y + Psi^T Sigma Psi)^-1`, `mu' = mu + L (y - Psi^T mu)`,
    /// `Sigma' = Sigma - L Psi^T Sigma`. The `D x D` system is solved by Cholesky.
    pub fn condition(&self, z: f64, y: &[f64], sigma_y: Option<&[f64]>) -> Result<ProMp> {
        let d_ = self.dofs;
        let w = self.num_weights();
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            return Err(Error::invalid(
                "phase",
                format!("must be in [0, 1], got {z}"),
            ));
        }
        if y.len() != d_ {
            return Err(Error::invalid(
                "point",
                format!("expected {d_} coordinates (one per DoF), got {}", y.len()),
            ));
        }
        check_finite("point", y)?;
        let default_sy: Vec<f64> = (0..d_ * d_)
            .map(|k| if k / d_ == k % d_ { 1e-6 } else { 0.0 })
            .collect();
        let sy = sigma_y.unwrap_or(&default_sy);
        if sy.len() != d_ * d_ {
            return Err(Error::invalid(
                "var",
                "observation covariance has the wrong size",
            ));
        }
        check_finite("var", sy)?;
        let sigma = self.weights.full_cov();
        let mu = &self.weights.mean;
        let psi = self.psi(z);
        // S Psi: W x D
        let mut sp = vec![0.0; w * d_];
        for i in 0..w {
            for k in 0..d_ {
                sp[i * d_ + k] = (0..w).map(|j| sigma[i * w + j] * psi[j * d_ + k]).sum();
            }
        }
        // G = Sigma_y + Psi^T S Psi: D x D
        let mut g = sy.to_vec();
        for a in 0..d_ {
            for b in 0..d_ {
                g[a * d_ + b] += (0..w)
                    .map(|i| psi[i * d_ + a] * sp[i * d_ + b])
                    .sum::<f64>();
            }
        }
        linalg::symmetrize(&mut g, d_);
        // L^T = G^-1 (S Psi)^T : D x W
        let mut spt = vec![0.0; d_ * w];
        for i in 0..w {
            for k in 0..d_ {
                spt[k * w + i] = sp[i * d_ + k];
            }
        }
        let lt = linalg::spd_solve(&g, d_, &spt, w, "conditioning (Sigma_y + Psi^T Sigma Psi)")
            .map_err(|_| {
                Error::invalid(
                    "var",
                    "Sigma_y + Psi^T Sigma Psi is not positive definite; use a positive observation variance",
                )
            })?;
        // residual r = y - Psi^T mu
        let r: Vec<f64> = (0..d_)
            .map(|k| y[k] - (0..w).map(|i| psi[i * d_ + k] * mu[i]).sum::<f64>())
            .collect();
        let new_mu: Vec<f64> = (0..w)
            .map(|i| mu[i] + (0..d_).map(|k| lt[k * w + i] * r[k]).sum::<f64>())
            .collect();
        // Sigma' = Sigma - L (S Psi)^T = Sigma - L^T^T spt
        let mut new_cov = sigma.clone();
        for i in 0..w {
            for j in 0..w {
                new_cov[i * w + j] -= (0..d_).map(|k| lt[k * w + i] * spt[k * w + j]).sum::<f64>();
            }
        }
        linalg::symmetrize(&mut new_cov, w);
        let mut out = self.clone();
        out.weights = Gaussian::new(new_mu, Covariance::Full(new_cov))?;
        Ok(out)
    }

    /// Condition on several via points in sequence.
    pub fn condition_many(
        &self,
        points: &[(f64, Vec<f64>)],
        sigma_y: Option<&[f64]>,
    ) -> Result<ProMp> {
        let mut p = self.clone();
        for (z, y) in points {
            p = p.condition(*z, y, sigma_y)?;
        }
        Ok(p)
    }
}

/// Fit weights for every demonstration; returns the fitter and the weight vectors.
pub fn fit_weights(demos: &[Demo], config: &FitConfig) -> Result<(WeightFitter, Vec<Vec<f64>>)> {
    if demos.is_empty() {
        return Err(Error::invalid("demos", "no demonstrations"));
    }
    let d = demos[0].dofs;
    if d == 0 {
        return Err(Error::invalid("demos", "demonstrations have no DoFs"));
    }
    crate::limits::check_size("dofs", d, crate::limits::MAX_DOFS, "MAX_DOFS")?;
    for (i, demo) in demos.iter().enumerate() {
        if demo.dofs != d {
            return Err(Error::invalid(
                format!("demo {i}"),
                format!("has {} DoFs, the first has {d}", demo.dofs),
            ));
        }
        if demo.len() < 2 {
            return Err(Error::invalid(
                format!("demo {i}"),
                format!("needs at least 2 samples, has {}", demo.len()),
            ));
        }
    }
    let fitter = WeightFitter::new(config)?;
    let ws = demos
        .iter()
        .enumerate()
        .map(|(i, demo)| fitter.weights(demo).map_err(|e| prefix(e, i)))
        .collect::<Result<Vec<_>>>()?;
    Ok((fitter, ws))
}

fn prefix(e: Error, i: usize) -> Error {
    match e {
        Error::Invalid { field, message } => Error::invalid(format!("demo {i}: {field}"), message),
        other => other,
    }
}

/// Trajectory (row-major `T x D`) from a design matrix and a DoF-major weight vector.
pub fn trajectory_from_design(
    phi: &[f64],
    steps: usize,
    n: usize,
    dofs: usize,
    w: &[f64],
) -> Vec<f64> {
    let mut out = vec![0.0; steps * dofs];
    for t in 0..steps {
        let p = &phi[t * n..(t + 1) * n];
        for d in 0..dofs {
            out[t * dofs + d] = p
                .iter()
                .zip(&w[d * n..(d + 1) * n])
                .map(|(a, b)| a * b)
                .sum();
        }
    }
    out
}

/// `(environment, per-weight mean, per-weight variance)` of one environment.
pub type EnvStatistics = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Environment-tagged per-environment statistics (paper §4): for each
/// environment the mean and per-weight variance of its demonstrations' weights
/// (divisor = number of demonstrations of that environment).
///
/// Every environment needs at least two demonstrations (one gives a zero
/// variance, which tells the GP that this environment's weights are known
/// exactly); see [`environment_statistics_with_floor`] to accept them.
pub fn environment_statistics(
    envs: &[(Vec<f64>, Vec<Demo>)],
    config: &FitConfig,
) -> Result<Vec<EnvStatistics>> {
    environment_statistics_with_floor(envs, config, None)
}

/// [`environment_statistics`] with an optional variance floor `V`: without
/// it, an environment with fewer than two demonstrations is an error naming
/// it (its index and environment vector); with it, such an environment is
/// accepted and its variances are floored at `V` (they are 0 otherwise).
/// Environments with two or more demonstrations are not changed by the floor.
pub fn environment_statistics_with_floor(
    envs: &[(Vec<f64>, Vec<Demo>)],
    config: &FitConfig,
    var_floor: Option<f64>,
) -> Result<Vec<EnvStatistics>> {
    if envs.is_empty() {
        return Err(Error::invalid("environments", "no environments"));
    }
    if let Some(v) = var_floor {
        if !(v.is_finite() && v > 0.0 && v <= crate::limits::MAX_ABS_VALUE) {
            return Err(Error::invalid(
                "var_floor",
                format!("the variance floor must be a positive number, got {v}"),
            ));
        }
    }
    let e_len = envs[0].0.len();
    let mut out = Vec::with_capacity(envs.len());
    for (m, (env, demos)) in envs.iter().enumerate() {
        if env.len() != e_len || e_len == 0 {
            return Err(Error::invalid(
                format!("environments[{m}].env"),
                format!(
                    "has length {}, expected {e_len} (and at least 1)",
                    env.len()
                ),
            ));
        }
        check_finite(&format!("environments[{m}].env"), env)?;
        if demos.len() < 2 && var_floor.is_none() {
            return Err(Error::invalid(
                format!("environments[{m}]"),
                format!(
                    "environment {m} (env = {env:?}) has {} demonstration{}: its per-weight variance \
                     needs at least 2 (give more demonstrations, or set an initial variance with --init-var)",
                    demos.len(),
                    if demos.len() == 1 { "" } else { "s" }
                ),
            ));
        }
        let (_, ws) = fit_weights(demos, config).map_err(|e| match e {
            Error::Invalid { field, message } => {
                Error::invalid(format!("environments[{m}].{field}"), message)
            }
            other => other,
        })?;
        let (mean, mut var) = mean_and_variance(&ws);
        if demos.len() < 2 {
            if let Some(v) = var_floor {
                var.iter_mut().for_each(|x| *x = x.max(v));
            }
        }
        if mean.iter().chain(&var).any(|x| !x.is_finite()) {
            return Err(Error::invalid(
                format!("environments[{m}]"),
                "the weight statistics are not finite (the values are too large)",
            ));
        }
        out.push((env.clone(), mean, var));
    }
    let w = out[0].1.len();
    if let Some(m) = out.iter().position(|o| o.1.len() != w) {
        return Err(Error::invalid(
            format!("environments[{m}].demos"),
            "DoF count differs from the first environment",
        ));
    }
    Ok(out)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn line_demo(a: f64, n: usize) -> Demo {
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64;
                vec![s, a * s * s]
            })
            .collect();
        Demo::from_rows(&rows).unwrap()
    }

    #[test]
    fn resample_interpolates_over_index() {
        let d = Demo::from_rows(&[vec![0.0], vec![1.0], vec![4.0]]).unwrap();
        let r = d.resample(5).unwrap();
        assert_eq!(r, vec![0.0, 0.5, 1.0, 2.5, 4.0]);
        assert!(Demo::from_rows(&[vec![1.0]]).unwrap().resample(5).is_err());
    }

    #[test]
    fn fit_mean_and_mle_covariance() {
        let demos: Vec<Demo> = [0.5, 1.0, 1.5].iter().map(|&a| line_demo(a, 150)).collect();
        let cfg = FitConfig::default();
        let p = ProMp::fit(&demos, None, &cfg).unwrap();
        let (_, ws) = fit_weights(&demos, &cfg).unwrap();
        // MLE covariance uses divisor M = 3.
        let w0 = p.num_weights();
        let i = 15; // a weight of DoF 1
        let m: f64 = ws.iter().map(|w| w[i]).sum::<f64>() / 3.0;
        let v: f64 = ws.iter().map(|w| (w[i] - m).powi(2)).sum::<f64>() / 3.0;
        assert!((p.weights.mean[i] - m).abs() < 1e-12);
        assert!((p.weights.full_cov()[i * w0 + i] - v).abs() < 1e-12);
        // The mean trajectory reproduces the mean demonstration (a = 1), up to the
        // normalized basis' representation error: about 1 % of the range at the
        // ends (the normalized Gaussians flatten there), far less inside.
        let mt = p.mean_trajectory();
        for (t, tol) in [(0, 2e-2), (30, 2e-3), (50, 2e-3), (70, 2e-3), (99, 2e-2)] {
            let s = t as f64 / 99.0;
            assert!((mt[t * 2] - s).abs() < tol, "x at {t}: {}", mt[t * 2]);
            assert!(
                (mt[t * 2 + 1] - s * s).abs() < tol,
                "y at {t}: {}",
                mt[t * 2 + 1]
            );
        }
    }

    #[test]
    fn conditioning_passes_through_point() {
        let demos: Vec<Demo> = [0.2, 0.7, 1.0, 1.4, 2.0]
            .iter()
            .map(|&a| line_demo(a, 120))
            .collect();
        let p = ProMp::fit(&demos, None, &FitConfig::default()).unwrap();
        let c = p.condition(0.5, &[0.5, 0.6], None).unwrap();
        let pos: Vec<f64> = {
            let a = c.basis.activations(0.5);
            let n = c.basis.n;
            (0..2)
                .map(|d| (0..n).map(|i| a[i] * c.weights.mean[d * n + i]).sum())
                .collect()
        };
        assert!((pos[1] - 0.6).abs() < 1e-3, "y at z=0.5: {}", pos[1]);
        assert!(p.condition(1.5, &[0.0, 0.0], None).is_err());
        assert!(p.condition(0.5, &[0.0], None).is_err());
    }

    #[test]
    fn std_matches_trajectory_covariance_diagonal() {
        let demos: Vec<Demo> = [0.2, 0.7, 1.3].iter().map(|&a| line_demo(a, 50)).collect();
        let cfg = FitConfig {
            steps: 20,
            basis: 5,
            ..FitConfig::default()
        };
        let p = ProMp::fit(&demos, None, &cfg).unwrap();
        let sd = p.std_trajectory();
        let c = p.trajectory_covariance();
        let dim = 40;
        for k in 0..dim {
            assert!((sd[k].powi(2) - c[k * dim + k]).abs() < 1e-12);
        }
    }

    #[test]
    fn velocity_matches_finite_differences_of_mean() {
        let demos: Vec<Demo> = [0.5, 1.0].iter().map(|&a| line_demo(a, 80)).collect();
        let p = ProMp::fit(&demos, None, &FitConfig::default()).unwrap();
        let v = p.velocity(&p.weights.mean);
        let m = p.mean_trajectory();
        let dz = 1.0 / 99.0;
        for t in 10..90 {
            for d in 0..2 {
                let fd = (m[(t + 1) * 2 + d] - m[(t - 1) * 2 + d]) / (2.0 * dz);
                assert!(
                    (fd - v[t * 2 + d]).abs() < 1e-2 * (1.0 + fd.abs()),
                    "t={t} d={d}"
                );
            }
        }
    }

    #[test]
    fn fit_rejects_bad_demonstrations() {
        let cfg = FitConfig::default();
        assert!(ProMp::fit(&[], None, &cfg).is_err());
        let ragged = vec![
            line_demo(1.0, 10),
            Demo::from_rows(&[vec![0.0], vec![1.0]]).unwrap(),
        ];
        let e = ProMp::fit(&ragged, None, &cfg).unwrap_err().to_string();
        assert!(e.contains("demo 1"), "{e}");
        let nan = Demo::from_rows(&[vec![0.0, f64::NAN], vec![1.0, 1.0]]).unwrap();
        assert!(ProMp::fit(&[nan], None, &cfg).is_err());
        let bad_basis = FitConfig {
            basis: 1,
            ..cfg.clone()
        };
        assert!(ProMp::fit(&[line_demo(1.0, 10)], None, &bad_basis).is_err());
        // One demonstration: zero covariance, allowed.
        let one = ProMp::fit(&[line_demo(1.0, 10)], None, &cfg).unwrap();
        assert!(one.weights.full_cov().iter().all(|&c| c == 0.0));
    }
}
