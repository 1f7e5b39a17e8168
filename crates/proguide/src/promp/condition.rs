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
        let d_ = self.dofs;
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
        let default_sy: Vec<f64> = (0..d_ * d_)
            .map(|k| if k / d_ == k % d_ { 1e-6 } else { 0.0 })
            .collect();
        let sy = sigma_y.unwrap_or(&default_sy);
        if sy.len() != d_ * d_ {
            return Err(Error::invalid(
                "var",
                "observation covariance has the wrong size",
            ));
        }
        check_finite("var", sy)?;
        let sigma = self.weights.full_cov();
        let mu = &self.weights.mean;
        let psi = self.psi(z);
        // S Psi: W x D
        let mut sp = vec![0.0; w * d_];
        for i in 0..w {
            for k in 0..d_ {
                sp[i * d_ + k] = (0..w).map(|j| sigma[i * w + j] * psi[j * d_ + k]).sum();
            }
        }
        // G = Sigma_y + Psi^T S Psi: D x D
        let mut g = sy.to_vec();
        for a in 0..d_ {
            for b in 0..d_ {
                g[a * d_ + b] += (0..w)
                    .map(|i| psi[i * d_ + a] * sp[i * d_ + b])
                    .sum::<f64>();
            }
        }
        linalg::symmetrize(&mut g, d_);
        // L^T = G^-1 (S Psi)^T : D x W
        let mut spt = vec![0.0; d_ * w];
        for i in 0..w {
            for k in 0..d_ {
                spt[k * w + i] = sp[i * d_ + k];
            }
        }
        let lt = linalg::spd_solve(&g, d_, &spt, w, "conditioning (Sigma_y + Psi^T Sigma Psi)")
            .map_err(|_| {
                Error::invalid(
                    "var",
                    "Sigma_y + Psi^T Sigma Psi is not positive definite; use a positive observation variance",
                )
            })?;
        // residual r = y - Psi^T mu
        let r: Vec<f64> = (0..d_)
            .map(|k| y[k] - (0..w).map(|i| psi[i * d_ + k] * mu[i]).sum::<f64>())
            .collect();
        let new_mu: Vec<f64> = (0..w)
            .map(|i| mu[i] + (0..d_).map(|k| lt[k * w + i] * r[k]).sum::<f64>())
            .collect();
        // Sigma' = Sigma - L (S Psi)^T = Sigma - L^T^T spt
        let mut new_cov = sigma.clone();
        for i in 0..w {
            for j in 0..w {
                new_cov[i * w + j] -= (0..d_).map(|k| lt[k * w + i] * spt[k * w + j]).sum::<f64>();
            }
        }
        linalg::symmetrize(&mut new_cov, w);
        let mut out = self.clone();
        out.weights = Gaussian::new(new_mu, Covariance::Full(new_cov))?;
        Ok(out)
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
