//! Relevance from Pearson correlations (paper Algorithm 1, Eq. 1; docs/math.md).

use crate::error::{Error, Result};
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
    /// Some objective value was not finite ([`relevance_into`] only;
    /// [`try_relevance_into`] returns an error instead).
    NonFinite,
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
///
/// Finite values whose sums of squares overflow are handled by rescaling
/// (the correlation does not depend on the scale); the result is then the
/// same as with exact arithmetic up to rounding.
pub fn abs_pearson(w: &[f64], dim: usize, o: &[f64], out: &mut [f64]) -> bool {
    let s = o.len();
    let mo = o.iter().sum::<f64>() / s as f64;
    let so: f64 = o.iter().map(|v| (v - mo) * (v - mo)).sum();
    if !(so.is_finite() && mo.is_finite()) && o.iter().all(|v| v.is_finite()) {
        return abs_pearson_scaled(w, dim, o, out);
    }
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
        let overflow = !(sww[n] * so).is_finite() || !swo[n].is_finite();
        if overflow && w.iter().all(|v| v.is_finite()) {
            // An overflow in a sum, not an undefined correlation.
            return abs_pearson_scaled(w, dim, o, out);
        }
        out[n] = if r.is_finite() { r.abs().min(1.0) } else { 0.0 };
    }
    true
}

/// [`abs_pearson`] on data scaled to at most 1 in magnitude (per column and
/// for `o`), for finite inputs whose sums of squares overflow.
fn abs_pearson_scaled(w: &[f64], dim: usize, o: &[f64], out: &mut [f64]) -> bool {
    let scale = |v: f64| {
        if v > 0.0 && v.is_finite() {
            1.0 / v
        } else {
            1.0
        }
    };
    let so = scale(o.iter().fold(0.0f64, |a, v| a.max(v.abs())));
    let o2: Vec<f64> = o.iter().map(|v| v * so).collect();
    let mut sw = vec![0.0f64; dim];
    for row in w.chunks_exact(dim) {
        for (m, x) in sw.iter_mut().zip(row) {
            *m = m.max(x.abs());
        }
    }
    sw.iter_mut().for_each(|m| *m = scale(*m));
    let w2: Vec<f64> = w
        .chunks_exact(dim)
        .flat_map(|row| row.iter().zip(&sw).map(|(x, k)| x * k).collect::<Vec<_>>())
        .collect();
    let mo = o2.iter().sum::<f64>() / o2.len() as f64;
    let sso: f64 = o2.iter().map(|v| (v - mo) * (v - mo)).sum();
    if !sso.is_finite() || sso <= 0.0 {
        out.iter_mut().for_each(|v| *v = 0.0);
        return false;
    }
    let s = o2.len() as f64;
    let mut mw = vec![0.0; dim];
    for row in w2.chunks_exact(dim) {
        for (m, x) in mw.iter_mut().zip(row) {
            *m += x;
        }
    }
    mw.iter_mut().for_each(|m| *m /= s);
    let mut sww = vec![0.0; dim];
    let mut swo = vec![0.0; dim];
    for (row, ov) in w2.chunks_exact(dim).zip(&o2) {
        let dov = ov - mo;
        for n in 0..dim {
            let dw = row[n] - mw[n];
            sww[n] += dw * dw;
            swo[n] += dw * dov;
        }
    }
    for n in 0..dim {
        let r = swo[n] / (sww[n] * sso).sqrt();
        out[n] = if r.is_finite() { r.abs().min(1.0) } else { 0.0 };
    }
    true
}

/// Algorithm 1: draw `S_rel` samples from `N(mean, sigma_rel^2 I)`, evaluate
/// objective `k`, compute `f_o(n) = |rho(w_n, o)|` (Eq. 1), zero those below
/// `z_rel / sqrt(S_rel)`, and normalize by the maximum.
///
/// An objective value that is not finite gives
/// `Skipped(SkipReason::NonFinite)`; [`try_relevance_into`] reports it as an
/// error naming the objective instead (what the optimizers and the command
/// line use).
pub fn relevance_into<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> Relevance {
    match relevance_core(model, k, mean, cfg, rng, ws) {
        Ok(r) => r,
        Err(_) => Relevance::Skipped(SkipReason::NonFinite),
    }
}

/// [`relevance_into`], with a non-finite objective value, sample or
/// relevance reported as an error naming the objective.
pub fn try_relevance_into<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> Result<Relevance> {
    relevance_core(model, k, mean, cfg, rng, ws).map_err(|msg| {
        let name = model
            .objective_names()
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("#{k}"));
        Error::Numerical(format!("objective {name:?}: relevance: {msg}"))
    })
}

/// [`try_relevance_into`] with fresh buffers.
pub fn try_relevance<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
) -> Result<Relevance> {
    try_relevance_into(model, k, mean, cfg, rng, &mut RelevanceWorkspace::default())
}

fn relevance_core<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> std::result::Result<Relevance, String> {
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
    if let Some(i) = ws.samples.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "perturbed weight {} (sample {}) is not finite",
            ws.samples[i],
            i / dim.max(1)
        ));
    }
    model.evaluate(k, &ws.samples, &mut ws.values, &mut ws.eval);
    if let Some(i) = ws.values.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "the value {} on sample {i} is not finite: the trajectories or the objective's parameters are too large",
            ws.values[i]
        ));
    }
    let mut f = vec![0.0; dim];
    if !abs_pearson(&ws.samples, dim, &ws.values, &mut f) {
        return Ok(Relevance::Skipped(SkipReason::ZeroSpread));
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
        return Ok(Relevance::Skipped(SkipReason::NoCorrelation));
    }
    f.iter_mut().for_each(|v| *v /= max);
    if f.iter().any(|v| !v.is_finite()) {
        return Err("a relevance is not finite".into());
    }
    Ok(Relevance::Weights(f))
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
