//! The pure update rules of PRO and RWR (paper Eqs. 3–5): reward weights
//! from objective values, and the reward-weighted mean and variance update.

use crate::error::{Error, Result};

/// Reward weights `exp(-beta (o_i - min_j o_j))` (docs/formats.md) into `r`; returns
/// their sum, or an error naming the objective if a value is not finite or
/// no weight is positive and finite.
pub(crate) fn reward_weights(o: &[f64], beta: f64, r: &mut [f64], name: &str) -> Result<f64> {
    if let Some(i) = o.iter().position(|v| !v.is_finite()) {
        return Err(Error::Numerical(format!(
            "objective {name:?}: sampled value {} (sample {i}) is not finite",
            o[i]
        )));
    }
    let min = o.iter().cloned().fold(f64::INFINITY, f64::min);
    if !min.is_finite() {
        return Err(Error::Numerical(format!(
            "objective {name:?}: sampled values are not finite (minimum {min})"
        )));
    }
    let mut sum = 0.0;
    for (ri, oi) in r.iter_mut().zip(o) {
        let a = -beta * (oi - min);
        // exp(a) is exactly 0 below about -745.13; skipping the call there
        // avoids libm's slow underflow path and changes no value.
        let v = if a < -746.0 { 0.0 } else { a.exp() };
        *ri = if v.is_finite() { v } else { 0.0 };
        sum += *ri;
    }
    if !(sum > 0.0 && sum.is_finite()) {
        return Err(Error::Numerical(format!(
            "objective {name:?}: every reward weight is 0 or not finite"
        )));
    }
    Ok(sum)
}

/// Eqs. 4 and 5 for a diagonal Gaussian: given samples `w` (row-major `S x dim`),
/// reward weights `r` (sum `rsum`), the relevance `f` and the state (`mean`,
/// `var`), update the state in place. The covariance estimate uses the **old**
/// mean; weights with `f(n) = 0` are copied unchanged. Variances are floored
/// at `var_floor`.
pub(crate) fn weighted_update(
    w: &[f64],
    r: &[f64],
    rsum: f64,
    f: &[f64],
    mean: &mut [f64],
    var: &mut [f64],
    var_floor: f64,
) {
    let dim = mean.len();
    for n in 0..dim {
        if f[n] == 0.0 {
            continue;
        }
        let old = mean[n];
        let mut m = 0.0;
        let mut c = 0.0;
        for (row, ri) in w.chunks_exact(dim).zip(r) {
            let x = row[n];
            m += ri * x;
            c += ri * (x - old) * (x - old);
        }
        mean[n] = m / rsum;
        let cnn = c / rsum;
        var[n] = ((1.0 - f[n]) * var[n] + f[n] * cnn).max(var_floor);
    }
}

/// The full-covariance PRO update along one relevant direction (docs/math.md,
/// "Full-covariance PRO"): the rank-one form of Eqs. 4 and 5 in whitened
/// coordinates.
///
/// The samples were `w_i = mu + s_i b` (`s` row `i` of the standard normal
/// draws, `b = L d` the relevant whitened direction `d` mapped to the
/// weights). With the reward weights `r` (sum `rsum`):
/// `s_bar = sum r_i s_i / rsum`, `c = max(sum r_i s_i^2 / rsum, var_floor / |b|^2)`
/// (Eq. 4 along `d`, second moment about the **old** mean), then
/// `mu <- mu + s_bar b` (Eq. 4's mean) and `Sigma <- Sigma + (c - 1) b b^T`
/// (Eq. 5 with relevance 1 along `d` and 0 orthogonal to it). With
/// `b = L d`, `|d| = 1`, `Sigma - b b^T = L (I - d d^T) L^T` is positive
/// semi-definite, so the result is too. Diagonal entries of weights with
/// `b_n != 0` are then floored at `var_floor` (adding a non-negative
/// diagonal keeps it positive semi-definite). Entries of weights with
/// `b_n = 0` (mean, row and column of `Sigma`) are not written.
///
/// `cov` is row-major `dim x dim`. `3 dim^2 / 2 + 2 S` multiply-adds
/// (with `S` samples), less when `b` has zeros.
pub(crate) fn directional_update(
    b: &[f64],
    s: &[f64],
    r: &[f64],
    rsum: f64,
    mean: &mut [f64],
    cov: &mut [f64],
    var_floor: f64,
) {
    let dim = mean.len();
    assert_eq!(b.len(), dim, "directional_update: b has the wrong length");
    assert_eq!(
        cov.len(),
        dim * dim,
        "directional_update: cov is not dim x dim"
    );
    let mut m1 = 0.0;
    let mut m2 = 0.0;
    for (si, ri) in s.iter().zip(r) {
        m1 += ri * si;
        m2 += ri * si * si;
    }
    let s_bar = m1 / rsum;
    let bb: f64 = b.iter().map(|x| x * x).sum();
    let c = (m2 / rsum).max(var_floor / bb);
    let a = c - 1.0;
    for i in 0..dim {
        if b[i] == 0.0 {
            continue;
        }
        mean[i] += s_bar * b[i];
        let row = &mut cov[i * dim..(i + 1) * dim];
        for j in 0..dim {
            if b[j] != 0.0 {
                // b_i b_j before a: the same rounding for (i, j) and (j, i), so
                // the matrix stays exactly symmetric.
                row[j] += a * (b[i] * b[j]);
            }
        }
        if row[i] < var_floor {
            row[i] = var_floor;
        }
    }
}

#[cfg(test)]
mod props {
    //! Properties of the full-covariance update: it keeps the covariance exactly symmetric and
    //! positive semi-definite, and along one weight of a diagonal covariance it is the diagonal
    //! update (Eqs. 4 and 5).
    use super::*;
    use crate::linalg;
    use proptest::prelude::*;

    fn min_eigenvalue(a: &[f64], n: usize) -> f64 {
        let (vals, _) = linalg::sym_eigen(a, n).unwrap();
        vals[0]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn full_covariance_update_stays_symmetric_psd(
        dim in 1usize..9,
        rank in 1usize..9,
        factors in prop::collection::vec(-2.0f64..2.0, 81),
        scale in prop::collection::vec(-6.0f64..2.0, 9),
        dir in prop::collection::vec(-1.0f64..1.0, 9),
        draws in prop::collection::vec(-3.0f64..3.0, 2..40),
        costs in prop::collection::vec(0.0f64..5.0, 40),
        beta in 0.1f64..200.0,
    ) {
        // Sigma = A A^T with A dim x rank (rank-deficient when rank < dim),
        // rows scaled over eight orders of magnitude.
        let rank = rank.min(dim);
        let a: Vec<f64> = (0..dim * rank)
            .map(|k| factors[k] * 10f64.powf(scale[k / rank]))
            .collect();
        let mut cov: Vec<f64> = (0..dim * dim)
            .map(|k| (0..rank).map(|m| a[(k / dim) * rank + m] * a[(k % dim) * rank + m]).sum())
            .collect();
        linalg::symmetrize(&mut cov, dim);
        let trace: f64 = (0..dim).map(|i| cov[i * dim + i]).sum();
        let (l, active) = linalg::psd_cholesky(&cov, dim, "cov").unwrap();
        // A unit whitened direction on the active coordinates, b = L d.
        let mut d: Vec<f64> = (0..dim).map(|i| if active[i] { dir[i] } else { 0.0 }).collect();
        let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assume!(norm > 1e-3);
        d.iter_mut().for_each(|x| *x /= norm);
        let mut b = vec![0.0; dim];
        linalg::lower_mat_vec(&l, dim, &d, &mut b);
        let s = draws.len();
        let mut r = vec![0.0; s];
        let rsum = reward_weights(&costs[..s], beta, &mut r, "o").unwrap();
        let mut mean = vec![0.5; dim];
        directional_update(&b, &draws, &r, rsum, &mut mean, &mut cov, 1e-10);
        for i in 0..dim {
            for j in 0..dim {
                prop_assert_eq!(cov[i * dim + j].to_bits(), cov[j * dim + i].to_bits());
            }
        }
        let lmin = min_eigenvalue(&cov, dim);
        prop_assert!(lmin >= -1e-12 * trace.max(1e-300), "min eigenvalue {} (trace {})", lmin, trace);
        prop_assert!(mean.iter().all(|m| m.is_finite()));
        // And the result factors again (what the next iteration does).
        prop_assert!(linalg::psd_cholesky(&cov, dim, "cov").is_ok());
    }

    #[test]
    fn full_covariance_update_along_one_weight_is_the_diagonal_update(
        var in prop::collection::vec(1e-6f64..10.0, 1..8),
        pick in 0usize..8,
        mu in prop::collection::vec(-5.0f64..5.0, 8),
        draws in prop::collection::vec(-3.0f64..3.0, 2..30),
        costs in prop::collection::vec(0.0f64..5.0, 30),
        beta in 0.1f64..100.0,
        floor_exp in -12.0f64..-2.0,
    ) {
        // Diagonal covariance, relevance on weight n only: full-covariance PRO
        // samples w = mu + s sigma_n e_n (Eq. 2 with f = e_n) and must update
        // as Eqs. 4 and 5 do, up to rounding; everything else bit for bit.
        let dim = var.len();
        let n = pick % dim;
        let floor = 10f64.powf(floor_exp);
        let mean: Vec<f64> = mu[..dim].to_vec();
        let sd = var[n].sqrt();
        let mut b = vec![0.0; dim];
        b[n] = sd;
        let s = draws.len();
        let mut r = vec![0.0; s];
        let rsum = reward_weights(&costs[..s], beta, &mut r, "o").unwrap();
        let w: Vec<f64> = draws
            .iter()
            .flat_map(|si| (0..dim).map(|m| if m == n { mean[m] + sd * si } else { mean[m] }).collect::<Vec<_>>())
            .collect();
        let mut f = vec![0.0; dim];
        f[n] = 1.0;
        let (mut m_diag, mut v_diag) = (mean.clone(), var.clone());
        weighted_update(&w, &r, rsum, &f, &mut m_diag, &mut v_diag, floor);
        let mut m_full = mean.clone();
        let mut cov: Vec<f64> = (0..dim * dim).map(|k| if k / dim == k % dim { var[k / dim] } else { 0.0 }).collect();
        directional_update(&b, &draws, &r, rsum, &mut m_full, &mut cov, floor);
        let tol = 1e-12 * (1.0 + mean[n].abs() + sd * 3.0);
        prop_assert!((m_full[n] - m_diag[n]).abs() <= tol, "mean {} vs {}", m_full[n], m_diag[n]);
        prop_assert!((cov[n * dim + n] - v_diag[n]).abs() <= 1e-12 * (var[n] + v_diag[n]),
            "variance {} vs {}", cov[n * dim + n], v_diag[n]);
        for m in 0..dim {
            if m != n {
                prop_assert_eq!(m_full[m].to_bits(), mean[m].to_bits());
                prop_assert_eq!(cov[m * dim + m].to_bits(), var[m].to_bits());
            }
            for k in 0..dim {
                if k != m {
                    prop_assert_eq!(cov[m * dim + k], 0.0);
                }
            }
        }
    }
    }
}
