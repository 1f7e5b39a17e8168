//! Fitting a ProMP to demonstrations (docs/math.md, paper §3.1): ridge
//! regression of each demonstration's weights, their mean and MLE
//! covariance, and the per-environment statistics of paper §4.

use super::*;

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
    pub(super) fn validate_settings(&self) -> Result<Basis> {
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
    /// `((Phi^T Phi + lambda I)^-1 Phi^T)^T`, `T x N` (row `t` holds the
    /// `N` coefficients of sample `t`), computed by a Cholesky solve.
    projector_t: Vec<f64>,
}

impl WeightFitter {
    /// Prepare the regression for a configuration.
    pub fn new(config: &FitConfig) -> Result<Self> {
        let basis = config.validate_settings()?;
        let n = basis.n;
        let steps = config.steps;
        let phi = basis.checked_design(steps)?;
        // The upper triangle, mirrored: entry (j, i) would add the same
        // products in the same order.
        let mut gram = vec![0.0; n * n];
        for t in 0..steps {
            let row = &phi[t * n..(t + 1) * n];
            for i in 0..n {
                let ri = row[i];
                for (g, rj) in gram[i * n + i..(i + 1) * n].iter_mut().zip(&row[i..]) {
                    *g += ri * rj;
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                gram[i * n + j] = gram[j * n + i];
            }
        }
        for i in 0..n {
            gram[i * n + i] += config.ridge;
        }
        // projector = (Phi^T Phi + lambda I)^-1 Phi^T by the Cholesky solve
        // of `linalg::spd_solve`, with two differences that leave the numbers
        // as they are: the right-hand side Phi^T is read from `phi` as it is
        // (row-major T x N is column-major N x T), and the solve runs on this
        // thread (its columns are independent; waking a thread pool for a
        // 10 x 1000 solve costs more than the solve).
        let llt = linalg::view(&gram, n, n)
            .to_owned()
            .llt(faer::Side::Lower)
            .map_err(|_| {
                Error::invalid(
                    "ridge",
                    "Phi^T Phi + lambda I is not positive definite; increase --ridge",
                )
            })?;
        let mut x = faer::MatRef::from_column_major_slice(&phi, n, steps).to_owned();
        let par = faer::Par::Seq;
        let mut mem = faer::dyn_stack::MemBuffer::new(
            faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(n, steps, par),
        );
        faer::linalg::cholesky::llt::solve::solve_in_place_with_conj(
            llt.L(),
            faer::Conj::No,
            x.as_mut(),
            par,
            faer::dyn_stack::MemStack::new(&mut mem),
        );
        // Its transpose, T x N: row t holds the coefficients of sample t.
        let mut projector_t = vec![0.0; steps * n];
        for (t, row) in projector_t.chunks_exact_mut(n).enumerate() {
            for (i, v) in row.iter_mut().enumerate() {
                *v = x[(i, t)];
            }
        }
        Ok(WeightFitter {
            basis,
            steps,
            phase: config.phase,
            phi,
            projector_t,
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
        self.weights_cached(demo, &mut Vec::new())
    }

    /// [`WeightFitter::weights`], with the resampling stencils of the index
    /// phase rule kept in `stencils` by demonstration length (demonstrations
    /// of one length share one; the numbers are the same).
    fn weights_cached(
        &self,
        demo: &Demo,
        stencils: &mut Vec<(usize, Vec<(usize, f64)>)>,
    ) -> Result<Vec<f64>> {
        let len = demo.len();
        let y = if self.phase == PhaseRule::Index && len >= 2 {
            let i = match stencils.iter().position(|(m, _)| *m == len) {
                Some(i) => i,
                None => {
                    stencils.push((len, index_stencil(len, self.steps)));
                    stencils.len() - 1
                }
            };
            demo.resample_on(&stencils[i].1)?
        } else {
            demo.resample_with(self.steps, self.phase)?
        };
        let d = demo.dofs;
        let n = self.basis.n;
        // w[k N + i] = sum_t P[i, t] y[t, k], each sum in the order of t
        // (from -0.0, as `Iterator::sum` starts), all `D N` of them in one
        // pass over the samples: the sums are independent, so they need not
        // wait for each other's additions.
        let mut w = vec![-0.0; d * n];
        for (p, yt) in self.projector_t.chunks_exact(n).zip(y.chunks_exact(d)) {
            for (wk, &v) in w.chunks_exact_mut(n).zip(yt) {
                for (a, c) in wk.iter_mut().zip(p) {
                    *a += c * v;
                }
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

impl ProMp {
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
            basis: std::sync::Arc::new(fitter.basis.clone()),
            steps: config.steps,
            dofs: names.len(),
            dof_names: std::sync::Arc::new(names),
            weights: Gaussian::new(mean, Covariance::Full(cov))?,
        };
        p.validate_fields()?;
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
    let mut stencils = Vec::new();
    let ws = demos
        .iter()
        .enumerate()
        .map(|(i, demo)| {
            fitter
                .weights_cached(demo, &mut stencils)
                .map_err(|e| prefix(e, i))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((fitter, ws))
}

pub(super) fn prefix(e: Error, i: usize) -> Error {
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
