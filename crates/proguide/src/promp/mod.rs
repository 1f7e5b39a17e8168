//! Probabilistic Movement Primitives (docs/math.md; paper §3.1 and §4).
//!
//! A [`ProMp`] is a [`Basis`] plus a Gaussian over the weight vector, in
//! DoF-major order (all `N` weights of DoF 0, then DoF 1, ...). The trajectory
//! for weights `w` is `tau_d(t) = sum_n Phi[t, n] w[d N + n]`.

use crate::basis::{phase, Basis};
use crate::error::{check_finite, Error, Result};
use crate::gaussian::{Covariance, Gaussian};
use crate::linalg;
use std::sync::Arc;

mod condition;
mod demo;
mod fit;
mod params;

pub use self::demo::*;
pub use self::fit::*;

/// A trajectory distribution: basis, number of steps, DoFs and a weight Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub struct ProMp {
    // The fields are private to the crate: `new` and `with_weights` check that the basis, the
    // number of steps, the DoF names and the weight Gaussian agree, and every method relies on it.
    // The basis and the names are shared (never changed once built): a conditioned or
    // re-weighted ProMP refers to its parent's instead of copying them.
    pub(crate) basis: Arc<Basis>,
    pub(crate) steps: usize,
    pub(crate) dofs: usize,
    pub(crate) dof_names: Arc<Vec<String>>,
    pub(crate) weights: Gaussian,
}

/// Default DoF names `x0, x1, ...`.
pub fn default_dof_names(d: usize) -> Vec<String> {
    (0..d).map(|i| format!("x{i}")).collect()
}

impl ProMp {
    /// Build and validate a ProMP.
    pub fn new(
        basis: Basis,
        steps: usize,
        dof_names: Vec<String>,
        weights: Gaussian,
    ) -> Result<Self> {
        let p = ProMp {
            basis: Arc::new(basis),
            steps,
            dofs: dof_names.len(),
            dof_names: Arc::new(dof_names),
            weights,
        };
        p.validate()?;
        Ok(p)
    }

    /// The basis (shared by all DoFs).
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// Number of time steps `T`.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Number of DoFs `D`.
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// DoF names (default `x0`, `x1`, ...).
    pub fn dof_names(&self) -> &[String] {
        &self.dof_names
    }

    /// The Gaussian over the `D N` weights (DoF-major), eq. (1)'s `p(w) = N(mu_w, Sigma_w)`.
    pub fn weights(&self) -> &Gaussian {
        &self.weights
    }

    /// The same basis, steps and DoFs with another weight Gaussian, checked like [`ProMp::new`].
    pub fn with_weights(&self, weights: Gaussian) -> Result<ProMp> {
        let p = self.sharing(weights);
        // The basis's design over `steps` was checked when `self` was built.
        p.validate_fields()?;
        Ok(p)
    }

    /// This ProMP's basis, steps and names (shared, not copied) with
    /// `weights`, unchecked: for weights the caller built to fit them.
    pub(crate) fn sharing(&self, weights: Gaussian) -> ProMp {
        ProMp {
            basis: Arc::clone(&self.basis),
            steps: self.steps,
            dofs: self.dofs,
            dof_names: Arc::clone(&self.dof_names),
            weights,
        }
    }

    /// Take the ProMP apart: basis, steps, DoF names and weight Gaussian.
    pub fn into_parts(self) -> (Basis, usize, Vec<String>, Gaussian) {
        (
            Arc::unwrap_or_clone(self.basis),
            self.steps,
            Arc::unwrap_or_clone(self.dof_names),
            self.weights,
        )
    }

    /// Check shapes (within [`crate::limits`]) and values.
    pub fn validate(&self) -> Result<()> {
        self.validate_fields()?;
        self.basis.check_design(self.steps)
    }

    /// [`ProMp::validate`] without the design check (for a basis whose
    /// design over `steps` was checked already).
    fn validate_fields(&self) -> Result<()> {
        crate::limits::check_promp_shape(
            self.dofs,
            self.basis.n,
            self.steps,
            matches!(self.weights.cov, Covariance::Full(_)),
        )?;
        self.basis.validate()?;
        if self.dofs == 0 {
            return Err(Error::invalid("dofs", "must be at least 1"));
        }
        if self.dof_names.len() != self.dofs {
            return Err(Error::invalid(
                "dof_names",
                format!("expected {} names, got {}", self.dofs, self.dof_names.len()),
            ));
        }
        if self.steps < 2 {
            return Err(Error::invalid(
                "steps",
                format!("need at least 2 time steps, got {}", self.steps),
            ));
        }
        let w = self.dofs * self.basis.n;
        if self.weights.dim() != w {
            return Err(Error::invalid(
                "mean",
                format!(
                    "expected {w} weights (dofs {} x basis {}), got {}",
                    self.dofs,
                    self.basis.n,
                    self.weights.dim()
                ),
            ));
        }
        self.weights.validate()
    }

    /// Number of weights `D N`.
    pub fn num_weights(&self) -> usize {
        self.dofs * self.basis.n
    }

    /// The `T x N` design matrix.
    pub fn design(&self) -> Vec<f64> {
        self.basis.design(self.steps)
    }

    /// Trajectory (row-major `T x D`) for a weight vector.
    #[track_caller]
    pub fn trajectory(&self, w: &[f64]) -> Vec<f64> {
        assert_eq!(
            w.len(),
            self.num_weights(),
            "weight vector has the wrong length"
        );
        trajectory_from_design(&self.design(), self.steps, self.basis.n, self.dofs, w)
    }

    /// Mean trajectory (row-major `T x D`).
    pub fn mean_trajectory(&self) -> Vec<f64> {
        self.trajectory(&self.weights.mean)
    }

    /// The mean at phase `z` (clamped to `[0, 1]`), one value per DoF:
    /// `sum_n phi_n(z) mu_{d N + n}`.
    pub fn mean_trajectory_at(&self, z: f64) -> Vec<f64> {
        let a = self.basis.activations(z.clamp(0.0, 1.0));
        let n = self.basis.n;
        (0..self.dofs)
            .map(|d| {
                a.iter()
                    .zip(&self.weights.mean[d * n..(d + 1) * n])
                    .map(|(x, w)| x * w)
                    .sum()
            })
            .collect()
    }

    /// Per-step standard deviation of each DoF (row-major `T x D`), from the full covariance:
    /// `sd_d(t) = sqrt(phi_t^T Sigma_dd phi_t)`.
    pub fn std_trajectory(&self) -> Vec<f64> {
        let n = self.basis.n;
        let w = self.num_weights();
        let cov = self.weights.full_cov();
        let phi = self.design();
        let mut out = vec![0.0; self.steps * self.dofs];
        for t in 0..self.steps {
            let p = &phi[t * n..(t + 1) * n];
            for d in 0..self.dofs {
                let mut v = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        v += p[i] * cov[(d * n + i) * w + d * n + j] * p[j];
                    }
                }
                out[t * self.dofs + d] = v.max(0.0).sqrt();
            }
        }
        out
    }

    /// Full trajectory covariance `Psi Sigma_w Psi^T` (`T D x T D`, row-major,
    /// index `t * D + d`).
    pub fn trajectory_covariance(&self) -> Vec<f64> {
        let n = self.basis.n;
        let (t_, d_) = (self.steps, self.dofs);
        let w = self.num_weights();
        let cov = self.weights.full_cov();
        let phi = self.design();
        // B = Psi Sigma (TD x W), then B Psi^T.
        let mut b = vec![0.0; t_ * d_ * w];
        for t in 0..t_ {
            for d in 0..d_ {
                let row = (t * d_ + d) * w;
                for j in 0..w {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += phi[t * n + i] * cov[(d * n + i) * w + j];
                    }
                    b[row + j] = s;
                }
            }
        }
        let dim = t_ * d_;
        let mut out = vec![0.0; dim * dim];
        for r in 0..dim {
            for t in 0..t_ {
                for d in 0..d_ {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += b[r * w + d * n + i] * phi[t * n + i];
                    }
                    out[r * dim + t * d_ + d] = s;
                }
            }
        }
        linalg::symmetrize(&mut out, dim);
        out
    }

    /// Velocity `d tau / d z` per unit phase (row-major `T x D`) from the basis
    /// derivatives. Divide by the movement duration for velocity per second;
    /// multiply by `1 / (T - 1)` for displacement per step.
    pub fn velocity(&self, w: &[f64]) -> Vec<f64> {
        let n = self.basis.n;
        let mut out = vec![0.0; self.steps * self.dofs];
        for t in 0..self.steps {
            let dphi = self.basis.derivatives(phase(t, self.steps));
            for d in 0..self.dofs {
                out[t * self.dofs + d] = (0..n).map(|i| dphi[i] * w[d * n + i]).sum();
            }
        }
        out
    }

    /// Velocity per second (row-major `T x D`): [`ProMp::velocity`] divided by
    /// the movement's `duration` in seconds (the phase runs from 0 to 1 in
    /// that time, so `d tau / d t = (d tau / d z) / duration`).
    pub fn velocity_per_second(&self, w: &[f64], duration: f64) -> Result<Vec<f64>> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(
                "duration",
                format!("must be a positive number of seconds, got {duration}"),
            ));
        }
        if w.len() != self.num_weights() {
            return Err(Error::invalid(
                "weights",
                format!("expected {} weights, got {}", self.num_weights(), w.len()),
            ));
        }
        let mut v = self.velocity(w);
        for x in v.iter_mut() {
            *x /= duration;
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(
                "velocity",
                format!("value at step {} is not finite", i / self.dofs),
            ));
        }
        Ok(v)
    }

    /// Draw `k` weight vectors (row-major `k x D N`).
    pub fn sample_weights<R: rand::Rng + ?Sized>(&self, k: usize, rng: &mut R) -> Result<Vec<f64>> {
        self.weights.sample(k, rng)
    }

    /// Draw `k` trajectories (each row-major `T x D`).
    pub fn sample_trajectories<R: rand::Rng + ?Sized>(
        &self,
        k: usize,
        rng: &mut R,
    ) -> Result<Vec<Vec<f64>>> {
        let w = self.sample_weights(k, rng)?;
        let phi = self.design();
        let nw = self.num_weights();
        Ok(w.chunks(nw)
            .map(|wi| trajectory_from_design(&phi, self.steps, self.basis.n, self.dofs, wi))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_demo(a: f64, n: usize) -> Demo {
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64;
                vec![s, a * s * s]
            })
            .collect();
        Demo::from_rows(&rows).unwrap()
    }

    #[test]
    fn resample_interpolates_over_index() {
        let d = Demo::from_rows(&[vec![0.0], vec![1.0], vec![4.0]]).unwrap();
        let r = d.resample(5).unwrap();
        assert_eq!(r, vec![0.0, 0.5, 1.0, 2.5, 4.0]);
        assert!(Demo::from_rows(&[vec![1.0]]).unwrap().resample(5).is_err());
    }

    #[test]
    fn fit_mean_and_mle_covariance() {
        let demos: Vec<Demo> = [0.5, 1.0, 1.5].iter().map(|&a| line_demo(a, 150)).collect();
        let cfg = FitConfig::default();
        let p = ProMp::fit(&demos, None, &cfg).unwrap();
        let (_, ws) = fit_weights(&demos, &cfg).unwrap();
        // MLE covariance uses divisor M = 3.
        let w0 = p.num_weights();
        let i = 15; // a weight of DoF 1
        let m: f64 = ws.iter().map(|w| w[i]).sum::<f64>() / 3.0;
        let v: f64 = ws.iter().map(|w| (w[i] - m).powi(2)).sum::<f64>() / 3.0;
        assert!((p.weights.mean[i] - m).abs() < 1e-12);
        assert!((p.weights.full_cov()[i * w0 + i] - v).abs() < 1e-12);
        // The mean trajectory reproduces the mean demonstration (a = 1), up to the
        // normalized basis' representation error: about 1 % of the range at the
        // ends (the normalized Gaussians flatten there), far less inside.
        let mt = p.mean_trajectory();
        for (t, tol) in [(0, 2e-2), (30, 2e-3), (50, 2e-3), (70, 2e-3), (99, 2e-2)] {
            let s = t as f64 / 99.0;
            assert!((mt[t * 2] - s).abs() < tol, "x at {t}: {}", mt[t * 2]);
            assert!(
                (mt[t * 2 + 1] - s * s).abs() < tol,
                "y at {t}: {}",
                mt[t * 2 + 1]
            );
        }
    }

    /// The weights as the fitter computed them before the one-pass sums:
    /// the full Gram loop, the `N x T` projector and one `Iterator::sum`
    /// per weight. The reference the current fitter must equal.
    fn weights_before(cfg: &FitConfig, demo: &Demo) -> Vec<f64> {
        let basis = Basis::new(cfg.basis, cfg.width).unwrap();
        let (n, steps) = (basis.n, cfg.steps);
        let phi = basis.design(steps);
        let mut gram = vec![0.0; n * n];
        for t in 0..steps {
            let row = &phi[t * n..(t + 1) * n];
            for i in 0..n {
                for j in 0..n {
                    gram[i * n + j] += row[i] * row[j];
                }
            }
        }
        for i in 0..n {
            gram[i * n + i] += cfg.ridge;
        }
        let mut phit = vec![0.0; n * steps];
        for t in 0..steps {
            for i in 0..n {
                phit[i * steps + t] = phi[t * n + i];
            }
        }
        let proj = linalg::spd_solve(&gram, n, &phit, steps, "test").unwrap();
        // The resampling over the index phase as it was computed per step.
        assert_eq!(cfg.phase, PhaseRule::Index);
        let (len, d) = (demo.len(), demo.dofs);
        let mut y = vec![0.0; steps * d];
        for t in 0..steps {
            let u = phase(t, steps) * (len - 1) as f64;
            let i0 = (u.floor() as usize).min(len - 2);
            let a = u - i0 as f64;
            for k in 0..d {
                let p0 = demo.points[i0 * d + k];
                let p1 = demo.points[(i0 + 1) * d + k];
                y[t * d + k] = p0 + a * (p1 - p0);
            }
        }
        let mut w = vec![0.0; d * n];
        for k in 0..d {
            for i in 0..n {
                let row = &proj[i * steps..(i + 1) * steps];
                w[k * n + i] = (0..steps).map(|t| row[t] * y[t * d + k]).sum();
            }
        }
        w
    }

    #[test]
    fn one_pass_weights_equal_the_per_weight_sums() {
        // Demonstrations of several lengths and DoFs, resampled to more and
        // to fewer steps than they have, with the default and a narrow basis.
        let wavy = |len: usize, d: usize, m: usize| {
            let rows: Vec<Vec<f64>> = (0..len)
                .map(|t| {
                    let z = t as f64 / (len - 1) as f64;
                    (0..d)
                        .map(|k| {
                            (4.0 * z + 0.9 * m as f64 + k as f64).sin() * 3.0 - 1e-3 * k as f64
                        })
                        .collect()
                })
                .collect();
            Demo::from_rows(&rows).unwrap()
        };
        let mut checked = 0;
        for &(d, lens, basis, width, steps) in &[
            (
                2usize,
                &[1000usize, 1000, 1000][..],
                10usize,
                None,
                1000usize,
            ),
            (1, &[37, 80][..], 5, None, 100),
            (3, &[250, 120, 333][..], 12, Some(0.01), 64),
        ] {
            let demos: Vec<Demo> = lens
                .iter()
                .enumerate()
                .map(|(m, &len)| wavy(len, d, m))
                .collect();
            let cfg = FitConfig {
                basis,
                width,
                ridge: 1e-6,
                steps,
                phase: PhaseRule::Index,
            };
            let (_, ws) = fit_weights(&demos, &cfg).unwrap();
            let before: Vec<Vec<f64>> = demos.iter().map(|x| weights_before(&cfg, x)).collect();
            // `==` per value: the same numbers.
            assert_eq!(ws, before, "d {d} basis {basis} steps {steps}");
            assert!(ws.iter().flatten().any(|v| v.abs() > 0.1));
            let p = ProMp::fit(&demos, None, &cfg).unwrap();
            let (mean, cov) = mean_and_covariance(&before);
            assert_eq!(
                p.weights,
                Gaussian::new(mean, Covariance::Full(cov)).unwrap()
            );
            checked += 1;
        }
        assert_eq!(checked, 3);
    }

    #[test]
    fn conditioning_passes_through_point() {
        let demos: Vec<Demo> = [0.2, 0.7, 1.0, 1.4, 2.0]
            .iter()
            .map(|&a| line_demo(a, 120))
            .collect();
        let p = ProMp::fit(&demos, None, &FitConfig::default()).unwrap();
        let c = p.condition(0.5, &[0.5, 0.6], None).unwrap();
        let pos: Vec<f64> = {
            let a = c.basis.activations(0.5);
            let n = c.basis.n;
            (0..2)
                .map(|d| (0..n).map(|i| a[i] * c.weights.mean[d * n + i]).sum())
                .collect()
        };
        assert!((pos[1] - 0.6).abs() < 1e-3, "y at z=0.5: {}", pos[1]);
        assert!(p.condition(1.5, &[0.0, 0.0], None).is_err());
        assert!(p.condition(0.5, &[0.0], None).is_err());
    }

    #[test]
    fn std_matches_trajectory_covariance_diagonal() {
        let demos: Vec<Demo> = [0.2, 0.7, 1.3].iter().map(|&a| line_demo(a, 50)).collect();
        let cfg = FitConfig {
            steps: 20,
            basis: 5,
            ..FitConfig::default()
        };
        let p = ProMp::fit(&demos, None, &cfg).unwrap();
        let sd = p.std_trajectory();
        let c = p.trajectory_covariance();
        let dim = 40;
        for k in 0..dim {
            assert!((sd[k].powi(2) - c[k * dim + k]).abs() < 1e-12);
        }
    }

    #[test]
    fn velocity_matches_finite_differences_of_mean() {
        let demos: Vec<Demo> = [0.5, 1.0].iter().map(|&a| line_demo(a, 80)).collect();
        let p = ProMp::fit(&demos, None, &FitConfig::default()).unwrap();
        let v = p.velocity(&p.weights.mean);
        let m = p.mean_trajectory();
        let dz = 1.0 / 99.0;
        for t in 10..90 {
            for d in 0..2 {
                let fd = (m[(t + 1) * 2 + d] - m[(t - 1) * 2 + d]) / (2.0 * dz);
                assert!(
                    (fd - v[t * 2 + d]).abs() < 1e-2 * (1.0 + fd.abs()),
                    "t={t} d={d}"
                );
            }
        }
    }

    #[test]
    fn fit_rejects_bad_demonstrations() {
        let cfg = FitConfig::default();
        assert!(ProMp::fit(&[], None, &cfg).is_err());
        let ragged = vec![
            line_demo(1.0, 10),
            Demo::from_rows(&[vec![0.0], vec![1.0]]).unwrap(),
        ];
        let e = ProMp::fit(&ragged, None, &cfg).unwrap_err().to_string();
        assert!(e.contains("demo 1"), "{e}");
        let nan = Demo::from_rows(&[vec![0.0, f64::NAN], vec![1.0, 1.0]]).unwrap();
        assert!(ProMp::fit(&[nan], None, &cfg).is_err());
        let bad_basis = FitConfig {
            basis: 1,
            ..cfg.clone()
        };
        assert!(ProMp::fit(&[line_demo(1.0, 10)], None, &bad_basis).is_err());
        // One demonstration: zero covariance, allowed.
        let one = ProMp::fit(&[line_demo(1.0, 10)], None, &cfg).unwrap();
        assert!(one.weights.full_cov().iter().all(|&c| c == 0.0));
    }
}
