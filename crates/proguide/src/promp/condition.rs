//! Conditioning a ProMP on via points (Paraschos et al.; docs/math.md).

use super::*;

impl ProMp {
    /// Condition on a via point (Paraschos et al.; docs/math.md): the trajectory
    /// passes through `y` (length `D`) at phase `z` with observation covariance
    /// `sigma_y` (row-major `D x D`; `None` = `1e-6 I`).
    ///
    /// `L = Sigma Psi (Sigma_y + Psi^T Sigma Psi)^-1`, `mu' = mu + L (y - Psi^T mu)`,
    /// `Sigma' = Sigma - L Psi^T Sigma`. The `D x D` system is solved by Cholesky.
    pub fn condition(&self, z: f64, y: &[f64], sigma_y: Option<&[f64]>) -> Result<ProMp> {
        // Only the weights change: the basis and the names are shared, the
        // old weights are never cloned.
        Ok(self.sharing(self.conditioned_weights(z, y, sigma_y)?))
    }

    /// The weight distribution of [`ProMp::condition`] (the same numbers,
    /// bit for bit), without building a ProMp.
    ///
    /// `Psi` (`D N x D`) is block-diagonal: column `k` holds the activations
    /// in DoF `k`'s block and zeros elsewhere, so the products with it run
    /// over that block only. The skipped terms are exact zeros, so every
    /// sum is the dense one's (up to the sign of an exactly zero result).
    pub fn conditioned_weights(
        &self,
        z: f64,
        y: &[f64],
        sigma_y: Option<&[f64]>,
    ) -> Result<Gaussian> {
        let d_ = self.dofs;
        let n = self.basis.n;
        let w = self.num_weights();
        if !(z.is_finite() && (0.0..=1.0).contains(&z)) {
            return Err(Error::invalid(
                "phase",
                format!("must be in [0, 1], got {z}"),
            ));
        }
        if y.len() != d_ {
            return Err(Error::invalid(
                "point",
                format!("expected {d_} coordinates (one per DoF), got {}", y.len()),
            ));
        }
        check_finite("point", y)?;
        if let Some(sy) = sigma_y {
            if sy.len() != d_ * d_ {
                return Err(Error::invalid(
                    "var",
                    "observation covariance has the wrong size",
                ));
            }
            check_finite("var", sy)?;
        }
        let sigma: std::borrow::Cow<'_, [f64]> = match &self.weights.cov {
            Covariance::Full(c) => std::borrow::Cow::Borrowed(c),
            Covariance::Diag(_) => std::borrow::Cow::Owned(self.weights.full_cov()),
        };
        let mu = &self.weights.mean;
        // Scratch (on the stack for small ProMPs): the activations, S Psi
        // in two layouts and a copy the solve overwrites, G and its factor,
        // the residual, one row of the covariance update.
        //
        // Every sum below adds its terms in the order of the plain loops
        // (`Iterator::sum`, which starts from -0.0), so the numbers are the
        // same bit for bit; independent sums are only run side by side (or in
        // SIMD lanes) instead of one after the other.
        let len = n + 3 * w * d_ + 2 * d_ * d_ + d_ + w;
        with_scratch(len, |buf| {
            let (a, rest) = buf.split_at_mut(n);
            let (sp, rest) = rest.split_at_mut(w * d_);
            let (spt, rest) = rest.split_at_mut(w * d_);
            let (lt, rest) = rest.split_at_mut(w * d_);
            let (g, rest) = rest.split_at_mut(d_ * d_);
            let (factor, rest) = rest.split_at_mut(d_ * d_);
            let (r, acc) = rest.split_at_mut(d_);
            self.basis.activations_into(z, a);
            // G = Sigma_y + Psi^T S Psi: D x D, starting from Sigma_y.
            match sigma_y {
                Some(sy) => g.copy_from_slice(sy),
                None => {
                    for (k, v) in g.iter_mut().enumerate() {
                        *v = if k / d_ == k % d_ { 1e-6 } else { 0.0 };
                    }
                }
            }
            // S Psi: W x D (row-major, entry (i, k) at i D + k): row i, column
            // k = Sigma's row i over block k times a. Eight entries at a time.
            let mut start = 0;
            while start < w * d_ {
                let m = (w * d_ - start).min(8);
                let mut base = [0usize; 8];
                for (c, b) in base[..m].iter_mut().enumerate() {
                    let (i, k) = ((start + c) / d_, (start + c) % d_);
                    *b = i * w + k * n;
                }
                let mut s8 = [-0.0f64; 8];
                for (j, p) in a.iter().enumerate() {
                    for c in 0..m {
                        s8[c] += sigma[base[c] + j] * p;
                    }
                }
                sp[start..start + m].copy_from_slice(&s8[..m]);
                start += m;
            }
            for i in 0..w {
                for k in 0..d_ {
                    spt[k * w + i] = sp[i * d_ + k];
                }
            }
            for ka in 0..d_ {
                for kb in 0..d_ {
                    g[ka * d_ + kb] += a
                        .iter()
                        .zip(&spt[kb * w + ka * n..kb * w + (ka + 1) * n])
                        .map(|(p, s)| p * s)
                        .sum::<f64>();
                }
            }
            linalg::symmetrize(g, d_);
            // L^T = G^-1 (S Psi)^T : D x W, solved in place over a copy of
            // S Psi (which is (S Psi)^T column-major) and left in its layout:
            // entry (k, i) at i D + k.
            lt.copy_from_slice(sp);
            linalg::spd_solve_in_place(
                g,
                d_,
                factor,
                lt,
                w,
                "conditioning (Sigma_y + Psi^T Sigma Psi)",
            )
            .map_err(|_| {
                Error::invalid(
                    "var",
                    "Sigma_y + Psi^T Sigma Psi is not positive definite; use a positive observation variance",
                )
            })?;
            // residual r = y - Psi^T mu
            for (k, rk) in r.iter_mut().enumerate() {
                *rk = y[k]
                    - a.iter()
                        .zip(&mu[k * n..(k + 1) * n])
                        .map(|(p, m)| p * m)
                        .sum::<f64>();
            }
            let new_mu: Vec<f64> = (0..w)
                .map(|i| {
                    mu[i]
                        + lt[i * d_..(i + 1) * d_]
                            .iter()
                            .zip(&*r)
                            .map(|(l, r)| l * r)
                            .sum::<f64>()
                })
                .collect();
            // Sigma' = Sigma - L (S Psi)^T, a row at a time: acc_j =
            // sum_k L^T_ki (S Psi)^T_kj for all j together.
            let mut new_cov = Vec::with_capacity(w * w);
            match d_ {
                1 => cov_update::<1>(&sigma, lt, spt, w, &mut new_cov),
                2 => cov_update::<2>(&sigma, lt, spt, w, &mut new_cov),
                3 => cov_update::<3>(&sigma, lt, spt, w, &mut new_cov),
                _ => {
                    for i in 0..w {
                        acc.fill(-0.0);
                        for (k, l) in lt[i * d_..(i + 1) * d_].iter().enumerate() {
                            for (x, s) in acc.iter_mut().zip(&spt[k * w..(k + 1) * w]) {
                                *x += l * s;
                            }
                        }
                        new_cov.extend(
                            sigma[i * w..(i + 1) * w]
                                .iter()
                                .zip(&*acc)
                                .map(|(s, x)| s - x),
                        );
                    }
                }
            }
            linalg::symmetrize(&mut new_cov, w);
            Gaussian::new(new_mu, Covariance::Full(new_cov))
        })
    }

    /// Condition on several via points in sequence.
    pub fn condition_many(
        &self,
        points: &[(f64, Vec<f64>)],
        sigma_y: Option<&[f64]>,
    ) -> Result<ProMp> {
        let mut p = self.clone();
        for (z, y) in points {
            p = p.condition(*z, y, sigma_y)?;
        }
        Ok(p)
    }
}

/// `Sigma' = Sigma - L (S Psi)^T` for `D` DoFs known at compile time (the
/// sum over `k` unrolled, the rows' entries in SIMD lanes), appended to
/// `out` row by row: entry `(i, j)` is `Sigma_ij - (-0.0 + L^T_0i (S Psi)^T_0j
/// + L^T_1i (S Psi)^T_1j + ...)`, the general loop's numbers.
fn cov_update<const D: usize>(
    sigma: &[f64],
    lt: &[f64],
    spt: &[f64],
    w: usize,
    out: &mut Vec<f64>,
) {
    let rows: [&[f64]; D] = std::array::from_fn(|k| &spt[k * w..][..w]);
    out.extend_from_slice(&sigma[..w * w]);
    for (i, row) in out.chunks_exact_mut(w).enumerate() {
        let l: [f64; D] = std::array::from_fn(|k| lt[i * D + k]);
        let row = &mut row[..w];
        for j in 0..w {
            let mut x = -0.0;
            for k in 0..D {
                x += l[k] * rows[k][j];
            }
            row[j] -= x;
        }
    }
}

/// Run `f` on `len` zeroed values of scratch: on the stack when they fit
/// (small ProMPs, the common case), on the heap otherwise.
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    const STACK: usize = 256;
    if len <= STACK {
        let mut buf = [0.0; STACK];
        f(&mut buf[..len])
    } else {
        f(&mut vec![0.0; len])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conditioning as it was computed before the block-sparse products
    /// (dense `Psi`, every sum over all `D N` weights): the reference the
    /// current code must equal.
    fn dense(p: &ProMp, z: f64, y: &[f64], sigma_y: Option<&[f64]>) -> Gaussian {
        let d_ = p.dofs;
        let n = p.basis.n;
        let w = p.num_weights();
        let default_sy: Vec<f64> = (0..d_ * d_)
            .map(|k| if k / d_ == k % d_ { 1e-6 } else { 0.0 })
            .collect();
        let sy = sigma_y.unwrap_or(&default_sy);
        let sigma = p.weights.full_cov();
        let mu = &p.weights.mean;
        let a = p.basis.activations(z);
        let mut psi = vec![0.0; d_ * n * d_];
        for d in 0..d_ {
            for i in 0..n {
                psi[(d * n + i) * d_ + d] = a[i];
            }
        }
        let mut sp = vec![0.0; w * d_];
        for i in 0..w {
            for k in 0..d_ {
                sp[i * d_ + k] = (0..w).map(|j| sigma[i * w + j] * psi[j * d_ + k]).sum();
            }
        }
        let mut g = sy.to_vec();
        for a in 0..d_ {
            for b in 0..d_ {
                g[a * d_ + b] += (0..w)
                    .map(|i| psi[i * d_ + a] * sp[i * d_ + b])
                    .sum::<f64>();
            }
        }
        linalg::symmetrize(&mut g, d_);
        let mut spt = vec![0.0; d_ * w];
        for i in 0..w {
            for k in 0..d_ {
                spt[k * w + i] = sp[i * d_ + k];
            }
        }
        let lt = linalg::spd_solve(&g, d_, &spt, w, "test").unwrap();
        let r: Vec<f64> = (0..d_)
            .map(|k| y[k] - (0..w).map(|i| psi[i * d_ + k] * mu[i]).sum::<f64>())
            .collect();
        let new_mu: Vec<f64> = (0..w)
            .map(|i| mu[i] + (0..d_).map(|k| lt[k * w + i] * r[k]).sum::<f64>())
            .collect();
        let mut new_cov = sigma.clone();
        for i in 0..w {
            for j in 0..w {
                new_cov[i * w + j] -= (0..d_).map(|k| lt[k * w + i] * spt[k * w + j]).sum::<f64>();
            }
        }
        linalg::symmetrize(&mut new_cov, w);
        Gaussian::new(new_mu, Covariance::Full(new_cov)).unwrap()
    }

    /// A ProMP with `d` DoFs whose full covariance has correlations within
    /// and across DoFs (a fit to wavy demonstrations), or its diagonal.
    fn promp(d: usize, n: usize, width: Option<f64>, diagonal: bool) -> ProMp {
        let demos: Vec<Demo> = (0..6)
            .map(|m| {
                let rows: Vec<Vec<f64>> = (0..40)
                    .map(|t| {
                        let z = t as f64 / 39.0;
                        (0..d)
                            .map(|k| {
                                (3.0 * z + m as f64 * 0.7 + k as f64).sin() * (1.0 + 0.1 * m as f64)
                                    + 0.3 * k as f64 * z
                            })
                            .collect()
                    })
                    .collect();
                Demo::from_rows(&rows).unwrap()
            })
            .collect();
        let cfg = FitConfig {
            basis: n,
            width,
            ridge: 1e-6,
            steps: 50,
            phase: PhaseRule::Index,
        };
        let mut p = ProMp::fit(&demos, None, &cfg).unwrap();
        if diagonal {
            p.weights = Gaussian::new(
                p.weights.mean.clone(),
                Covariance::Diag(p.weights.variances()),
            )
            .unwrap();
        }
        p
    }

    #[test]
    fn block_sparse_conditioning_equals_the_dense_products() {
        let mut checked = 0;
        for &(d, n, width, diagonal) in &[
            (1, 8, None, false),
            (2, 10, None, false),
            (2, 10, None, true),
            (3, 7, None, false),
            // Narrow basis: most activations at a phase are exactly 0.
            (2, 12, Some(0.004), false),
        ] {
            let p = promp(d, n, width, diagonal);
            for &z in &[0.0, 0.13, 0.5, 0.77, 1.0] {
                let mean = p.mean_trajectory_at(z);
                let y: Vec<f64> = mean
                    .iter()
                    .enumerate()
                    .map(|(k, m)| m + 0.3 - 0.2 * k as f64)
                    .collect();
                let mut sy = vec![0.0; d * d];
                for k in 0..d {
                    sy[k * d + k] = 1e-2 * (1.0 + k as f64);
                    if k + 1 < d {
                        sy[k * d + k + 1] = 2e-3;
                        sy[(k + 1) * d + k] = 2e-3;
                    }
                }
                for s in [None, Some(sy.as_slice())] {
                    let want = dense(&p, z, &y, s);
                    let got = p.condition(z, &y, s).unwrap();
                    // `==` per value: equal numbers (a zero's sign aside).
                    assert_eq!(got.weights, want, "d {d} n {n} z {z} diagonal {diagonal}");
                    assert_eq!(got.basis, p.basis);
                    assert_eq!((got.steps, got.dofs), (p.steps, p.dofs));
                    assert_eq!(got.dof_names, p.dof_names);
                    // Not a trivially unchanged distribution.
                    assert!(got.weights.mean != p.weights.mean);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 50);
    }
}
