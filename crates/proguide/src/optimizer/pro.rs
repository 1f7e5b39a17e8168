//! PRO (paper Algorithm 2): the diagonal loop shared with RWR and RWPO
//! (Eq. 2 sampling, Eqs. 3–5 update) and full-covariance PRO (docs/math.md,
//! "Full-covariance PRO"). Both run in the one loop of `run`.

use super::run::{self, Pass, Step};
use super::{
    check_values, directional_update, reward_weights, rwpo, weighted_update, Algo, Observer,
    OptimConfig, OptimResult,
};
use crate::error::{Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::objective::CostModel;
use crate::relevance::{
    try_direction_into, try_relevance_into, DirectionalRelevance, Relevance, RelevanceWorkspace,
    SkipReason,
};
use crate::rng::Rng;

/// PRO, RWR or RWPO with a diagonal covariance (the default): per
/// objective, a relevance `f` (Algorithm 1 for PRO, learned once for RWPO,
/// all ones for RWR), `S` samples from `N(mu, diag(sigma^2 f))` (Eq. 2) and
/// the update [`weighted_update`] (Eqs. 3–5).
pub(super) fn optimize_diag(
    model: &dyn CostModel,
    init: &Gaussian,
    algo: Algo,
    cfg: &OptimConfig,
    rng: &mut Rng,
    observer: &mut dyn Observer,
    names: &[String],
) -> Result<OptimResult> {
    let dim = model.dim();
    let k_obj = names.len();
    let mean = init.mean.clone();
    let var: Vec<f64> = init.variances();
    let rwpo = if algo == Algo::Rwpo {
        let t0 = std::time::Instant::now();
        let rel = rwpo::learn_relevance(model, &mean, &var, rng)?;
        Some((rel, t0.elapsed().as_secs_f64()))
    } else {
        None
    };
    let s = cfg.samples;
    let mut step = DiagStep {
        algo,
        cfg,
        rng,
        rwpo: rwpo.as_ref().map(|r| r.0.as_slice()),
        mean,
        var,
        samples: vec![0.0; s * dim],
        values: vec![0.0; s],
        rewards: vec![0.0; s],
        rel_ws: RelevanceWorkspace::default(),
        z: vec![0.0; s * dim],
        ones: vec![1.0; dim],
        last_relevance: vec![None; k_obj],
    };
    let (iterations, stopped, trace) = run::run(model, cfg, names, observer, &mut step)?;
    let DiagStep {
        mean,
        var,
        last_relevance,
        ..
    } = step;
    Ok(OptimResult {
        distribution: Gaussian::new(mean, Covariance::Diag(var))?,
        iterations,
        stopped,
        trace,
        rwpo_relevance: rwpo,
        last_relevance,
    })
}

/// The state of the diagonal loop.
struct DiagStep<'a> {
    algo: Algo,
    cfg: &'a OptimConfig,
    rng: &'a mut Rng,
    rwpo: Option<&'a [Vec<f64>]>,
    mean: Vec<f64>,
    var: Vec<f64>,
    samples: Vec<f64>,
    values: Vec<f64>,
    rewards: Vec<f64>,
    rel_ws: RelevanceWorkspace,
    z: Vec<f64>,
    ones: Vec<f64>,
    last_relevance: Vec<Option<Vec<f64>>>,
}

impl Step for DiagStep<'_> {
    fn objective(&mut self, k: usize, name: &str, pass: &mut Pass<'_>) -> Result<()> {
        let (model, it, cfg) = (pass.model, pass.it, self.cfg);
        let dim = self.mean.len();
        let f: Vec<f64> = match self.algo {
            Algo::Rwr => self.ones.clone(),
            Algo::Rwpo => self.rwpo.expect("rwpo relevance")[k].clone(),
            Algo::Pro => {
                match try_relevance_into(
                    model,
                    k,
                    &self.mean,
                    &cfg.relevance,
                    self.rng,
                    &mut self.rel_ws,
                )? {
                    Relevance::Weights(f) => f,
                    Relevance::Skipped(reason) => {
                        // Report the objective's value on the current mean.
                        pass.skip(k, name, &self.mean, reason)?;
                        self.last_relevance[k] = None;
                        return Ok(());
                    }
                }
            }
        };
        if f.iter().all(|&x| x == 0.0) {
            return pass.skip(k, name, &self.mean, SkipReason::NoCorrelation);
        }
        // Eq. 2: sample from N(mu, diag(sigma^2 f)); weights with f = 0 stay at the mean.
        let sd: Vec<f64> = self
            .var
            .iter()
            .zip(&f)
            .map(|(v, fi)| (v * fi).sqrt())
            .collect();
        // All S x dim standard normals in one call (row-major), then scale.
        crate::rng::fill_normal(self.rng, &mut self.z);
        for (row, zr) in self
            .samples
            .chunks_exact_mut(dim)
            .zip(self.z.chunks_exact(dim))
        {
            for n in 0..dim {
                row[n] = self.mean[n] + sd[n] * zr[n];
            }
        }
        model.evaluate(k, &self.samples, &mut self.values, &mut pass.eval_ws);
        check_values(name, "the sampled value", it, &self.values)?;
        let rsum = reward_weights(&self.values, cfg.beta, &mut self.rewards, name)?;
        weighted_update(
            &self.samples,
            &self.rewards,
            rsum,
            &f,
            &mut self.mean,
            &mut self.var,
            cfg.var_floor,
        );
        check_values(name, "the updated mean", it, &self.mean)?;
        check_values(name, "the updated variance", it, &self.var)?;
        pass.sampled(name, &self.values, Some(f.clone()), k);
        self.last_relevance[k] = Some(f);
        Ok(())
    }

    fn mean_var(&mut self) -> (&[f64], &[f64]) {
        (&self.mean, &self.var)
    }
}

/// PRO with a full covariance (docs/math.md, "Full-covariance PRO"): per
/// objective, the lower Cholesky factor `L` of `Sigma` ([`crate::linalg::psd_cholesky`]),
/// Algorithm 1 in whitened coordinates ([`try_direction_into`]) for the
/// relevant direction `d`, `S` samples `w_i = mu + s_i L d` (one standard
/// normal `s_i` each) and the rank-one update [`directional_update`].
/// Directions orthogonal to `d` in whitened coordinates keep their
/// variance exactly; weights that no objective ever makes relevant (their
/// whitened correlation cut by `z_rel`, or zero variance) keep their mean,
/// row and column bit for bit as long as they are uncorrelated with the
/// others.
pub(super) fn optimize_pro_full(
    model: &dyn CostModel,
    init: &Gaussian,
    cfg: &OptimConfig,
    rng: &mut Rng,
    observer: &mut dyn Observer,
    names: &[String],
) -> Result<OptimResult> {
    let dim = init.dim();
    let k_obj = names.len();
    let mean = init.mean.clone();
    let cov = init.full_cov();
    if let Err(e) = crate::linalg::psd_cholesky(&cov, dim, "cov") {
        return Err(Error::invalid(
            "cov",
            format!("the initial distribution: {e}"),
        ));
    }
    if cfg.relevance.samples < dim + 2 {
        return Err(Error::invalid(
            "relevance_samples",
            format!(
                "full-covariance PRO fits the relevant direction of each objective by least squares \
                 over the {dim} weights and needs at least {} relevance samples, got {}",
                dim + 2,
                cfg.relevance.samples
            ),
        ));
    }
    let s = cfg.samples;
    let mut step = FullStep {
        cfg,
        rng,
        mean,
        cov,
        samples: vec![0.0; s * dim],
        values: vec![0.0; s],
        rewards: vec![0.0; s],
        draws: vec![0.0; s],
        b: vec![0.0; dim],
        var: vec![0.0; dim],
        rel_ws: RelevanceWorkspace::default(),
        last_relevance: vec![None; k_obj],
    };
    let (iterations, stopped, trace) = run::run(model, cfg, names, observer, &mut step)?;
    let FullStep {
        mean,
        cov,
        last_relevance,
        ..
    } = step;
    Ok(OptimResult {
        distribution: Gaussian::new(mean, Covariance::Full(cov))?,
        iterations,
        stopped,
        trace,
        rwpo_relevance: None,
        last_relevance,
    })
}

/// The state of full-covariance PRO.
struct FullStep<'a> {
    cfg: &'a OptimConfig,
    rng: &'a mut Rng,
    mean: Vec<f64>,
    cov: Vec<f64>,
    samples: Vec<f64>,
    values: Vec<f64>,
    rewards: Vec<f64>,
    draws: Vec<f64>,
    b: Vec<f64>,
    var: Vec<f64>,
    rel_ws: RelevanceWorkspace,
    last_relevance: Vec<Option<Vec<f64>>>,
}

impl Step for FullStep<'_> {
    #[allow(clippy::needless_range_loop)]
    fn objective(&mut self, k: usize, name: &str, pass: &mut Pass<'_>) -> Result<()> {
        let (model, it, cfg) = (pass.model, pass.it, self.cfg);
        let dim = self.mean.len();
        let (l, active) = crate::linalg::psd_cholesky(&self.cov, dim, "cov")
            .map_err(|e| Error::Numerical(format!("objective {name:?} (iteration {it}): {e}")))?;
        let d = match try_direction_into(
            model,
            k,
            &self.mean,
            &l,
            &active,
            &cfg.relevance,
            self.rng,
            &mut self.rel_ws,
        )? {
            DirectionalRelevance::Direction(d) => d,
            DirectionalRelevance::Skipped(reason) => {
                pass.skip(k, name, &self.mean, reason)?;
                self.last_relevance[k] = None;
                return Ok(());
            }
        };
        // The sampling distribution N(mu, L d d^T L^T): Eq. 2 with
        // relevance 1 along d and 0 orthogonal to it.
        crate::linalg::lower_mat_vec(&l, dim, &d, &mut self.b);
        crate::rng::fill_normal(self.rng, &mut self.draws);
        for (row, si) in self.samples.chunks_exact_mut(dim).zip(&self.draws) {
            for n in 0..dim {
                row[n] = self.mean[n] + si * self.b[n];
            }
        }
        model.evaluate(k, &self.samples, &mut self.values, &mut pass.eval_ws);
        check_values(name, "the sampled value", it, &self.values)?;
        let rsum = reward_weights(&self.values, cfg.beta, &mut self.rewards, name)?;
        directional_update(
            &self.b,
            &self.draws,
            &self.rewards,
            rsum,
            &mut self.mean,
            &mut self.cov,
            cfg.var_floor,
        );
        check_values(name, "the updated mean", it, &self.mean)?;
        check_values(name, "the updated covariance", it, &self.cov)?;
        // Reported relevance: each weight's share in the updated direction.
        let bmax = self.b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let f: Vec<f64> = self.b.iter().map(|x| x.abs() / bmax).collect();
        pass.sampled(name, &self.values, Some(f.clone()), k);
        self.last_relevance[k] = Some(f);
        Ok(())
    }

    fn mean_var(&mut self) -> (&[f64], &[f64]) {
        let dim = self.mean.len();
        for (i, v) in self.var.iter_mut().enumerate() {
            *v = self.cov[i * dim + i];
        }
        (&self.mean, &self.var)
    }
}
