//! Queries of a fitted [`Mapping`]: posterior means and variances at an
//! environment (Eqs. 6 and 7) and the incremental [`Inference`]s.

use super::*;

impl Mapping {
    /// The kernel vector `k_*` between `env` and every stored environment.
    pub(super) fn kstar(&self, env: &[f64]) -> Vec<f64> {
        kstar(self.config.alpha, &self.env_flat, self.env_dim, env)
    }

    /// Posterior means of all weights at `env` (Eq. 6):
    /// `mu_{w_n} + k_*^T (K + Sigma_n)^-1 (y_n - mu_{w_n} 1)`, from the cached
    /// `alpha_n` in `O(M E + M W)`. The first call after an
    /// [`add`](Mapping::add) or [`truncate`](Mapping::truncate) also
    /// computes `alpha_n` (`O(M^2 W)`; see [`Mapping::prepare_queries`]).
    pub fn query_mean(&self, env: &[f64]) -> Result<Vec<f64>> {
        self.check_env(env)?;
        let ks = self.kstar(env);
        Ok(mean_from(&ks, self.alpha_rows(), &self.prior_mean))
    }

    /// Posterior means (Eq. 6) and variances (Eq. 7) of all weights at `env`,
    /// exact: `var_n = k(e,e) + sigma^2_{w_n} - |L_n^-1 k_*|^2` with one
    /// forward substitution per weight (`O(M^2 W)`, parallel across weights).
    /// Variances are clamped at 0 against rounding.
    pub fn query(&self, env: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        self.check_env(env)?;
        let ks = self.kstar(env);
        let mean = mean_from(&ks, self.alpha_rows(), &self.prior_mean);
        let m = self.len();
        let var: Vec<f64> = self
            .gps
            .par_iter()
            .zip(self.prior_var.par_iter())
            .map_init(
                || vec![0.0; m],
                |work, (gp, &s2)| (1.0 + s2 - gp.l.forward_norm_sq(&ks, work)).max(0.0),
            )
            .collect();
        Ok((mean, var))
    }

    /// Exact posterior means (Eq. 6) and variances (Eq. 7) at `env` from one
    /// forward substitution per weight, kept for a following
    /// [`Mapping::add_inferred`] of the same environment (the self-improvement
    /// loop of docs/math.md queries an environment and then adds it).
    ///
    /// With `v_n = L_n^-1 k_*`: `var_n = k(e,e) + sigma^2_{w_n} - |v_n|^2`
    /// (clamped at 0) as in [`Mapping::query`], and the mean is
    /// `mu_{w_n} + v_n^T (L_n^-1 y_n - mu_{w_n} L_n^-1 1)`, which is Eq. 6
    /// (`k_*^T A_n^-1 (y_n - mu 1)` with `A_n^-1 = L_n^-T L_n^-1`) without the
    /// back-substituted `alpha_n`. It agrees with [`Mapping::query`]'s mean up
    /// to rounding (not bit for bit). `O(M^2 W)`, parallel across weights,
    /// bit-identical for any number of threads.
    pub fn infer(&self, env: &[f64]) -> Result<Inference> {
        let mut v = self.infer_many(std::slice::from_ref(&env.to_vec()))?;
        Ok(v.pop().expect("one inference"))
    }

    /// [`Mapping::infer`] for several environments at once: the factors are
    /// streamed from memory once for all of them (the triangular solves are
    /// memory-bound one at a time), so a batch of `B` costs about as much
    /// memory traffic as one inference. Each result is bit-identical to
    /// `infer` of its environment.
    pub fn infer_many(&self, envs: &[Vec<f64>]) -> Result<Vec<Inference>> {
        let mut out = self.start_inferences(envs)?;
        self.advance_inferences(&mut out, usize::MAX);
        for inf in &mut out {
            self.finish(inf);
        }
        Ok(out)
    }

    /// Unfinished inferences for `envs` that cover no environment yet (empty
    /// `mean` and `var`); [`Mapping::advance_inferences`] extends their solves
    /// and [`Mapping::update_inference`] completes them. Lets a caller spread
    /// the `O(M^2 W)` solves of a batch over several steps (the
    /// self-improvement loop overlaps them with PRO runs).
    pub fn start_inferences(&self, envs: &[Vec<f64>]) -> Result<Vec<Inference>> {
        for e in envs {
            self.check_env(e)?;
        }
        Ok(envs
            .iter()
            .map(|e| Inference {
                mean: Vec::new(),
                var: Vec::new(),
                env: e.clone(),
                solves: (0..self.weights)
                    .map(|_| Vec::with_capacity(self.len() + 64))
                    .collect(),
                sq: vec![0.0; self.weights],
                len: 0,
                stamp: 0,
            })
            .collect())
    }

    /// Extend the forward solves of a batch of inferences by up to `rows`
    /// rows of the current factors, streaming each factor row once for the
    /// whole batch (parallel across weights). Inferences that no longer match
    /// the factors (a refactorization happened) restart from row 0. `mean`
    /// and `var` are left as they are; call [`Mapping::update_inference`]
    /// before using them.
    pub fn advance_inferences(&self, infs: &mut [Inference], rows: usize) {
        for inf in infs.iter_mut() {
            if inf.len > 0 && !self.extends(inf) {
                inf.solves.iter_mut().for_each(|v| v.clear());
                inf.sq.iter_mut().for_each(|s| *s = 0.0);
                inf.len = 0;
            }
        }
        let m = self.len();
        // Group by current length (normally one group: a batch started together).
        let mut lens: Vec<usize> = infs.iter().map(|i| i.len).collect();
        lens.sort_unstable();
        lens.dedup();
        for start in lens {
            if start >= m {
                continue;
            }
            let end = start.saturating_add(rows).min(m);
            let group: Vec<usize> = (0..infs.len()).filter(|&k| infs[k].len == start).collect();
            let ks: Vec<Vec<f64>> = group.iter().map(|&k| self.kstar(&infs[k].env)).collect();
            let rhs: Vec<&[f64]> = ks.iter().map(|k| k.as_slice()).collect();
            // Per weight: move the group's solves out, extend, move back.
            let mut per: Vec<(Vec<Vec<f64>>, Vec<f64>)> = (0..self.weights)
                .map(|n| {
                    let vs = group
                        .iter()
                        .map(|&k| std::mem::take(&mut infs[k].solves[n]))
                        .collect();
                    let sq = group.iter().map(|&k| infs[k].sq[n]).collect();
                    (vs, sq)
                })
                .collect();
            self.gps
                .par_iter()
                .zip(per.par_iter_mut())
                .for_each(|(gp, (vs, sq))| gp.l.forward_extend(&rhs, vs, sq, end));
            for (n, (vs, sq)) in per.into_iter().enumerate() {
                for ((&k, v), s) in group.iter().zip(vs).zip(sq) {
                    infs[k].solves[n] = v;
                    infs[k].sq[n] = s;
                }
            }
            for &k in &group {
                infs[k].len = end;
                infs[k].stamp = self.row_stamp[end - 1];
            }
        }
    }

    /// Compute the state [`Mapping::query_mean`] needs now (the `alpha_n`
    /// back substitutions deferred by [`Mapping::add`] and
    /// [`Mapping::truncate`], `O(M^2 W)`), so that the next mean query costs
    /// only `O(M E + M W)`: call it before a real-time loop (e.g. the 1 kHz
    /// virtual guide) after changing the mapping. A no-op when up to date.
    pub fn prepare_queries(&self) {
        self.alpha_rows();
    }

    /// Whether `inf` was solved against the leading rows of the current factors.
    pub(super) fn extends(&self, inf: &Inference) -> bool {
        inf.solves.len() == self.weights
            && inf.len <= self.len()
            && (inf.len == 0 || self.row_stamp[inf.len - 1] == inf.stamp)
    }

    /// Bring `inf` up to date with this mapping: if environments were appended
    /// since it was made, extend its forward solves by the new rows
    /// (`O(M)` per weight and row) and recompute the mean and variance with
    /// the current prior; if the factors changed otherwise (or `inf` comes
    /// from another mapping), infer afresh. Afterwards `inf` is bit-identical
    /// to `self.infer(inf.env())`.
    pub fn update_inference(&self, inf: &mut Inference) -> Result<()> {
        if !self.extends(inf) {
            *inf = self.infer(&inf.env)?;
            return Ok(());
        }
        let m = self.len();
        if inf.len < m {
            let ks = self.kstar(&inf.env);
            let rhs = [ks.as_slice()];
            let extend = |(gp, (v, s)): (&WeightGp, (&mut Vec<f64>, &mut f64))| {
                let mut sq = [*s];
                gp.l.forward_extend(&rhs, std::slice::from_mut(v), &mut sq, m);
                *s = sq[0];
            };
            if (m - inf.len) * m * self.weights > 1 << 16 {
                self.gps
                    .par_iter()
                    .zip(inf.solves.par_iter_mut().zip(inf.sq.par_iter_mut()))
                    .for_each(extend);
            } else {
                self.gps
                    .iter()
                    .zip(inf.solves.iter_mut().zip(inf.sq.iter_mut()))
                    .for_each(extend);
            }
            inf.len = m;
            inf.stamp = self.row_stamp[m - 1];
        }
        self.finish(inf);
        Ok(())
    }

    /// Mean and variance of an inference from its solves and the current prior.
    pub(super) fn finish(&self, inf: &mut Inference) {
        inf.mean.clear();
        inf.var.clear();
        for (n, gp) in self.gps.iter().enumerate() {
            let (mu, s2) = (self.prior_mean[n], self.prior_var[n]);
            let mut acc = 0.0;
            for ((vi, fy), f1) in inf.solves[n].iter().zip(&gp.fy).zip(&gp.f1) {
                acc += vi * (fy - mu * f1);
            }
            inf.mean.push(mu + acc);
            inf.var.push((1.0 + s2 - inf.sq[n]).max(0.0));
        }
    }
}

/// Check a query environment: `env_dim` values, all finite.
pub(crate) fn check_env(env_dim: usize, env: &[f64]) -> Result<()> {
    if env.len() != env_dim {
        return Err(Error::invalid(
            "env",
            format!(
                "environment has {} values, the mapping expects {env_dim}",
                env.len()
            ),
        ));
    }
    if let Some(j) = env.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "env",
            format!("value {} at index {j} is not finite", env[j]),
        ));
    }
    if let Some(j) = env
        .iter()
        .position(|v| v.abs() > crate::limits::MAX_ABS_VALUE)
    {
        return Err(Error::invalid(
            "env",
            format!(
                "value {:e} at index {j} is too large (at most {:e}, proguide::limits::MAX_ABS_VALUE)",
                env[j],
                crate::limits::MAX_ABS_VALUE
            ),
        ));
    }
    Ok(())
}
