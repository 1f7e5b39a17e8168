//! Relevance from Pearson correlations (paper Algorithm 1, Eq. 1; SPEC §3.1).

use crate::objective::CostModel;
use serde::{Deserialize, Serialize};

/// Settings of one relevance computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RelevanceConfig {
    /// Number of samples `S_rel` (default 100).
    pub samples: usize,
    /// Perturbation variance `sigma_rel^2` in the weights' units (default `1e-5`).
    pub sigma2: f64,
    /// Chance-correlation threshold `z_rel`: `f_o(n) = 0` where
    /// `|rho| < z_rel / sqrt(S_rel)`. Default 0: the paper's Algorithm 1 exactly.
    pub z_rel: f64,
}

impl Default for RelevanceConfig {
    fn default() -> Self {
        RelevanceConfig {
            samples: 100,
            sigma2: 1e-5,
            z_rel: 0.0,
        }
    }
}

/// Why an objective's relevance is all zero this iteration (it is then skipped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkipReason {
    /// The objective has zero spread over the relevance samples.
    ZeroSpread,
    /// Every correlation is undefined or below the threshold.
    NoCorrelation,
}

/// Result of Algorithm 1 for one objective.
#[derive(Debug, Clone, PartialEq)]
pub enum Relevance {
    /// Normalized relevance per weight (maximum 1).
    Weights(Vec<f64>),
    /// All relevances are 0; the objective is skipped this iteration.
    Skipped(SkipReason),
}

/// Reusable buffers for [`relevance_into`] (no allocation per call once warm).
#[derive(Debug, Default, Clone)]
pub struct RelevanceWorkspace {
    samples: Vec<f64>,
    values: Vec<f64>,
    eval: Vec<f64>,
}

/// Pearson correlation of every column of `w` (row-major `s x dim`) with `o`
/// (Eq. 1), as `|rho|` into `out`; an undefined `rho` (a column or `o` with zero
/// spread) is written as 0. Returns false if `o` has zero spread.
pub fn abs_pearson(w: &[f64], dim: usize, o: &[f64], out: &mut [f64]) -> bool {
    let s = o.len();
    let mo = o.iter().sum::<f64>() / s as f64;
    let so: f64 = o.iter().map(|v| (v - mo) * (v - mo)).sum();
    if !so.is_finite() || so <= 0.0 {
        out.iter_mut().for_each(|v| *v = 0.0);
        return false;
    }
    // Column means.
    let mut mw = vec![0.0; dim];
    for row in w.chunks_exact(dim) {
        for (m, x) in mw.iter_mut().zip(row) {
            *m += x;
        }
    }
    mw.iter_mut().for_each(|m| *m /= s as f64);
    let mut sww = vec![0.0; dim];
    let mut swo = vec![0.0; dim];
    for (row, ov) in w.chunks_exact(dim).zip(o) {
        let dov = ov - mo;
        for n in 0..dim {
            let dw = row[n] - mw[n];
            sww[n] += dw * dw;
            swo[n] += dw * dov;
        }
    }
    for n in 0..dim {
        let r = swo[n] / (sww[n] * so).sqrt();
        out[n] = if r.is_finite() { r.abs().min(1.0) } else { 0.0 };
    }
    true
}

/// Algorithm 1: draw `S_rel` samples from `N(mean, sigma_rel^2 I)`, evaluate
/// objective `k`, compute `f_o(n) = |rho(w_n, o)|` (Eq. 1), zero those below
/// `z_rel / sqrt(S_rel)`, and normalize by the maximum.
pub fn relevance_into<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> Relevance {
    let dim = mean.len();
    let s = cfg.samples;
    ws.samples.resize(s * dim, 0.0);
    ws.values.resize(s, 0.0);
    crate::rng::fill_normal(rng, &mut ws.samples);
    let sd = cfg.sigma2.sqrt();
    for row in ws.samples.chunks_exact_mut(dim) {
        for (x, m) in row.iter_mut().zip(mean) {
            *x = m + sd * *x;
        }
    }
    model.evaluate(k, &ws.samples, &mut ws.values, &mut ws.eval);
    let mut f = vec![0.0; dim];
    if !abs_pearson(&ws.samples, dim, &ws.values, &mut f) {
        return Relevance::Skipped(SkipReason::ZeroSpread);
    }
    let thr = cfg.z_rel / (s as f64).sqrt();
    if thr > 0.0 {
        f.iter_mut().for_each(|v| {
            if *v < thr {
                *v = 0.0
            }
        });
    }
    let max = f.iter().cloned().fold(0.0, f64::max);
    if max <= 0.0 {
        return Relevance::Skipped(SkipReason::NoCorrelation);
    }
    f.iter_mut().for_each(|v| *v /= max);
    Relevance::Weights(f)
}

/// Convenience wrapper of [`relevance_into`] with fresh buffers.
pub fn relevance<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
) -> Relevance {
    relevance_into(model, k, mean, cfg, rng, &mut RelevanceWorkspace::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_matches_textbook_values() {
        // o = 2 w0 exactly, w1 independent-ish.
        let w = [1.0, 5.0, 2.0, 3.0, 3.0, 4.0, 4.0, 1.0];
        let o = [2.0, 4.0, 6.0, 8.0];
        let mut out = [0.0; 2];
        assert!(abs_pearson(&w, 2, &o, &mut out));
        assert!((out[0] - 1.0).abs() < 1e-12);
        // corr([5,3,4,1], [2,4,6,8]) computed by hand: -0.8315218...
        let x = [5.0f64, 3.0, 4.0, 1.0];
        let mx = 3.25;
        let sxy: f64 = x.iter().zip(&o).map(|(a, b)| (a - mx) * (b - 5.0)).sum();
        let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
        let syy: f64 = o.iter().map(|b| (b - 5.0f64).powi(2)).sum();
        assert!((out[1] - (sxy / (sxx * syy).sqrt()).abs()).abs() < 1e-12);
        // Constant objective: undefined.
        assert!(!abs_pearson(&w, 2, &[1.0; 4], &mut out));
        assert_eq!(out, [0.0, 0.0]);
    }
}
