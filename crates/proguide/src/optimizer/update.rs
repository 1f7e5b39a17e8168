//! The pure update rules of PRO and RWR (paper Eqs. 3–5): reward weights
//! from objective values, and the reward-weighted mean and variance update.

use crate::error::{Error, Result};

/// Reward weights `exp(-beta (o_i - min_j o_j))` (docs/formats.md) into `r`; returns
/// their sum, or an error naming the objective if a value is not finite or
/// no weight is positive and finite.
pub fn reward_weights(o: &[f64], beta: f64, r: &mut [f64], name: &str) -> Result<f64> {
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
pub fn weighted_update(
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
pub fn directional_update(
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
