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
    /// Whitened perturbations (full-covariance PRO).
    xi: Vec<f64>,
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

/// Result of Algorithm 1 in whitened coordinates ([`try_direction_into`]).
#[derive(Debug, Clone, PartialEq)]
pub enum DirectionalRelevance {
    /// The relevant direction `d` in whitened coordinates: a signed unit
    /// vector (`|d| = 1`); every direction orthogonal to it has relevance 0.
    Direction(Vec<f64>),
    /// No direction is relevant; the objective is skipped this iteration.
    Skipped(SkipReason),
}

/// Algorithm 1 in whitened coordinates, for full-covariance PRO
/// (docs/math.md, "Full-covariance PRO").
///
/// `factor` is a lower-triangular `L` with `L L^T = Sigma` (row-major, from
/// `linalg::psd_cholesky`; `active[n]` false where column `n` is 0).
/// Draws `S_rel` perturbations `w = mu + eps L xi`, `xi ~ N(0, I)`, with
/// `eps^2 = sigma_rel^2 W / trace(Sigma)` (so for `Sigma = s^2 I` they are
/// exactly Algorithm 1's `N(mu, sigma_rel^2 I)`), evaluates objective `k`,
/// and returns the whitened direction whose projection `d . xi` correlates
/// most with the objective (Eq. 1 on a projection), found by least squares
/// ([`regression_direction`], with the `z_rel` threshold on its
/// t-statistics). Every whitened direction orthogonal to `d` (in the
/// sample's metric) has correlation 0. Coordinates without variance
/// (`active[n]` false) get 0. Needs `S_rel` at least the number of active
/// coordinates plus 2 (an error otherwise).
///
/// Non-finite samples or values are errors naming the objective; zero
/// spread or no correlation left gives `Skipped`.
#[allow(clippy::too_many_arguments)]
pub fn try_direction_into<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    factor: &[f64],
    active: &[bool],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> Result<DirectionalRelevance> {
    direction_core(model, k, mean, factor, active, cfg, rng, ws).map_err(|msg| {
        let name = model
            .objective_names()
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("#{k}"));
        Error::Numerical(format!("objective {name:?}: relevance: {msg}"))
    })
}

#[allow(clippy::too_many_arguments)]
fn direction_core<R: rand::Rng + ?Sized>(
    model: &dyn CostModel,
    k: usize,
    mean: &[f64],
    factor: &[f64],
    active: &[bool],
    cfg: &RelevanceConfig,
    rng: &mut R,
    ws: &mut RelevanceWorkspace,
) -> std::result::Result<DirectionalRelevance, String> {
    let dim = mean.len();
    assert_eq!(factor.len(), dim * dim, "factor must be dim x dim");
    assert_eq!(active.len(), dim, "active must have dim entries");
    let s = cfg.samples;
    let trace: f64 = factor.iter().map(|x| x * x).sum();
    if !(trace.is_finite() && trace > 0.0) {
        return Err(format!(
            "the covariance has trace {trace:e}: no variance to perturb"
        ));
    }
    let p = active.iter().filter(|&&a| a).count();
    if s < p + 2 {
        return Err(format!(
            "{s} relevance samples cannot resolve {p} directions: full-covariance PRO needs \
             relevance_samples of at least the number of weights with variance plus 2 ({})",
            p + 2
        ));
    }
    let eps = (cfg.sigma2 * dim as f64 / trace).sqrt();
    ws.xi.resize(s * dim, 0.0);
    ws.samples.resize(s * dim, 0.0);
    ws.values.resize(s, 0.0);
    crate::rng::fill_normal(rng, &mut ws.xi);
    for (row, xi) in ws
        .samples
        .chunks_exact_mut(dim)
        .zip(ws.xi.chunks_exact(dim))
    {
        crate::linalg::lower_mat_vec(factor, dim, xi, row);
        for (x, m) in row.iter_mut().zip(mean) {
            *x = m + eps * *x;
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
    Ok(regression_direction(
        &ws.xi, dim, &ws.values, active, cfg.z_rel,
    ))
}

/// Relative floor of the residual sum of squares in [`regression_direction`]'s
/// t-statistics (`1e-12`: residuals below a millionth of the objective's
/// spread count as exact).
pub const RSS_FLOOR: f64 = 1e-12;

/// The most relevant whitened direction, from perturbations `xi` (row-major
/// `S x dim`, standard normal) and the objective's values `o` on them
/// (docs/math.md, "Full-covariance PRO").
///
/// Eq. 1 applied to a projection `d . xi` gives the relevance of the
/// direction `d`; the direction with the largest sample correlation is the
/// least-squares fit of `o` on the columns of `xi` (with an intercept):
/// `beta = A^-1 c`, `A` the centered cross-product matrix of the active
/// columns, `c` their centered cross-products with `o` (solved by
/// Cholesky). Every direction whose projection is uncorrelated with the
/// fit in the sample has sample correlation exactly 0. With `z_rel > 0`, a
/// coefficient whose t-statistic `|beta_n| / se_n` is below `z_rel` is set to
/// 0 (the multiple-regression form of Algorithm 1's `|rho| < z_rel /
/// sqrt(S_rel)`: both statistics are about standard normal for a weight the
/// objective does not depend on). Columns with `active[n]` false get 0.
/// Returns `d = beta / |beta|`, or `Skipped` if `o` has zero spread or no
/// coefficient is left. `S p^2 / 2 + p^3 / 2` multiply-adds for `p` active
/// columns (`p^3 / 3` of them only with `z_rel > 0`).
pub fn regression_direction(
    xi: &[f64],
    dim: usize,
    o: &[f64],
    active: &[bool],
    z_rel: f64,
) -> DirectionalRelevance {
    let s = o.len();
    let idx: Vec<usize> = (0..dim).filter(|&n| active[n]).collect();
    let p = idx.len();
    let mo = o.iter().sum::<f64>() / s as f64;
    let scale = o.iter().fold(0.0f64, |m, v| m.max((v - mo).abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return DirectionalRelevance::Skipped(SkipReason::ZeroSpread);
    }
    if p == 0 {
        return DirectionalRelevance::Skipped(SkipReason::NoCorrelation);
    }
    // Column means of the active perturbations.
    let mut xbar = vec![0.0; p];
    for row in xi.chunks_exact(dim) {
        for (m, &n) in xbar.iter_mut().zip(&idx) {
            *m += row[n];
        }
    }
    xbar.iter_mut().for_each(|m| *m /= s as f64);
    // A = X_c^T X_c (lower triangle), c = X_c^T o_c, with o scaled to at most 1.
    let mut a = vec![0.0; p * p];
    let mut c = vec![0.0; p];
    let mut oo = 0.0;
    let mut xc = vec![0.0; p];
    for (row, ov) in xi.chunks_exact(dim).zip(o) {
        let oc = (ov - mo) / scale;
        oo += oc * oc;
        for ((x, &n), m) in xc.iter_mut().zip(&idx).zip(&xbar) {
            *x = row[n] - m;
        }
        for i in 0..p {
            let xi_ = xc[i];
            c[i] += xi_ * oc;
            let ar = &mut a[i * p..i * p + i + 1];
            for (aij, xj) in ar.iter_mut().zip(&xc) {
                *aij += xi_ * xj;
            }
        }
    }
    let Ok((r, ok)) = crate::linalg::psd_cholesky(&a, p, "relevance") else {
        return DirectionalRelevance::Skipped(SkipReason::NoCorrelation);
    };
    // R y = c, R^T beta = y (collinear columns, ok[i] false, get 0).
    let mut y = vec![0.0; p];
    for i in 0..p {
        if ok[i] {
            let dot: f64 = (0..i).map(|k| r[i * p + k] * y[k]).sum();
            y[i] = (c[i] - dot) / r[i * p + i];
        }
    }
    let mut beta = vec![0.0; p];
    for i in (0..p).rev() {
        if ok[i] {
            let dot: f64 = ((i + 1)..p).map(|k| r[k * p + i] * beta[k]).sum();
            beta[i] = (y[i] - dot) / r[i * p + i];
        }
    }
    if z_rel > 0.0 {
        // Residual variance and the diagonal of A^-1 = R^-T R^-1. The
        // residual sum of squares is floored at RSS_FLOOR times the
        // objective's: an exactly linear objective leaves only rounding in
        // the residuals, and without the floor the rounding-level
        // coefficients of the weights it does not depend on would look
        // infinitely significant.
        let rss = (oo - y.iter().map(|v| v * v).sum::<f64>()).max(RSS_FLOOR * oo);
        let dof = (s - p - 1).max(1) as f64;
        let sigma2 = rss / dof;
        let mut ainv_diag = vec![0.0; p];
        let mut col = vec![0.0; p];
        for j in 0..p {
            if !ok[j] {
                continue;
            }
            // Column j of R^-1 (lower triangular): entries k >= j.
            col.iter_mut().for_each(|v| *v = 0.0);
            col[j] = 1.0 / r[j * p + j];
            for k in (j + 1)..p {
                if ok[k] {
                    let dot: f64 = (j..k).map(|m| r[k * p + m] * col[m]).sum();
                    col[k] = -dot / r[k * p + k];
                }
            }
            // [A^-1]_jj = sum_k (R^-1)_kj^2.
            ainv_diag[j] = col[j..].iter().map(|v| v * v).sum();
        }
        for i in 0..p {
            let se = (sigma2 * ainv_diag[i]).sqrt();
            let t = beta[i] / se;
            if !(t.abs() >= z_rel) {
                beta[i] = 0.0;
            }
        }
    }
    let norm = beta.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return DirectionalRelevance::Skipped(SkipReason::NoCorrelation);
    }
    let mut d = vec![0.0; dim];
    for (b, &n) in beta.iter().zip(&idx) {
        d[n] = b / norm;
    }
    DirectionalRelevance::Direction(d)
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
