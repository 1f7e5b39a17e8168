//! RWPO relevance learning (Ewerton et al. 2018, as pinned in docs/math.md).
//!
//! What is implemented, exactly:
//! - Relevance over the weight index `x = 1..N` of each DoF (shared across DoFs):
//!   `r(x) = clip(theta . [s(x - N/3), s(x - 2N/3), 1], 0, 1)`, `s` the logistic sigmoid.
//! - `theta in R^3` is learned per objective by an inner reward-weighted regression:
//!   a diagonal Gaussian over `theta`, initial mean `(0, 0, 0.5)` and variance 1 per
//!   component, `50` iterations of `200` theta samples.
//! - The reward of a theta: perturb the current mean with `50` samples from
//!   `N(mu, diag(sigma^2 * r))` (the distribution's own variances scaled by the
//!   relevance), evaluate every objective on them, and take the standard
//!   deviation of this objective's values minus the sum of the other objectives'
//!   standard deviations.
//! - RWR weights `exp(beta * (g - max g) / (max g - min g))` with `beta = 10`: the
//!   rewards are normalized to their range over the theta samples (as dmpbbo's
//!   exponential weighting does) so `beta` is unit-free; Eq. 4 with the old mean
//!   updates the theta distribution, variances floored at `1e-8`.
//! - The relevance is `r` at the final mean of theta, learned once; the outer
//!   loop is then the PRO loop with that fixed relevance ([`crate::optimizer::optimize`]).
//!
//! This module is an update rule beside the loop: it does not import it.
//!
//! Each theta sample draws from its own random stream, so the result does not
//! depend on the number of threads.

use crate::error::Result;
use crate::objective::CostModel;
use crate::rng::Rng;
use rand::RngExt;
use rayon::prelude::*;

/// Inner-RWR settings of RWPO (docs/math.md values as defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RwpoConfig {
    /// RWR temperature (on range-normalized rewards).
    pub beta: f64,
    /// Iterations of the inner RWR.
    pub iterations: usize,
    /// Theta samples per iteration.
    pub theta_samples: usize,
    /// Trajectory samples per theta.
    pub trajectory_samples: usize,
}

impl Default for RwpoConfig {
    fn default() -> Self {
        RwpoConfig {
            beta: 10.0,
            iterations: 50,
            theta_samples: 200,
            trajectory_samples: 50,
        }
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The relevance `r(x)` for `x = 1..N`, repeated for each of `dofs` DoFs (DoF-major).
pub fn relevance_from_theta(theta: &[f64; 3], n: usize, dofs: usize) -> Vec<f64> {
    let nf = n as f64;
    let per: Vec<f64> = (1..=n)
        .map(|x| {
            let x = x as f64;
            let v = theta[0] * sigmoid(x - nf / 3.0)
                + theta[1] * sigmoid(x - 2.0 * nf / 3.0)
                + theta[2];
            v.clamp(0.0, 1.0)
        })
        .collect();
    (0..dofs).flat_map(|_| per.iter().copied()).collect()
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Learn the RWPO relevance of every objective (defaults of [`RwpoConfig`]).
pub fn learn_relevance(
    model: &dyn CostModel,
    mean: &[f64],
    var: &[f64],
    rng: &mut Rng,
) -> Result<Vec<Vec<f64>>> {
    learn_relevance_with(model, mean, var, &RwpoConfig::default(), rng)
}

/// Learn the RWPO relevance of every objective with explicit inner settings.
pub fn learn_relevance_with(
    model: &dyn CostModel,
    mean: &[f64],
    var: &[f64],
    rc: &RwpoConfig,
    rng: &mut Rng,
) -> Result<Vec<Vec<f64>>> {
    let (dofs, n) = model.blocks();
    let dim = model.dim();
    let k_obj = model.objective_names().len();
    let base: u64 = rng.random();
    let mut out = Vec::with_capacity(k_obj);
    for k in 0..k_obj {
        let mut tm: [f64; 3] = [0.0, 0.0, 0.5];
        let mut tv: [f64; 3] = [1.0, 1.0, 1.0];
        for it in 0..rc.iterations {
            let thetas: Vec<[f64; 3]> = (0..rc.theta_samples)
                .map(|_| {
                    let mut z = [0.0; 3];
                    crate::rng::fill_normal(rng, &mut z);
                    [
                        tm[0] + tv[0].sqrt() * z[0],
                        tm[1] + tv[1].sqrt() * z[1],
                        tm[2] + tv[2].sqrt() * z[2],
                    ]
                })
                .collect();
            let rewards: Vec<f64> = thetas
                .par_iter()
                .enumerate()
                .map_init(
                    || {
                        (
                            vec![0.0; rc.trajectory_samples * dim],
                            vec![0.0; rc.trajectory_samples],
                            Vec::new(),
                        )
                    },
                    |(samples, values, ws), (j, theta)| {
                        let idx = ((k * rc.iterations + it) * rc.theta_samples + j) as u64;
                        let mut r = crate::rng::stream(base, "rwpo-theta", idx);
                        let f = relevance_from_theta(theta, n, dofs);
                        crate::rng::fill_normal(&mut r, samples);
                        for row in samples.chunks_exact_mut(dim) {
                            for i in 0..dim {
                                row[i] = mean[i] + (var[i] * f[i]).sqrt() * row[i];
                            }
                        }
                        let mut g = 0.0;
                        for kk in 0..k_obj {
                            model.evaluate(kk, samples, values, ws);
                            let sd = std_dev(values);
                            g += if kk == k { sd } else { -sd };
                        }
                        g
                    },
                )
                .collect();
            let hi = rewards.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let lo = rewards.iter().cloned().fold(f64::INFINITY, f64::min);
            let range = if hi > lo { hi - lo } else { 1.0 };
            let h: Vec<f64> = rewards
                .iter()
                .map(|g| {
                    if g.is_finite() {
                        (rc.beta * (g - hi) / range).exp()
                    } else {
                        0.0
                    }
                })
                .collect();
            let hs: f64 = h.iter().sum();
            if !hs.is_finite() || hs <= 0.0 {
                break;
            }
            let old = tm;
            for c in 0..3 {
                tm[c] = thetas.iter().zip(&h).map(|(t, w)| w * t[c]).sum::<f64>() / hs;
                tv[c] = (thetas
                    .iter()
                    .zip(&h)
                    .map(|(t, w)| w * (t[c] - old[c]).powi(2))
                    .sum::<f64>()
                    / hs)
                    .max(1e-8);
            }
        }
        out.push(relevance_from_theta(&tm, n, dofs));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relevance_shape() {
        let r = relevance_from_theta(&[1.0, -1.0, 0.0], 9, 2);
        assert_eq!(r.len(), 18);
        // x = 5, N = 9: s(2) - s(-1) = 0.880797 - 0.268941; a bump in the middle.
        let s = |x: f64| 1.0 / (1.0 + (-x).exp());
        assert!((r[4] - (s(2.0) - s(-1.0))).abs() < 1e-15);
        assert!(r[4] > r[0] && r[4] > r[8], "{r:?}");
        assert_eq!(&r[..9], &r[9..]);
        let c = relevance_from_theta(&[0.0, 0.0, 2.0], 5, 1);
        assert!(c.iter().all(|&v| v == 1.0));
    }
}
