//! The optimizer as a value: an algorithm and its settings, built once and
//! run on any cost model (the front door to [`super::optimize`]).

use super::{optimize, Algo, NoObserver, Observer, OptimConfig, OptimResult};
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::objective::CostModel;
use crate::relevance::RelevanceConfig;
use crate::rng::Rng;

/// PRO (paper Algorithm 2: relevance of Algorithm 1, rewards of Eq. 2,
/// updates of Eqs. 4–5), RWR or RWPO with its settings.
///
/// ```
/// use proguide::prelude::*;
///
/// // Move the mean of a 2-D Gaussian over a line's two weights toward the
/// // end point (1, 1) of a straight-line ProMP with one basis function.
/// let promp = ProMp::params().basis(3).steps(20).fit(&[
///     Demo::from_rows(&(0..20).map(|i| { let s = i as f64 / 19.0; vec![s, 0.9 * s] }).collect::<Vec<_>>())?,
///     Demo::from_rows(&(0..20).map(|i| { let s = i as f64 / 19.0; vec![s, 1.1 * s] }).collect::<Vec<_>>())?,
/// ])?;
/// let cost = TrajectoryCost::new(promp.basis(), promp.steps(), 2,
///     vec![Objective::new(Kind::End { point: vec![1.0, 1.3] })])?;
/// let pro = Optimizer::pro().beta(50.0).samples(50).iterations(100);
/// let result = pro.run(&cost, promp.weights(), &mut proguide::rng::stream(0, "doc", 0))?;
/// assert!(cost.evaluate_all(&result.distribution.mean)[0] < cost.evaluate_all(&promp.weights().mean)[0]);
/// # Ok::<(), proguide::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Optimizer {
    algo: Algo,
    config: OptimConfig,
}

impl Optimizer {
    /// `algo` with the default settings ([`OptimConfig::default`]).
    pub fn new(algo: Algo) -> Self {
        Optimizer {
            algo,
            config: OptimConfig::default(),
        }
    }

    /// PRO with the default settings.
    pub fn pro() -> Self {
        Self::new(Algo::Pro)
    }

    /// Reward-weighted regression (relevance 1 everywhere).
    pub fn rwr() -> Self {
        Self::new(Algo::Rwr)
    }

    /// RWPO (relevance learned once).
    pub fn rwpo() -> Self {
        Self::new(Algo::Rwpo)
    }

    /// Replace every setting.
    pub fn config(mut self, config: OptimConfig) -> Self {
        self.config = config;
        self
    }

    /// Reward temperature `beta` of Eq. 2 (`R = exp(-beta o)`).
    pub fn beta(mut self, beta: f64) -> Self {
        self.config.beta = beta;
        self
    }

    /// Samples per objective per iteration (`S`).
    pub fn samples(mut self, samples: usize) -> Self {
        self.config.samples = samples;
        self
    }

    /// Maximum number of iterations.
    pub fn iterations(mut self, iterations: usize) -> Self {
        self.config.max_iterations = iterations;
        self
    }

    /// Convergence threshold `epsilon` on the spread of sampled objective values.
    pub fn epsilon(mut self, epsilon: f64) -> Self {
        self.config.epsilon = epsilon;
        self
    }

    /// Relevance settings (Algorithm 1).
    pub fn relevance(mut self, relevance: RelevanceConfig) -> Self {
        self.config.relevance = relevance;
        self
    }

    /// Learn a full covariance instead of the paper's diagonal one (PRO, RWR).
    pub fn full_covariance(mut self, full: bool) -> Self {
        self.config.full_covariance = full;
        self
    }

    /// The algorithm.
    pub fn algo(&self) -> Algo {
        self.algo
    }

    /// The settings.
    pub fn settings(&self) -> &OptimConfig {
        &self.config
    }

    /// Check the settings (the errors name the field) without running.
    pub fn check(&self) -> Result<()> {
        self.config.validate()
    }

    /// Optimize `start` for `cost`; the settings are checked first.
    pub fn run(
        &self,
        cost: &dyn CostModel,
        start: &Gaussian,
        rng: &mut Rng,
    ) -> Result<OptimResult> {
        optimize(cost, start, self.algo, &self.config, rng, &mut NoObserver)
    }

    /// [`Optimizer::run`], reporting every iteration to `observer` (a closure
    /// taking an [`super::IterationRecord`] is an observer).
    pub fn run_observed(
        &self,
        cost: &dyn CostModel,
        start: &Gaussian,
        rng: &mut Rng,
        observer: &mut dyn Observer,
    ) -> Result<OptimResult> {
        optimize(cost, start, self.algo, &self.config, rng, observer)
    }
}

impl From<Algo> for Optimizer {
    fn from(algo: Algo) -> Self {
        Optimizer::new(algo)
    }
}
