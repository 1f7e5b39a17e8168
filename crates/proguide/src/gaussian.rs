//! Multivariate Gaussians over weight vectors, with seeded sampling.

use crate::error::{Error, Result};
use crate::linalg;

/// Covariance of a [`Gaussian`]: full (row-major `d x d`) or diagonal.
#[derive(Debug, Clone, PartialEq)]
pub enum Covariance {
    /// Full symmetric positive semi-definite matrix, row-major.
    Full(Vec<f64>),
    /// Diagonal: the per-dimension variances (PRO's representation, paper §6).
    Diag(Vec<f64>),
}

/// Relative tolerance of the symmetry check of a full covariance: entries `(i, j)` and `(j, i)`
/// may differ by this times the largest absolute entry (rounding in files written elsewhere).
pub const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// Check a full `w x w` row-major covariance given by a user (a file, a Python array): a
/// non-negative diagonal, symmetric within [`SYMMETRY_TOLERANCE`], and positive semi-definite
/// (eigenvalues down to `-1e-12` times the trace count as 0; rank-deficient covariances from few
/// demonstrations are normal). The error is [`Error::Invalid`] naming the entry (`cov[i][j]`) or
/// `cov`.
pub fn check_full_covariance(c: &[f64], w: usize) -> Result<()> {
    if c.len() != w * w {
        return Err(Error::dimension("cov", w * w, c.len(), "entries"));
    }
    crate::error::check_finite("cov", c)?;
    let scale = c.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let tol = SYMMETRY_TOLERANCE * scale;
    for i in 0..w {
        if c[i * w + i] < 0.0 {
            return Err(Error::invalid(
                format!("cov[{i}][{i}]"),
                format!("diagonal entry {} is negative", c[i * w + i]),
            ));
        }
        for j in (i + 1)..w {
            let (a, b) = (c[i * w + j], c[j * w + i]);
            if (a - b).abs() > tol {
                return Err(Error::invalid(
                    format!("cov[{i}][{j}]"),
                    format!(
                        "the matrix is not symmetric: cov[{i}][{j}] = {a} but cov[{j}][{i}] = {b}"
                    ),
                ));
            }
        }
    }
    linalg::psd_sqrt(c, w, "cov")
        .map(|_| ())
        .map_err(|e| match e {
            Error::Numerical(m) => Error::invalid("cov", m.trim_start_matches("cov: ").to_string()),
            other => other,
        })
}

/// A Gaussian `N(mean, cov)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    /// Mean vector.
    pub mean: Vec<f64>,
    /// Covariance.
    pub cov: Covariance,
}

impl Gaussian {
    /// Build and validate (dimensions agree, values finite, variances non-negative).
    pub fn new(mean: Vec<f64>, cov: Covariance) -> Result<Self> {
        let g = Gaussian { mean, cov };
        g.validate()?;
        Ok(g)
    }

    /// Check dimensions and finiteness.
    pub fn validate(&self) -> Result<()> {
        let d = self.mean.len();
        crate::error::check_finite("mean", &self.mean)?;
        match &self.cov {
            Covariance::Full(c) => {
                if c.len() != d * d {
                    return Err(Error::invalid(
                        "cov",
                        format!("expected a {d} x {d} matrix, got {} entries", c.len()),
                    ));
                }
                crate::error::check_finite("cov", c)?;
                for i in 0..d {
                    if c[i * d + i] < 0.0 {
                        return Err(Error::invalid(
                            "cov",
                            format!("diagonal entry {i} is negative ({})", c[i * d + i]),
                        ));
                    }
                }
            }
            Covariance::Diag(v) => {
                if v.len() != d {
                    return Err(Error::dimension("var", d, v.len(), "variances"));
                }
                crate::error::check_finite("var", v)?;
                if let Some(i) = v.iter().position(|&x| x < 0.0) {
                    return Err(Error::invalid(
                        "var",
                        format!("variance {i} is negative ({})", v[i]),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Per-dimension variances (the diagonal).
    pub fn variances(&self) -> Vec<f64> {
        let d = self.dim();
        match &self.cov {
            Covariance::Full(c) => (0..d).map(|i| c[i * d + i]).collect(),
            Covariance::Diag(v) => v.clone(),
        }
    }

    /// Per-dimension **conditional** variances `1 / [Sigma^-1]_ii`: the
    /// variance of dimension `i` given all the others (docs/math.md,
    /// "Full-covariance PRO in the loop"). For a diagonal covariance these are
    /// the variances themselves (returned as they are). For a full one they
    /// are computed from `Sigma + floor I` by Cholesky (`floor > 0` makes a
    /// rank-deficient covariance invertible; a dimension fixed by the others
    /// then gets about `floor`), and are at most the marginal variances.
    pub fn conditional_variances(&self, floor: f64) -> Result<Vec<f64>> {
        let d = self.dim();
        match &self.cov {
            Covariance::Diag(v) => Ok(v.clone()),
            Covariance::Full(c) => {
                let mut a = c.clone();
                for i in 0..d {
                    a[i * d + i] += floor;
                }
                // The identity is the same in either layout, and so is the
                // diagonal of the inverse that overwrites it.
                let mut inv = vec![0.0; d * d];
                for i in 0..d {
                    inv[i * d + i] = 1.0;
                }
                let mut factor = vec![0.0; d * d];
                linalg::spd_solve_in_place(
                    &a,
                    d,
                    &mut factor,
                    &mut inv,
                    d,
                    "conditional variances",
                )?;
                Ok((0..d)
                    .map(|i| (1.0 / inv[i * d + i]).min(c[i * d + i]).max(0.0))
                    .collect())
            }
        }
    }

    /// The covariance as a full row-major matrix.
    pub fn full_cov(&self) -> Vec<f64> {
        let d = self.dim();
        match &self.cov {
            Covariance::Full(c) => c.clone(),
            Covariance::Diag(v) => {
                let mut c = vec![0.0; d * d];
                for i in 0..d {
                    c[i * d + i] = v[i];
                }
                c
            }
        }
    }

    /// Precompute a sampler (a square-root factor of the covariance).
    pub fn sampler(&self) -> Result<Sampler> {
        let d = self.dim();
        let factor = match &self.cov {
            Covariance::Diag(v) => Factor::Diag(v.iter().map(|x| x.max(0.0).sqrt()).collect()),
            Covariance::Full(c) => Factor::Full(linalg::psd_sqrt(c, d, "cov")?),
        };
        Ok(Sampler {
            mean: self.mean.clone(),
            factor,
        })
    }

    /// Draw `k` samples (row-major `k x d`).
    pub fn sample<R: rand::Rng + ?Sized>(&self, k: usize, rng: &mut R) -> Result<Vec<f64>> {
        let s = self.sampler()?;
        let d = self.dim();
        let mut out = vec![0.0; k * d];
        let mut z = vec![0.0; d];
        for row in out.chunks_mut(d.max(1)) {
            s.sample_into(rng, &mut z, row);
        }
        Ok(out)
    }
}

#[derive(Debug, Clone)]
enum Factor {
    Diag(Vec<f64>),
    Full(Vec<f64>),
}

/// A Gaussian ready to sample: `x = mean + A z`, `z ~ N(0, I)`.
#[derive(Debug, Clone)]
pub struct Sampler {
    mean: Vec<f64>,
    factor: Factor,
}

impl Sampler {
    /// Draw one sample into `out`, using `z` (length `d`) as scratch.
    pub fn sample_into<R: rand::Rng + ?Sized>(&self, rng: &mut R, z: &mut [f64], out: &mut [f64]) {
        let d = self.mean.len();
        crate::rng::fill_normal(rng, z);
        match &self.factor {
            Factor::Diag(s) => {
                for (((o, m), si), zi) in out.iter_mut().zip(&self.mean).zip(s).zip(z.iter()) {
                    *o = m + si * zi;
                }
            }
            Factor::Full(a) => {
                linalg::mat_vec(a, d, d, z, out);
                for (o, m) in out.iter_mut().zip(&self.mean) {
                    *o += m;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn sample_moments_match() {
        let g = Gaussian::new(vec![1.0, -2.0], Covariance::Full(vec![2.0, 0.6, 0.6, 0.5])).unwrap();
        let mut rng = crate::rng::stream(3, "test", 0);
        let k = 200_000;
        let s = g.sample(k, &mut rng).unwrap();
        let m0: f64 = s.chunks(2).map(|r| r[0]).sum::<f64>() / k as f64;
        let m1: f64 = s.chunks(2).map(|r| r[1]).sum::<f64>() / k as f64;
        let c01: f64 = s.chunks(2).map(|r| (r[0] - m0) * (r[1] - m1)).sum::<f64>() / k as f64;
        let c00: f64 = s.chunks(2).map(|r| (r[0] - m0).powi(2)).sum::<f64>() / k as f64;
        assert!((m0 - 1.0).abs() < 0.01 && (m1 + 2.0).abs() < 0.01);
        assert!((c01 - 0.6).abs() < 0.01 && (c00 - 2.0).abs() < 0.03);
    }

    #[test]
    fn conditional_variances_are_the_schur_complements() {
        // Diagonal: the variances themselves, bit for bit.
        let d = Gaussian::new(vec![0.0; 3], Covariance::Diag(vec![0.3, 1e-9, 2.0])).unwrap();
        assert_eq!(d.conditional_variances(1e-10).unwrap(), d.variances());
        // Full 3 x 3: Var(w_i | rest) = S_ii - S_ir S_rr^-1 S_ri, with the
        // 2 x 2 inverse written out (independent of the Cholesky path).
        let mut rng = crate::rng::stream(7, "test", 0);
        for _ in 0..20 {
            let a: Vec<f64> = (0..9).map(|_| rng.random_range(-1.0..1.0)).collect();
            // S = A A^T + 0.1 I.
            let mut c = vec![0.0; 9];
            for i in 0..3 {
                for j in 0..3 {
                    c[i * 3 + j] = (0..3).map(|k| a[i * 3 + k] * a[j * 3 + k]).sum::<f64>()
                        + if i == j { 0.1 } else { 0.0 };
                }
            }
            let g = Gaussian::new(vec![0.0; 3], Covariance::Full(c.clone())).unwrap();
            let cv = g.conditional_variances(0.0).unwrap();
            for i in 0..3 {
                let r: Vec<usize> = (0..3).filter(|&j| j != i).collect();
                let (p, q) = (r[0], r[1]);
                let (spp, sqq, spq) = (c[p * 3 + p], c[q * 3 + q], c[p * 3 + q]);
                let det = spp * sqq - spq * spq;
                let (sip, siq) = (c[i * 3 + p], c[i * 3 + q]);
                let quad = (sip * sip * sqq - 2.0 * sip * siq * spq + siq * siq * spp) / det;
                let want = c[i * 3 + i] - quad;
                assert!(
                    (cv[i] - want).abs() < 1e-12 * c[i * 3 + i],
                    "{} vs {want}",
                    cv[i]
                );
                assert!(cv[i] <= c[i * 3 + i]);
            }
        }
        // Rank-deficient: w_0 = w_1 exactly (the variance lies along the
        // line w_0 = w_1, as a via point on w_0 - w_1 leaves it): each
        // weight is fixed by the other, so its conditional variance is
        // about the floor, while the free weight w_2 keeps its variance.
        let g = Gaussian::new(
            vec![0.0; 3],
            Covariance::Full(vec![1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.5]),
        )
        .unwrap();
        let cv = g.conditional_variances(1e-10).unwrap();
        assert!(cv[0] < 3e-10 && cv[1] < 3e-10, "{cv:?}");
        assert!((cv[2] - 0.5).abs() < 1e-9, "{cv:?}");
    }

    #[test]
    fn rejects_bad_shapes_and_values() {
        assert!(Gaussian::new(vec![0.0; 2], Covariance::Diag(vec![1.0])).is_err());
        assert!(Gaussian::new(vec![0.0; 2], Covariance::Diag(vec![1.0, -1.0])).is_err());
        assert!(Gaussian::new(vec![f64::NAN, 0.0], Covariance::Diag(vec![1.0, 1.0])).is_err());
        let g = Gaussian::new(vec![0.0; 2], Covariance::Full(vec![1.0, 2.0, 2.0, 1.0])).unwrap();
        assert!(
            g.sampler().is_err(),
            "indefinite covariance must be rejected"
        );
    }
}
