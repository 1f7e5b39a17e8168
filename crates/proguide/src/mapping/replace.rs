//! Inference at a stored environment, replacement and removal of its entry,
//! without refactorizing (the arm's self-improvement loop, paper §5.3: one inference
//! per environment of the initial dataset, a solved result replaces that
//! environment's entry).
//!
//! # Inference at a stored environment `q`
//! With `A = K + Sigma + j I = L L^T`, `c = sigma^2_q + j` (the entry's
//! noise), `b = y - mu 1` and `u = L^-1 e_q` (zero before row `q`, so one
//! forward substitution over the trailing rows `q..M`, `O((M - q)^2)` per
//! weight): `k_* = K e_q = A e_q - c e_q`, hence
//! - Eq. 6: `mean = mu + k_*^T A^-1 b = y_q - c (A^-1 b)_q` with
//!   `(A^-1 b)_q = u^T (L^-1 y - mu L^-1 1)`;
//! - Eq. 7: `var = 1 + sigma^2_prior - k_*^T A^-1 k_* = sigma^2_prior + c - c^2 |u|^2`
//!   (clamped at 0; `c |u|^2 <= 1` because `A >= c e_q e_q^T`).
//!
//! # Replacing entry `q`
//! New mean `y'_q` and variance `sigma'^2_q`: the noise changes by
//! `delta = sigma'^2_q - sigma^2_q` on one diagonal entry, `A' = A + delta e_q e_q^T`.
//! With `v = sqrt|delta| u` the factor of `I + sign(delta) v v^T` is a
//! structured lower-triangular `F` (identity before row `q`) and `L' = L F`
//! (Gill, Golub, Murray and Saunders 1974): the rows `q..M` of `L` are
//! rewritten in `O((M - q)^2)` per weight, the forward-solved vectors follow in
//! `O(M - q)` (`L'^-1 x = F^-1 L^-1 x`), the prior mean and variance are
//! recomputed, and `alpha_n` is refreshed lazily as after an add. The `u` of
//! the inference that came just before is reused, so an inference plus a
//! replacement streams the trailing rows of each factor about three times.
//! If the downdate loses positive definiteness numerically (or a new pivot
//! is too small), the mapping is refactored from its data with the next
//! jitter level, as [`Mapping::add`] does.
//!
//! # Removing entry `q`
//! With `L = [[L11, 0, 0], [l21^T, l22, 0], [L31, l32, L33]]` (row `q` in the
//! middle), deleting row and column `q` of `A` leaves
//! `[[L11, 0], [L31, L33']]` with `L33' L33'^T = L33 L33^T + l32 l32^T`: a
//! rank-one *update* of the trailing block, `L33' = L33 F` with `F` the
//! structured factor of `I + v v^T`, `v = L33^-1 l32` (always positive
//! definite: no jitter is ever needed). The forward-solved vectors follow as
//! `f3' = F^-1 (f3 + f_q v)`. `O((M - q) M)` moves and `O((M - q)^2)`
//! arithmetic per weight (the multimodal mapping moves an entry to another
//! mode's GP when its mean changes side).

use super::packed::Rank1Factor;
use super::{check_rows, check_vars, column_means, floor_vars, next_generation, pivot_ok, Mapping};
use crate::error::{Error, Result};
use rayon::prelude::*;

/// The posterior means and variances at a stored environment
/// ([`Mapping::infer_stored`]), with the trailing solves behind them so that
/// [`Mapping::replace_inferred`] can reuse them.
#[derive(Clone, Debug)]
pub struct StoredInference {
    /// Index of the stored environment.
    pub index: usize,
    /// Posterior means (Eq. 6), one per weight.
    pub mean: Vec<f64>,
    /// Posterior variances (Eq. 7), one per weight.
    pub var: Vec<f64>,
    /// Per weight, `L^-1 e_index` from row `index` on.
    u: Vec<Vec<f64>>,
    /// Number of stored environments and the stamp of the last row when made.
    len: usize,
    stamp: u64,
}

impl Mapping {
    /// Exact posterior mean (Eq. 6) and variance (Eq. 7) of every weight at
    /// the stored environment `index`, from one forward substitution over the
    /// trailing rows per weight (docs/math.md, "GP mapping"); parallel
    /// across weights, bit-identical for any number of threads. Agrees with
    /// [`Mapping::query`] at that environment up to rounding.
    pub fn infer_stored(&self, index: usize) -> Result<StoredInference> {
        let m = self.len();
        if index >= m {
            return Err(Error::invalid(
                "index",
                format!("environment {index} does not exist (the mapping holds {m})"),
            ));
        }
        let jit = self.jitter();
        let parts: Vec<(f64, f64, Vec<f64>)> = self
            .gps
            .par_iter()
            .enumerate()
            .map(|(n, gp)| {
                let u = gp.l.forward_unit(index);
                let (mu, s2) = (self.prior_mean[n], self.prior_var[n]);
                let c = self.vars[index][n] + jit;
                let mut ab = 0.0;
                let mut uu = 0.0;
                for ((ui, fy), f1) in u.iter().zip(&gp.fy[index..]).zip(&gp.f1[index..]) {
                    ab += ui * (fy - mu * f1);
                    uu += ui * ui;
                }
                let mean = self.means[index][n] - c * ab;
                let var = (s2 + c - c * c * uu).max(0.0);
                (mean, var, u)
            })
            .collect();
        let mut inf = StoredInference {
            index,
            mean: Vec::with_capacity(self.weights),
            var: Vec::with_capacity(self.weights),
            u: Vec::with_capacity(self.weights),
            len: m,
            stamp: self.row_stamp[m - 1],
        };
        for (mean, var, u) in parts {
            inf.mean.push(mean);
            inf.var.push(var);
            inf.u.push(u);
        }
        Ok(inf)
    }

    /// Replace the weight means and variances stored for environment
    /// `index` (the environment itself is kept), without refactorizing: see
    /// docs/math.md, "GP mapping". Errors leave the mapping unchanged.
    pub fn replace(&mut self, index: usize, mean: Vec<f64>, var: Vec<f64>) -> Result<()> {
        let inf = self.infer_stored(index)?;
        self.replace_inferred(inf, mean, var)
    }

    /// [`Mapping::replace`] reusing the trailing solves of an inference made
    /// on the current state of this mapping (else they are recomputed).
    pub fn replace_inferred(
        &mut self,
        inf: StoredInference,
        mean: Vec<f64>,
        mut var: Vec<f64>,
    ) -> Result<()> {
        let w = self.weights;
        check_rows("mean", std::slice::from_ref(&mean), w, "one per weight")?;
        check_rows("var", std::slice::from_ref(&var), w, "one per weight")
            .and_then(|_| check_vars(std::slice::from_ref(&var)))
            .map_err(|e| match e {
                Error::Invalid { message, .. } => Error::invalid("var", message),
                other => other,
            })?;
        floor_vars(std::slice::from_mut(&mut var), self.config.var_floor);
        let q = inf.index;
        let m = self.len();
        let inf = if q < m && inf.len == m && inf.stamp == self.row_stamp[m - 1] {
            inf
        } else {
            self.infer_stored(q)?
        };
        let jit = self.jitter();
        let old_mean = self.means[q].clone();
        let old_var = self.vars[q].clone();
        // The new diagonal of every row from q on, for the pivot check.
        let vars = &self.vars;
        let ok: Vec<bool> = self
            .gps
            .par_iter_mut()
            .zip(inf.u.into_par_iter())
            .enumerate()
            .map(|(n, (gp, u))| {
                let delta = var[n] - old_var[n];
                let dy = mean[n] - old_mean[n];
                let fac = if delta != 0.0 {
                    let s = delta.abs().sqrt();
                    let v: Vec<f64> = u.iter().map(|x| x * s).collect();
                    match Rank1Factor::new(q, v, delta.signum()) {
                        Some(f) => Some(f),
                        None => return false,
                    }
                } else {
                    None
                };
                // L^-1 y' = L^-1 y + dy L^-1 e_q.
                for (fy, ui) in gp.fy[q..].iter_mut().zip(&u) {
                    *fy += dy * ui;
                }
                if let Some(f) = fac {
                    gp.l.multiply_rank1(&f);
                    f.solve(&mut gp.fy);
                    f.solve(&mut gp.f1);
                    for (i, row_vars) in vars.iter().enumerate().skip(q) {
                        let a = 1.0 + if i == q { var[n] } else { row_vars[n] } + jit;
                        let d = gp.l.diag(i);
                        if !pivot_ok(d * d, a) {
                            return false;
                        }
                    }
                }
                true
            })
            .collect();
        if ok.iter().any(|o| !o) {
            // Refactor from the data with the next jitter level.
            let mut means = self.means.clone();
            let mut vars = self.vars.clone();
            means[q] = mean;
            vars[q] = var;
            match Self::build(
                self.config,
                self.envs.clone(),
                means,
                vars,
                self.jitter_level + 1,
            ) {
                Ok(fresh) => {
                    *self = fresh;
                    return Ok(());
                }
                Err(e) => {
                    // Some factors were already rewritten: restore the old state.
                    *self = Self::build(
                        self.config,
                        self.envs.clone(),
                        self.means.clone(),
                        self.vars.clone(),
                        self.jitter_level,
                    )?;
                    return Err(e);
                }
            }
        }
        self.means[q] = mean;
        self.vars[q] = var;
        self.prior_mean = column_means(&self.means, w);
        self.prior_var = column_means(&self.vars, w);
        for s in &mut self.row_stamp[q..] {
            *s = next_generation();
        }
        self.invalidate();
        Ok(())
    }
}

impl Mapping {
    /// Remove stored environment `index` (its environment, mean and
    /// variance) without refactorizing (docs/math.md, "GP mapping"). The
    /// entries after it move up by one. Errors if `index` does not exist or
    /// it is the only entry (a mapping holds at least one environment).
    pub fn remove(&mut self, index: usize) -> Result<()> {
        let m = self.len();
        if index >= m {
            return Err(Error::invalid(
                "index",
                format!("environment {index} does not exist (the mapping holds {m})"),
            ));
        }
        if m == 1 {
            return Err(Error::invalid(
                "index",
                "cannot remove the only environment of a mapping",
            ));
        }
        let q = index;
        self.gps.par_iter_mut().for_each(|gp| {
            let mut v = gp.l.remove_row(q);
            let fy_q = gp.fy.remove(q);
            let f1_q = gp.f1.remove(q);
            if v.is_empty() {
                return;
            }
            gp.l.forward_trailing(q, &mut v);
            for ((fy, f1), vi) in gp.fy[q..].iter_mut().zip(&mut gp.f1[q..]).zip(&v) {
                *fy += fy_q * vi;
                *f1 += f1_q * vi;
            }
            let f = Rank1Factor::new(q, v, 1.0).expect("a rank-one update stays positive definite");
            gp.l.multiply_rank1(&f);
            f.solve(&mut gp.fy);
            f.solve(&mut gp.f1);
        });
        let e = self.env_dim;
        self.envs.remove(q);
        self.means.remove(q);
        self.vars.remove(q);
        self.env_flat.drain(q * e..(q + 1) * e);
        self.row_stamp.remove(q);
        for s in &mut self.row_stamp[q..] {
            *s = next_generation();
        }
        self.prior_mean = column_means(&self.means, self.weights);
        self.prior_var = column_means(&self.vars, self.weights);
        self.invalidate();
        Ok(())
    }
}
