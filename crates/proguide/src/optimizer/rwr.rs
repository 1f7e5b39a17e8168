//! RWR with a full covariance: Eq. 4 with full `C`, run in the one loop of
//! `run`.

use super::run::{self, Pass, Step};
use super::{check_values, reward_weights, Observer, OptimConfig, OptimResult};
use crate::error::Result;
use crate::gaussian::{Covariance, Gaussian};
use crate::objective::CostModel;
use crate::rng::Rng;

/// RWR with a full covariance: Eq. 4 with full `C` (old mean), sampling from
/// the full Gaussian (eigendecomposition, so a rank-deficient `C` is fine).
/// The diagonal is floored at `var_floor`.
pub(super) fn optimize_rwr_full(
    model: &dyn CostModel,
    init: &Gaussian,
    cfg: &OptimConfig,
    rng: &mut Rng,
    observer: &mut dyn Observer,
    names: &[String],
) -> Result<OptimResult> {
    let dim = init.dim();
    let k_obj = names.len();
    let g = Gaussian::new(init.mean.clone(), Covariance::Full(init.full_cov()))?;
    let s = cfg.samples;
    let mut step = RwrFullStep {
        cfg,
        rng,
        g,
        samples: vec![0.0; s * dim],
        values: vec![0.0; s],
        rewards: vec![0.0; s],
        z: vec![0.0; dim],
        var: Vec::new(),
    };
    let (iterations, stopped, trace) = run::run(model, cfg, names, observer, &mut step)?;
    Ok(OptimResult {
        distribution: step.g,
        iterations,
        stopped,
        trace,
        rwpo_relevance: None,
        last_relevance: vec![None; k_obj],
    })
}

/// The state of full-covariance RWR.
struct RwrFullStep<'a> {
    cfg: &'a OptimConfig,
    rng: &'a mut Rng,
    g: Gaussian,
    samples: Vec<f64>,
    values: Vec<f64>,
    rewards: Vec<f64>,
    z: Vec<f64>,
    var: Vec<f64>,
}

impl Step for RwrFullStep<'_> {
    #[allow(clippy::needless_range_loop)]
    fn objective(&mut self, k: usize, name: &str, pass: &mut Pass<'_>) -> Result<()> {
        let (model, it, cfg) = (pass.model, pass.it, self.cfg);
        let dim = self.g.mean.len();
        let sampler = self.g.sampler()?;
        for row in self.samples.chunks_exact_mut(dim) {
            sampler.sample_into(self.rng, &mut self.z, row);
        }
        model.evaluate(k, &self.samples, &mut self.values, &mut pass.eval_ws);
        check_values(name, "the sampled value", it, &self.values)?;
        let rsum = reward_weights(&self.values, cfg.beta, &mut self.rewards, name)?;
        let old = self.g.mean.clone();
        let mut mean = vec![0.0; dim];
        for (row, r) in self.samples.chunks_exact(dim).zip(&self.rewards) {
            for n in 0..dim {
                mean[n] += r * row[n] / rsum;
            }
        }
        let mut c = vec![0.0; dim * dim];
        for (row, r) in self.samples.chunks_exact(dim).zip(&self.rewards) {
            for i in 0..dim {
                let di = row[i] - old[i];
                for j in i..dim {
                    c[i * dim + j] += r * di * (row[j] - old[j]) / rsum;
                }
            }
        }
        for i in 0..dim {
            for j in 0..i {
                c[i * dim + j] = c[j * dim + i];
            }
            c[i * dim + i] = c[i * dim + i].max(cfg.var_floor);
        }
        check_values(name, "the updated mean", it, &mean)?;
        check_values(name, "the updated covariance", it, &c)?;
        self.g = Gaussian::new(mean, Covariance::Full(c))?;
        pass.sampled(name, &self.values, None, k);
        Ok(())
    }

    fn mean_var(&mut self) -> (&[f64], &[f64]) {
        self.var = self.g.variances();
        (&self.g.mean, &self.var)
    }
}
