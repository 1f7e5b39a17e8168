//! Fitting the per-weight GPs (paper §4, Eqs. 6–9) and changing the stored
//! environments: [`Mapping::fit`], [`Mapping::add`], [`Mapping::truncate`]
//! and the input checks they share.

use super::*;

pub(super) fn check_rows(field: &str, rows: &[Vec<f64>], len: usize, what: &str) -> Result<()> {
    for (i, r) in rows.iter().enumerate() {
        if r.len() != len {
            return Err(Error::invalid(
                field,
                format!("row {i} has {} values, expected {len} ({what})", r.len()),
            ));
        }
        if let Some(j) = r.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                field,
                format!("row {i}, column {j}: value {} is not finite", r[j]),
            ));
        }
    }
    Ok(())
}

/// The GP's sizes against [`crate::limits`]: `M` environments, `E` values
/// each, `W` weights, and the `W` packed `M x M` factors.
pub(super) fn check_gp_size(m: usize, e: usize, w: usize) -> Result<()> {
    use crate::limits::{check_size, checked_product};
    check_size(
        "envs",
        m,
        crate::limits::MAX_ENVIRONMENTS,
        "MAX_ENVIRONMENTS",
    )?;
    check_size("envs", e, crate::limits::MAX_ENV_DIM, "MAX_ENV_DIM")?;
    check_size("means", w, crate::limits::MAX_WEIGHTS, "MAX_WEIGHTS")?;
    checked_product(
        "envs",
        &[m, m, w],
        crate::limits::MAX_GP_FACTOR_ENTRIES,
        "MAX_GP_FACTOR_ENTRIES (environments^2 x weights)",
    )?;
    Ok(())
}

pub(super) fn check_vars(rows: &[Vec<f64>]) -> Result<()> {
    for (i, r) in rows.iter().enumerate() {
        if let Some(j) = r.iter().position(|v| *v < 0.0) {
            return Err(Error::invalid(
                "vars",
                format!("row {i}, column {j}: variance {} is negative", r[j]),
            ));
        }
    }
    Ok(())
}

pub(super) fn floor_vars(rows: &mut [Vec<f64>], floor: f64) {
    for r in rows {
        for v in r.iter_mut() {
            if *v < floor {
                *v = floor;
            }
        }
    }
}

/// Column means of an `M x W` table, summed sequentially in row order.
pub(super) fn column_means(rows: &[Vec<f64>], w: usize) -> Vec<f64> {
    let mut s = vec![0.0; w];
    for r in rows {
        for (a, v) in s.iter_mut().zip(r) {
            *a += v;
        }
    }
    let m = rows.len() as f64;
    s.iter().map(|a| a / m).collect()
}

/// Whether a pivot `d2 = L_ii^2` is acceptable for a diagonal entry `a_ii`.
#[inline]
pub(super) fn pivot_ok(d2: f64, a_ii: f64) -> bool {
    d2.is_finite() && d2 > f64::EPSILON * a_ii
}

impl Mapping {
    /// Fit the GPs (paper §4, Eqs. 6–9) to `M` environments `envs` (each of
    /// length `E`), the weight means `means` (`M x W`) and variances `vars`
    /// (`M x W`).
    ///
    /// Validates `M >= 1`, equal environment lengths `E >= 1`, equal weight
    /// lengths `W >= 1`, all values finite, variances `>= 0` (then floored at
    /// `config.var_floor`), and the config. Factorizes `K + Sigma_n` for every
    /// weight (in parallel), adding jitter if needed (see the module docs).
    pub fn fit(
        config: GpConfig,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        mut vars: Vec<Vec<f64>>,
    ) -> Result<Mapping> {
        config.validate()?;
        let m = envs.len();
        if m == 0 {
            return Err(Error::invalid("envs", "need at least one environment"));
        }
        let e = envs[0].len();
        if e == 0 {
            return Err(Error::invalid(
                "envs",
                "environments must have at least one value",
            ));
        }
        check_rows("envs", &envs, e, "as in row 0")?;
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
        check_rows("means", &means, w, "as in row 0")?;
        if vars.len() != m {
            return Err(Error::invalid(
                "vars",
                format!("{} rows for {m} environments", vars.len()),
            ));
        }
        check_rows("vars", &vars, w, "one per weight")?;
        check_vars(&vars)?;
        check_gp_size(m, e, w)?;
        floor_vars(&mut vars, config.var_floor);
        Self::build(config, envs, means, vars, 0)
    }

    /// Factorize from scratch with jitter levels starting at `start_level`.
    /// The data are already validated and floored.
    pub(super) fn build(
        config: GpConfig,
        envs: Vec<Vec<f64>>,
        means: Vec<Vec<f64>>,
        vars: Vec<Vec<f64>>,
        start_level: usize,
    ) -> Result<Mapping> {
        let m = envs.len();
        let e = envs[0].len();
        let w = means[0].len();
        let env_flat: Vec<f64> = envs.iter().flatten().copied().collect();
        let prior_mean = column_means(&means, w);
        let prior_var = column_means(&vars, w);

        // K, column-major, lower triangle only (Eq. 8's K_{1:M,1:M}).
        let mut kmat = vec![0.0; m * m];
        kmat.par_chunks_mut(m).enumerate().for_each(|(j, col)| {
            let ej = &env_flat[j * e..(j + 1) * e];
            for (i, c) in col.iter_mut().enumerate().skip(j) {
                *c = kernel(config.alpha, &env_flat[i * e..(i + 1) * e], ej);
            }
        });

        for (level, &jit) in JITTER_LEVELS.iter().enumerate().skip(start_level) {
            let factors: Vec<Option<Packed>> = (0..w)
                .into_par_iter()
                .map(|n| factor_one(&kmat, m, |i| vars[i][n] + jit))
                .collect();
            if factors.iter().any(|f| f.is_none()) {
                continue;
            }
            let gps: Vec<WeightGp> = factors
                .into_par_iter()
                .enumerate()
                .map(|(n, l)| {
                    let l = l.expect("checked above");
                    let mut fy: Vec<f64> = means.iter().map(|r| r[n]).collect();
                    l.forward(&mut fy);
                    let mut f1 = vec![1.0; m];
                    l.forward(&mut f1);
                    WeightGp { l, fy, f1 }
                })
                .collect();
            let map = Mapping {
                config,
                envs,
                means,
                vars,
                env_flat,
                env_dim: e,
                weights: w,
                prior_mean,
                prior_var,
                gps,
                alpha_rows: OnceLock::new(),
                jitter_level: level,
                row_stamp: vec![next_generation(); m],
            };
            // Computed eagerly after a fit or refactorization (queries follow).
            map.alpha_rows();
            return Ok(map);
        }
        Err(Error::NotPositiveDefinite {
            matrix: format!("the GP matrix K + Sigma of {m} environments"),
            detail: format!(
                " even with jitter {:e} on the diagonal; the dataset probably holds duplicated \
                 environments with (near) zero variances: raise var_floor",
                JITTER_LEVELS[JITTER_LEVELS.len() - 1]
            ),
        })
    }

    /// Forget `alpha_n` after a change; the table is recomputed by the next
    /// [`Mapping::query_mean`] or [`Mapping::query`].
    pub(super) fn invalidate(&mut self) {
        self.alpha_rows = OnceLock::new();
    }

    /// The `M x W` table of `alpha_n` (Eq. 6 weights), computed on first use
    /// after a change: one back substitution per weight, in parallel.
    ///
    /// The table is computed outside any lock: concurrent first callers may
    /// each compute it (identically) and one result is kept, so calling
    /// this from inside a rayon task can neither deadlock nor re-enter.
    pub(crate) fn alpha_rows(&self) -> &[f64] {
        if let Some(a) = self.alpha_rows.get() {
            return a;
        }
        let w = self.weights;
        let m = self.len();
        let cols: Vec<Vec<f64>> = self
            .gps
            .par_iter()
            .zip(self.prior_mean.par_iter())
            .map(|(gp, &mu)| gp.alpha(mu))
            .collect();
        let mut rows = vec![0.0; m * w];
        for (n, col) in cols.iter().enumerate() {
            for (i, a) in col.iter().enumerate() {
                rows[i * w + n] = *a;
            }
        }
        let _ = self.alpha_rows.set(rows);
        self.alpha_rows.get().expect("just set")
    }

    pub(super) fn check_env(&self, env: &[f64]) -> Result<()> {
        check_env(self.env_dim, env)
    }

    /// Add one environment with its weight means and variances without
    /// refactorizing (docs/math.md): each factor gets one appended row (a forward
    /// solve, `O(M^2)` per weight), the forward-solved vectors one entry
    /// (`O(M)`), and the prior mean and variance are recomputed. The weights
    /// `alpha_n` of the mean query are not refreshed here: that back
    /// substitution (`O(M^2)` per weight) runs lazily at the next
    /// [`Mapping::query_mean`] or [`Mapping::query`], so a sequence of adds
    /// (or the self-improvement loop, which only calls [`Mapping::infer`])
    /// never pays for it.
    ///
    /// If a new pivot is not positive (numerically), the whole mapping is
    /// refactored with the next jitter level (see the module docs). On error
    /// the mapping is left unchanged.
    pub fn add(&mut self, env: Vec<f64>, mean: Vec<f64>, var: Vec<f64>) -> Result<()> {
        self.check_env(&env)?;
        let m = self.len();
        let e = self.env_dim;
        let alpha = self.config.alpha;
        let knew: Vec<f64> = (0..m)
            .map(|i| kernel(alpha, &self.env_flat[i * e..(i + 1) * e], &env))
            .collect();
        self.add_rows(env, mean, var, |gp, _| {
            let mut l = knew.clone();
            gp.l.forward(&mut l);
            l
        })
    }

    /// [`Mapping::add`] for the environment of an [`Inference`] made on this
    /// mapping, reusing its forward solves `L_n^-1 k_*` as the appended rows
    /// of the factors: the add is then `O(M W)` instead of `O(M^2 W)`. The
    /// result is bit-identical to `add(inference.env().to_vec(), mean, var)`.
    /// If environments were appended since the inference, it is first brought
    /// up to date ([`Mapping::update_inference`]); if the factors changed
    /// otherwise (a truncate below its rows, a refactorization with jitter,
    /// an inference from another mapping), this falls back to
    /// [`Mapping::add`].
    pub fn add_inferred(
        &mut self,
        mut inference: Inference,
        mean: Vec<f64>,
        var: Vec<f64>,
    ) -> Result<()> {
        if !self.extends(&inference) {
            return self.add(inference.env, mean, var);
        }
        if inference.len < self.len() {
            self.update_inference(&mut inference)?;
        }
        let solves = inference.solves;
        self.add_rows(inference.env, mean, var, |_, n| solves[n].clone())
    }

    /// Validate the new row, compute each weight's appended factor row with
    /// `row(gp, n)` (`L_n^-1 k_new`), and append (or refactor with jitter).
    pub(super) fn add_rows(
        &mut self,
        env: Vec<f64>,
        mean: Vec<f64>,
        mut var: Vec<f64>,
        row: impl Fn(&WeightGp, usize) -> Vec<f64> + Sync,
    ) -> Result<()> {
        self.check_env(&env)?;
        let w = self.weights;
        check_rows("mean", std::slice::from_ref(&mean), w, "one per weight")?;
        check_rows("var", std::slice::from_ref(&var), w, "one per weight")
            .and_then(|_| check_vars(std::slice::from_ref(&var)))
            .map_err(|e| match e {
                Error::Invalid { message, .. } => Error::invalid("var", message),
                other => other,
            })?;
        floor_vars(std::slice::from_mut(&mut var), self.config.var_floor);

        let jit = self.jitter();
        let rows: Vec<Option<(Vec<f64>, f64)>> = self
            .gps
            .par_iter()
            .enumerate()
            .map(|(n, gp)| {
                let l = row(gp, n);
                let a = 1.0 + var[n] + jit;
                let d2 = a - dot(&l, &l);
                pivot_ok(d2, a).then(|| (l, d2.sqrt()))
            })
            .collect();

        if rows.iter().any(|r| r.is_none()) {
            // Refactor everything with the next jitter level.
            let mut envs = self.envs.clone();
            let mut means = self.means.clone();
            let mut vars = self.vars.clone();
            envs.push(env);
            means.push(mean);
            vars.push(var);
            let fresh = Self::build(self.config, envs, means, vars, self.jitter_level + 1)?;
            *self = fresh;
            return Ok(());
        }

        self.env_flat.extend_from_slice(&env);
        self.envs.push(env);
        self.means.push(mean);
        self.vars.push(var);
        self.row_stamp.push(next_generation());
        self.prior_mean = column_means(&self.means, w);
        self.prior_var = column_means(&self.vars, w);
        let ynew = self.means.last().expect("just pushed");
        self.gps
            .par_iter_mut()
            .zip(rows.into_par_iter())
            .enumerate()
            .for_each(|(n, (gp, row))| {
                let (l, d) = row.expect("checked above");
                let fy = (ynew[n] - dot(&l, &gp.fy)) / d;
                let f1 = (1.0 - dot(&l, &gp.f1)) / d;
                gp.fy.push(fy);
                gp.f1.push(f1);
                gp.l.push_row(&l, d);
            });
        self.invalidate();
        Ok(())
    }

    /// Drop every environment after the first `m` (no-op if `m >= len()`).
    ///
    /// The leading block of a Cholesky factor is the factor of the leading
    /// block, so this only shortens the stored factors; the prior mean and
    /// variance are recomputed and `alpha_n` refreshed (one back substitution
    /// per weight, `O(m^2)`). The jitter level is kept.
    ///
    /// # Panics
    /// If `m == 0` (a mapping holds at least one environment).
    #[track_caller]
    pub fn truncate(&mut self, m: usize) {
        assert!(m >= 1, "a mapping must keep at least one environment");
        if m >= self.len() {
            return;
        }
        self.envs.truncate(m);
        self.means.truncate(m);
        self.vars.truncate(m);
        self.env_flat.truncate(m * self.env_dim);
        self.row_stamp.truncate(m);
        self.prior_mean = column_means(&self.means, self.weights);
        self.prior_var = column_means(&self.vars, self.weights);
        for gp in &mut self.gps {
            gp.l.truncate(m);
            gp.fy.truncate(m);
            gp.f1.truncate(m);
        }
        self.invalidate();
    }
}
