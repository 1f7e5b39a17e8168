//! Checked fit parameters, linfa style: `ProMp::params()`, setters, then
//! `fit` (the front door to [`ProMp::fit`], paper Eq. 1).

use super::{Demo, FitConfig, PhaseRule, ProMp};
use crate::error::Result;

impl ProMp {
    /// The fit parameters with their defaults (10 basis functions per DoF,
    /// width `0.7 / (N - 1)`, ridge `1e-6`, 100 steps, the paper's phase
    /// rule), to be set and then fitted:
    ///
    /// ```
    /// use proguide::prelude::*;
    /// let demos: Vec<Demo> = [0.9, 1.1]
    ///     .iter()
    ///     .map(|a| Demo::from_rows(&(0..30).map(|i| vec![a * i as f64 / 29.0]).collect::<Vec<_>>()))
    ///     .collect::<Result<_>>()?;
    /// let promp = ProMp::params().basis(8).ridge(1e-8).fit(&demos)?;
    /// assert_eq!((promp.basis().n(), promp.steps(), promp.dofs()), (8, 100, 1));
    /// // Bad settings are one error naming the field, before any work.
    /// let e = ProMp::params().basis(0).fit(&demos).unwrap_err();
    /// assert!(e.to_string().starts_with("basis.n"));
    /// # Ok::<(), proguide::Error>(())
    /// ```
    pub fn params() -> FitConfig {
        FitConfig::default()
    }
}

impl FitConfig {
    /// Basis functions per DoF (`N`).
    pub fn basis(mut self, n: usize) -> Self {
        self.basis = n;
        self
    }

    /// Basis width `b` (default `0.7 / (N - 1)`).
    pub fn width(mut self, b: f64) -> Self {
        self.width = Some(b);
        self
    }

    /// Ridge parameter `lambda` of the per-demonstration fit.
    pub fn ridge(mut self, lambda: f64) -> Self {
        self.ridge = lambda;
        self
    }

    /// Time steps `T` of the resampled trajectories.
    pub fn steps(mut self, steps: usize) -> Self {
        self.steps = steps;
        self
    }

    /// How samples are placed on the phase axis before resampling.
    pub fn phase(mut self, rule: PhaseRule) -> Self {
        self.phase = rule;
        self
    }

    /// Check the settings and fit a ProMP to `demos` (DoFs unnamed; see
    /// [`ProMp::fit`] for names).
    pub fn fit(&self, demos: &[Demo]) -> Result<ProMp> {
        ProMp::fit(demos, None, self)
    }

    /// [`FitConfig::fit`] with DoF names (one per DoF).
    pub fn fit_named(&self, demos: &[Demo], dof_names: Vec<String>) -> Result<ProMp> {
        ProMp::fit(demos, Some(dof_names), self)
    }
}
