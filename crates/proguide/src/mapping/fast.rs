//! Low-rank fast path for high-rate queries (BENCHMARKS.md).

use super::packed::{dot, Packed};
use super::{kernel, kstar, mean_from, Mapping};
use crate::error::{Error, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use rayon::prelude::*;

/// A snapshot of a [`Mapping`] for 1 kHz queries: the exact posterior mean
/// (Eq. 6) and an approximate posterior variance (Eq. 7).
///
/// # Construction (`Mapping::fast_path(tol)`)
/// For smooth kernels `K` is numerically low rank. A greedy pivoted
/// (incomplete) Cholesky of `K` picks `r` pivot environments `P` and gives
/// `K ≈ U U^T` (`U` is `M x r`), stopping once the trace of the residual
/// `K - U U^T` is at most `tol * trace(K) = tol * M` (or a pivot falls below
/// `16 eps`). Per weight, with `D_n = Sigma_n + jitter I`, the Woodbury
/// identity `(D + U U^T)^-1 = D^-1 - D^-1 U C_n^-1 U^T D^-1`,
/// `C_n = I + U^T D_n^-1 U`, is factorized once as an `r x r` Cholesky.
///
/// # Query
/// The kernel vector is replaced by its Nyström projection
/// `k_* ≈ U phi`, `phi = U_P^-1 k_P(e)` (`U_P` the pivot rows of `U`, lower
/// triangular). Then `k_*^T (D + U U^T)^-1 k_* = |phi|^2 - phi^T C_n^-1 phi`
/// (push-through identity) and
///
/// `var_n ≈ (1 - |phi|^2) + sigma^2_{w_n} + |L_{C_n}^-1 phi|^2`,
///
/// a sum of non-negative terms (no cancellation, unlike evaluating the
/// Woodbury form with the exact `k_*`, which subtracts numbers of size
/// `|k_*|^2 / min sigma^2`). This is the DTC (deterministic training
/// conditional) variance with the pivots as inducing points, plus the exact
/// prior variance. Cost per query: `O(M E + M W)` for the exact mean plus
/// `O(r E + r^2 W)` for the variances, independent of `M` for the variance.
///
/// # Error
/// The variance is exact when `r = M`; otherwise the error comes from the
/// residual `K - U U^T` and can have either sign (replacing only `K` would
/// make the variance too small, dropping the residual of `k_*` too large).
/// Measured on particle environments (`alpha = 1e-3`, variances
/// `U(1e-4, 1e-2)`, 10 random queries x 20 weights, `examples/gp_scale.rs`)
/// at `M = 4000`: `tol = 1e-6` gives `r = 30` and a worst relative variance
/// error of `2.9e-4`; `tol = 1e-8`: `r = 60`, `4.8e-6`; `tol = 1e-10`:
/// `r = 98`, `2.7e-8`. In those runs the approximation was above the exact
/// variance in 90–100 % of the cases, but not always: do not rely on it being
/// an upper bound. The test `fast_path_variance_close_to_exact` checks
/// `< 1e-4` at `M = 300`, `tol = 1e-8`.
///
/// # Speed
/// At `M = 4000`, `W = 20`, `tol = 1e-8` (`r = 60`): about 55 µs per query
/// (mean and variances) on a 2-core Xeon VM, against about 150 ms for the
/// exact [`Mapping::query`]; building takes about 40 ms.
///
/// The snapshot copies what it needs (environments, the mean weights, priors):
/// it does not see later [`Mapping::add`]s; rebuild it after changing the data.
#[derive(Clone, Debug)]
pub struct FastPath {
    alpha: f64,
    env_dim: usize,
    env_flat: Vec<f64>,
    alpha_rows: Vec<f64>,
    prior_mean: Vec<f64>,
    prior_var: Vec<f64>,
    /// Pivot environments, `r x E` row-major.
    pivots: Vec<f64>,
    /// `U_P` (`r x r` lower triangular).
    up: Packed,
    /// Cholesky factors of `C_n`, one per weight.
    cn: Vec<Packed>,
    tol: f64,
}

impl FastPath {
    pub(super) fn build(map: &Mapping, tol: f64) -> Result<FastPath> {
        if !(tol.is_finite() && tol >= 0.0) {
            return Err(Error::invalid(
                "tol",
                format!("fast-path trace tolerance must be finite and >= 0, got {tol}"),
            ));
        }
        let m = map.len();
        let e = map.env_dim;
        let alpha = map.config.alpha;
        let envs = &map.env_flat;

        // Greedy pivoted Cholesky of K; U stored by columns.
        let mut diag = vec![1.0f64; m];
        let mut cols: Vec<Vec<f64>> = Vec::new();
        let mut piv: Vec<usize> = Vec::new();
        let limit = tol * m as f64;
        while piv.len() < m {
            let trace: f64 = diag.iter().map(|d| d.max(0.0)).sum();
            if trace <= limit {
                break;
            }
            let (p, &dp) = diag
                .iter()
                .enumerate()
                .fold((0, &f64::NEG_INFINITY), |best, cur| {
                    if cur.1 > best.1 {
                        cur
                    } else {
                        best
                    }
                });
            if dp <= 16.0 * f64::EPSILON {
                break;
            }
            let s = dp.sqrt();
            let ep = &envs[p * e..(p + 1) * e];
            let mut col: Vec<f64> = envs.chunks_exact(e).map(|r| kernel(alpha, r, ep)).collect();
            for c in &cols {
                let up = c[p];
                for (x, y) in col.iter_mut().zip(c) {
                    *x -= up * y;
                }
            }
            for x in col.iter_mut() {
                *x /= s;
            }
            for (d, x) in diag.iter_mut().zip(&col) {
                *d -= x * x;
            }
            diag[p] = 0.0;
            for &q in &piv {
                col[q] = 0.0; // exactly zero in exact arithmetic
            }
            piv.push(p);
            cols.push(col);
        }
        let r = piv.len();

        let mut up = Packed::with_rows_capacity(r);
        for (k, &p) in piv.iter().enumerate() {
            let row: Vec<f64> = (0..k).map(|j| cols[j][p]).collect();
            up.push_row(&row, cols[k][p]);
        }
        let pivots: Vec<f64> = piv
            .iter()
            .flat_map(|&p| envs[p * e..(p + 1) * e].iter().copied())
            .collect();

        let jit = map.jitter();
        let cn: Vec<Packed> = (0..map.weights)
            .into_par_iter()
            .map(|n| {
                // S = D^-1/2 U, C = I + S^T S.
                let s =
                    Mat::<f64>::from_fn(m, r, |i, j| cols[j][i] / (map.vars[i][n] + jit).sqrt());
                let mut c = Mat::<f64>::identity(r, r);
                matmul(
                    c.as_mut(),
                    Accum::Add,
                    s.transpose(),
                    s.as_ref(),
                    1.0,
                    Par::Seq,
                );
                small_cholesky(&c)
            })
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| Error::not_positive_definite("fast path: I + U^T D^-1 U"))?;

        Ok(FastPath {
            alpha,
            env_dim: e,
            env_flat: envs.clone(),
            alpha_rows: map.alpha_rows().to_vec(),
            prior_mean: map.prior_mean.clone(),
            prior_var: map.prior_var.clone(),
            pivots,
            up,
            cn,
            tol,
        })
    }

    /// The rank `r` of the low-rank approximation of `K`.
    pub fn rank(&self) -> usize {
        self.up.dim()
    }

    /// The trace tolerance it was built with.
    pub fn tol(&self) -> f64 {
        self.tol
    }

    /// Exact posterior means (Eq. 6) and approximate variances (Eq. 7, see the
    /// type docs) of all weights at `env`. Sequential, `O(M E + M W + r E + r^2 W)`.
    pub fn query(&self, env: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        super::check_env(self.env_dim, env)?;
        let ks = kstar(self.alpha, &self.env_flat, self.env_dim, env);
        let mean = mean_from(&ks, &self.alpha_rows, &self.prior_mean);
        let mut phi = kstar(self.alpha, &self.pivots, self.env_dim, env);
        self.up.forward(&mut phi);
        let resid = (1.0 - dot(&phi, &phi)).max(0.0);
        let mut work = vec![0.0; phi.len()];
        let var = self
            .cn
            .iter()
            .zip(&self.prior_var)
            .map(|(c, s2)| resid + s2 + c.forward_norm_sq(&phi, &mut work))
            .collect();
        Ok((mean, var))
    }
}

/// Cholesky factor of a small SPD matrix (lower triangle read), packed.
fn small_cholesky(c: &Mat<f64>) -> Option<Packed> {
    let r = c.nrows();
    let mut l = Packed::with_rows_capacity(r);
    let mut row = vec![0.0; r];
    for i in 0..r {
        for j in 0..i {
            let lj = l.row(j);
            row[j] = (c[(i, j)] - dot(&row[..j], &lj[..j])) / lj[j];
        }
        let d2 = c[(i, i)] - dot(&row[..i], &row[..i]);
        if !(d2.is_finite() && d2 > 0.0) {
            return None;
        }
        l.push_row(&row[..i], d2.sqrt());
    }
    Some(l)
}
