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
