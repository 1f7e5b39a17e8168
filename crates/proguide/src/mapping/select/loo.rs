//! The closed-form leave-one-out predictive log-likelihood of the stored
//! weight means (Rasmussen and Williams 2006, §5.4.2; see the module
//! documentation of [`super`] for the formulas) and its predictions.

use super::*;

impl Data {
    pub(super) fn new(
        envs: &[Vec<f64>],
        means: &[Vec<f64>],
        vars: &[Vec<f64>],
        var_floor: f64,
    ) -> Result<Data> {
        GpConfig {
            alpha: 1.0,
            var_floor,
        }
        .validate()?;
        let m = envs.len();
        if m < 2 {
            return Err(Error::invalid(
                "envs",
                format!("leave-one-out needs at least 2 environments, got {m}"),
            ));
        }
        let e = envs[0].len();
        if e == 0 {
            return Err(Error::invalid(
                "envs",
                "environments must have at least one value",
            ));
        }
        check_rows("envs", envs, e, "as in row 0")?;
        if means.len() != m {
            return Err(Error::invalid(
                "means",
                format!("{} rows for {m} environments", means.len()),
            ));
        }
        let w = means[0].len();
        if w == 0 {
            return Err(Error::invalid("means", "need at least one weight"));
        }
        check_rows("means", means, w, "as in row 0")?;
        if vars.len() != m {
            return Err(Error::invalid(
                "vars",
                format!("{} rows for {m} environments", vars.len()),
            ));
        }
        check_rows("vars", vars, w, "one per weight")?;
        check_vars(vars)?;
        check_gp_size(m, e, w)?;
        let mut v = vars.to_vec();
        floor_vars(&mut v, var_floor);
        Ok(Data {
            m,
            e,
            env_flat: envs.iter().flatten().copied().collect(),
            y: (0..w)
                .map(|n| means.iter().map(|r| r[n]).collect())
                .collect(),
            s: (0..w).map(|n| v.iter().map(|r| r[n]).collect()).collect(),
        })
    }

    pub(super) fn env(&self, i: usize) -> &[f64] {
        &self.env_flat[i * self.e..(i + 1) * self.e]
    }

    /// The entries at `idx`, in that order.
    pub(super) fn subset(&self, idx: &[usize]) -> Data {
        Data {
            m: idx.len(),
            e: self.e,
            env_flat: idx.iter().flat_map(|&i| self.env(i).to_vec()).collect(),
            y: self
                .y
                .iter()
                .map(|c| idx.iter().map(|&i| c[i]).collect())
                .collect(),
            s: self
                .s
                .iter()
                .map(|c| idx.iter().map(|&i| c[i]).collect())
                .collect(),
        }
    }

    /// `K` for `alpha`, column-major, lower triangle (as the mapping's fit).
    pub(super) fn kmat(&self, alpha: f64) -> Vec<f64> {
        let (m, e) = (self.m, self.e);
        let mut k = vec![0.0; m * m];
        k.par_chunks_mut(m).enumerate().for_each(|(j, col)| {
            let ej = &self.env_flat[j * e..(j + 1) * e];
            for (i, c) in col.iter_mut().enumerate().skip(j) {
                *c = kernel(alpha, &self.env_flat[i * e..(i + 1) * e], ej);
            }
        });
        k
    }
}

/// `M` evenly spaced indices out of `m` (all when `m <= n`).
pub(super) fn spread_indices(m: usize, n: usize) -> Vec<usize> {
    if m <= n {
        (0..m).collect()
    } else {
        (0..n).map(|j| j * m / n).collect()
    }
}

/// One weight's LOO: `None` if the factorization fails at this jitter
/// (`Err(())`: the candidate is numerically unreliable); else its profiled
/// log-likelihood, the predictions if asked for, and the log-likelihood's
/// per-entry terms (they sum to it).
pub(super) type WeightLoo = std::result::Result<Option<(f64, Option<Prediction>, Vec<f64>)>, ()>;

/// One weight's LOO means, variances (unscaled) and the scale `s^2`.
pub(super) type Prediction = (Vec<f64>, Vec<f64>, f64);

pub(super) fn loo_weight(
    kmat: &[f64],
    m: usize,
    y: &[f64],
    s: &[f64],
    jit: f64,
    predict: bool,
) -> WeightLoo {
    let diag = |i: usize| kmat[i * m + i] + s[i] + jit;
    let mut a = Mat::<f64>::from_fn(m, m, |i, j| {
        if i > j {
            kmat[j * m + i]
        } else if i == j {
            diag(i)
        } else {
            0.0
        }
    });
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        m,
        Par::Seq,
        Default::default(),
    ));
    if cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .is_err()
    {
        return Ok(None);
    }
    for i in 0..m {
        let d = a[(i, i)];
        if !pivot_ok(d * d, diag(i)) {
            return Ok(None);
        }
    }
    // L^-1 (lower triangle; the strict upper stays 0).
    let mut li = Mat::<f64>::zeros(m, m);
    invert_lower_triangular(li.as_mut(), a.as_ref(), Par::Seq);
    drop(a);
    let ybar = y.iter().sum::<f64>() / m as f64;
    let yc: Vec<f64> = y.iter().map(|v| v - ybar).collect();
    // u = L^-1 y', v = L^-1 1 (column sweeps).
    let mut u = vec![0.0; m];
    let mut v = vec![0.0; m];
    for j in 0..m {
        let col = &li.col_as_slice(j)[j..];
        let (yj, uj) = (yc[j], 1.0);
        for ((ui, vi), l) in u[j..].iter_mut().zip(&mut v[j..]).zip(col) {
            *ui += l * yj;
            *vi += l * uj;
        }
    }
    // c = L^-T u, d = L^-T v, z = squared column norms of L^-1.
    let (mut sum_lz, mut sum_q) = (0.0, 0.0);
    // Per entry: ln z_i and r_i^2 z_i, for the per-entry terms below.
    let mut terms = Vec::with_capacity(m);
    let mut pred = predict.then(|| (Vec::with_capacity(m), Vec::with_capacity(m)));
    let scale = 1.0 / (m as f64 - 1.0);
    for j in 0..m {
        let col = &li.col_as_slice(j)[j..];
        let (mut c, mut d, mut z) = (0.0, 0.0, 0.0);
        for ((l, ui), vi) in col.iter().zip(&u[j..]).zip(&v[j..]) {
            c += l * ui;
            d += l * vi;
            z += l * l;
        }
        let var = 1.0 / z;
        if !(var.is_finite() && z > 0.0 && var >= 0.5 * (s[j] + jit)) {
            return Err(());
        }
        let r = (c + yc[j] * d * scale) / z;
        sum_lz += z.ln();
        sum_q += r * r * z;
        terms.push((z.ln(), r * r * z));
        if let Some((mu, vv)) = pred.as_mut() {
            mu.push(y[j] - r);
            vv.push(var);
        }
    }
    // The scale s^2 of the predictive variances that maximizes the LOO
    // log-likelihood, in closed form (module docs); a weight whose means are
    // all equal (every residual exactly 0) says nothing about alpha.
    let mf = m as f64;
    let s2 = sum_q / mf;
    let (ll, per_entry) = if s2 > 0.0 {
        let c0 = -0.5 * ((2.0 * std::f64::consts::PI).ln() + s2.ln());
        (
            -0.5 * mf * ((2.0 * std::f64::consts::PI).ln() + 1.0 + s2.ln()) + 0.5 * sum_lz,
            terms
                .iter()
                .map(|&(lz, q)| c0 + 0.5 * lz - 0.5 * q / s2)
                .collect(),
        )
    } else {
        (0.0, vec![0.0; m])
    };
    if !ll.is_finite() {
        return Err(());
    }
    Ok(Some((ll, pred.map(|(mu, v)| (mu, v, s2)), per_entry)))
}

/// A scored candidate ([`score`]).
pub(super) struct Scored {
    /// The LOO log-likelihood, summed over entries and weights.
    pub(super) total: f64,
    /// Per weight, the predictions if asked for.
    pub(super) preds: Vec<Option<Prediction>>,
    /// The jitter used.
    pub(super) jitter: f64,
    /// The standard error of `total` over the entries: `sqrt(M)` times the
    /// sample standard deviation of the entries' terms (each summed over the
    /// weights).
    pub(super) std_error: f64,
}

/// Score `alpha` on `data`, `None` when rejected (see the module docs).
pub(super) fn score(data: &Data, alpha: f64, predict: bool) -> Option<Scored> {
    let m = data.m;
    let kmat = data.kmat(alpha);
    for &jit in JITTER_LEVELS.iter() {
        let per: Vec<WeightLoo> = data
            .y
            .par_iter()
            .zip(data.s.par_iter())
            .map(|(y, s)| loo_weight(&kmat, m, y, s, jit, predict))
            .collect();
        if per.iter().any(|p| p.is_err()) {
            return None;
        }
        if per.iter().any(|p| matches!(p, Ok(None))) {
            continue;
        }
        let mut total = 0.0;
        let mut preds = Vec::with_capacity(per.len());
        let mut entry = vec![0.0; m];
        for p in per {
            let (ll, pr, terms) = p.expect("checked").expect("checked");
            total += ll;
            preds.push(pr);
            for (e, t) in entry.iter_mut().zip(&terms) {
                *e += t;
            }
        }
        let mean = entry.iter().sum::<f64>() / m as f64;
        let ss: f64 = entry.iter().map(|e| (e - mean) * (e - mean)).sum();
        let std_error = (m as f64 * ss / (m as f64 - 1.0)).sqrt();
        return Some(Scored {
            total,
            preds,
            jitter: jit,
            std_error,
        });
    }
    None
}

/// The LOO log-likelihood of the stored means for one `alpha`, summed over
/// entries and weights (see the [module docs](crate::mapping::select)): `-inf` when the
/// candidate is rejected as numerically unreliable or no jitter level makes
/// `K + Sigma` positive definite. Validation as [`crate::mapping::Mapping::fit`], plus
/// `M >= 2`; `vars` are floored at `var_floor` first.
pub fn loo_log_likelihood(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    alpha: f64,
    var_floor: f64,
) -> Result<f64> {
    GpConfig { alpha, var_floor }.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    Ok(score(&data, alpha, false).map_or(f64::NEG_INFINITY, |s| s.total))
}

/// The LOO predictive means and variances of every entry and weight for one
/// `alpha` (what [`loo_log_likelihood`] scores). Errors with
/// [`Error::Numerical`] when the candidate is rejected.
pub fn loo_predictions(
    envs: &[Vec<f64>],
    means: &[Vec<f64>],
    vars: &[Vec<f64>],
    alpha: f64,
    var_floor: f64,
) -> Result<LooPredictions> {
    GpConfig { alpha, var_floor }.validate()?;
    let data = Data::new(envs, means, vars, var_floor)?;
    let Scored {
        total: ll,
        preds,
        jitter,
        ..
    } = score(&data, alpha, true).ok_or_else(|| {
        Error::Numerical(format!(
            "leave-one-out at alpha = {alpha:e}: K + Sigma is too ill-conditioned for diag(A^-1) \
             (or not positive definite with any jitter)"
        ))
    })?;
    let m = data.m;
    let w = preds.len();
    let mut mean = vec![vec![0.0; w]; m];
    let mut var = vec![vec![0.0; w]; m];
    let mut scale = vec![0.0; w];
    for (n, p) in preds.into_iter().enumerate() {
        let (mu, v, s2) = p.expect("predictions requested");
        scale[n] = s2;
        for i in 0..m {
            mean[i][n] = mu[i];
            var[i][n] = v[i];
        }
    }
    Ok(LooPredictions {
        log_likelihood: ll,
        mean,
        var,
        scale,
        jitter,
    })
}
