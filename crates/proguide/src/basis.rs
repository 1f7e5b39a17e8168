//! Normalized Gaussian radial basis functions over the phase (docs/math.md).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// `N` normalized Gaussian basis functions on the phase `z in [0, 1]`.
///
/// `phi_n(z) = g_n(z) / sum_k g_k(z)` with `g_n(z) = exp(-(z - c_n)^2 / (2 b^2))`,
/// centers `c_n = linspace(0, 1, N)` and width `b` (default `0.7 / (N - 1)`).
/// The activations at every phase sum to 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    // Private to the crate: `new` (and deserialisation followed by `validate`) keep
    // `centers.len() == n` and a positive width.
    pub(crate) n: usize,
    pub(crate) width: f64,
    pub(crate) centers: Vec<f64>,
}

impl Basis {
    /// Number of basis functions per DoF (`N >= 2`).
    pub fn n(&self) -> usize {
        self.n
    }

    /// Standard deviation `b` of each Gaussian, in phase units.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Centers `c_n` in phase units.
    pub fn centers(&self) -> &[f64] {
        &self.centers
    }

    /// The default width `0.7 / (N - 1)` for `n` basis functions.
    pub fn default_width(n: usize) -> f64 {
        0.7 / (n.max(2) - 1) as f64
    }

    /// `n` basis functions with evenly spaced centers; `width = None` uses the default.
    pub fn new(n: usize, width: Option<f64>) -> Result<Self> {
        if n < 2 {
            return Err(Error::invalid(
                "basis.n",
                format!("need at least 2 basis functions, got {n}"),
            ));
        }
        crate::limits::check_size("basis.n", n, crate::limits::MAX_BASIS, "MAX_BASIS")?;
        let width = width.unwrap_or_else(|| Self::default_width(n));
        let centers = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
        let b = Basis { n, width, centers };
        b.validate()?;
        Ok(b)
    }

    /// A basis with the given centers (in phase units) and width, checked by [`Basis::validate`]
    /// (the form a ProMP file stores; [`Basis::new`] spaces the centers evenly).
    pub fn from_centers(centers: Vec<f64>, width: f64) -> Result<Self> {
        let b = Basis {
            n: centers.len(),
            width,
            centers,
        };
        b.validate()?;
        Ok(b)
    }

    /// Check the invariants (used after deserializing a file).
    pub fn validate(&self) -> Result<()> {
        if self.n < 2 {
            return Err(Error::invalid(
                "basis.n",
                format!("need at least 2 basis functions, got {}", self.n),
            ));
        }
        crate::limits::check_size("basis.n", self.n, crate::limits::MAX_BASIS, "MAX_BASIS")?;
        if !(self.width.is_finite() && self.width > 0.0) {
            return Err(Error::invalid(
                "basis.width",
                format!("must be a positive finite number, got {}", self.width),
            ));
        }
        if self.width > crate::limits::MAX_ABS_VALUE {
            return Err(Error::invalid(
                "basis.width",
                format!(
                    "{:e} is too large (at most {:e}, proguide::limits::MAX_ABS_VALUE)",
                    self.width,
                    crate::limits::MAX_ABS_VALUE
                ),
            ));
        }
        // The activations use 1 / (2 b^2) and the derivatives 1 / b^2: both
        // must be finite (b below about 1e-154 overflows them).
        let inv = 1.0 / (2.0 * self.width * self.width);
        if !(inv.is_finite() && (1.0 / (self.width * self.width)).is_finite()) {
            return Err(Error::invalid(
                "basis.width",
                format!(
                    "{:e} is too small: 1 / (2 width^2) overflows, so the activations are not defined \
                     (use a width of at least {:e})",
                    self.width, MIN_WIDTH
                ),
            ));
        }
        if self.centers.len() != self.n {
            return Err(Error::invalid(
                "basis.centers",
                format!("expected {} centers, got {}", self.n, self.centers.len()),
            ));
        }
        crate::limits::check_values("basis.centers", &self.centers)?;
        Ok(())
    }

    /// Check that the activations are finite and sum to 1 at every step
    /// `z_t = t / (T - 1)` of a `steps`-step trajectory (they always are for a
    /// valid basis; this guards the design matrices built from it).
    pub fn check_design(&self, steps: usize) -> Result<()> {
        let mut row = vec![0.0; self.n];
        for t in 0..steps {
            self.activations_into(phase(t, steps), &mut row);
            self.check_row(t, steps, &row)?;
        }
        Ok(())
    }

    /// [`Basis::design`] with the checks of [`Basis::check_design`] on the
    /// rows it computes (one evaluation of the activations instead of two).
    pub fn checked_design(&self, steps: usize) -> Result<Vec<f64>> {
        let phi = self.design(steps);
        for (t, row) in phi.chunks_exact(self.n).enumerate() {
            self.check_row(t, steps, row)?;
        }
        Ok(phi)
    }

    /// The check of one design row (step `t` of `steps`).
    fn check_row(&self, t: usize, steps: usize, row: &[f64]) -> Result<()> {
        let sum: f64 = row.iter().sum();
        if row.iter().any(|v| !v.is_finite()) || !((sum - 1.0).abs() <= 1e-9) {
            return Err(Error::invalid(
                "basis.width",
                format!(
                    "the activations are not finite at step {t} (phase {}) with width {:e}",
                    phase(t, steps),
                    self.width
                ),
            ));
        }
        Ok(())
    }

    /// Normalized activations `phi_n(z)`, written into `out` (length `n`).
    ///
    /// Computed with the exponent shifted by its minimum so that phases far from
    /// every center (narrow widths) do not underflow to 0/0.
    ///
    /// If a scaled squared distance overflows (a narrow width with a far
    /// center), the exponent differences are computed as
    /// `(|z - c_n| - r)(|z - c_n| + r) / (2 b^2)` with `r` the smallest
    /// `|z - c_k|`, which is finite wherever the result is not exactly 0.
    pub fn activations_into(&self, z: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.n, "activation buffer has the wrong length");
        let inv = 1.0 / (2.0 * self.width * self.width);
        let mut dmin = f64::INFINITY;
        for (o, c) in out.iter_mut().zip(&self.centers) {
            let d = (z - c) * (z - c) * inv;
            *o = d;
            dmin = dmin.min(d);
        }
        if !out.iter().all(|d| d.is_finite()) {
            let rmin = self
                .centers
                .iter()
                .map(|c| (z - c).abs())
                .fold(f64::INFINITY, f64::min);
            for (o, c) in out.iter_mut().zip(&self.centers) {
                let r = (z - c).abs();
                let e = (r - rmin) * (r + rmin) * inv;
                *o = if e.is_nan() { f64::INFINITY } else { e };
            }
            dmin = 0.0;
        }
        let mut sum = 0.0;
        for o in out.iter_mut() {
            *o = (-(*o - dmin)).exp();
            sum += *o;
        }
        for o in out.iter_mut() {
            *o /= sum;
        }
    }

    /// Normalized activations at phase `z`.
    pub fn activations(&self, z: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.n];
        self.activations_into(z, &mut out);
        out
    }

    /// The `T x N` design matrix `Phi` (row-major) for phases `z_t = t / (T - 1)`.
    pub fn design(&self, steps: usize) -> Vec<f64> {
        let mut phi = vec![0.0; steps * self.n];
        for t in 0..steps {
            let z = phase(t, steps);
            self.activations_into(z, &mut phi[t * self.n..(t + 1) * self.n]);
        }
        phi
    }

    /// Derivatives `d phi_n / dz` of the normalized activations at phase `z`.
    ///
    /// With `g_n' = -g_n (z - c_n) / b^2` and `S = sum g`, the quotient rule gives
    /// `phi_n' = (g_n' S - g_n S') / S^2`.
    pub fn derivatives(&self, z: f64) -> Vec<f64> {
        let inv_b2 = 1.0 / (self.width * self.width);
        let g: Vec<f64> = self.activations(z); // already normalized: g_n / S
                                               // d/dz of normalized phi: phi_n * (a_n - sum_k phi_k a_k) with a_n = -(z - c_n)/b^2.
                                               // Terms whose activation is exactly 0 contribute 0 (their `a_n` may be huge).
        let a: Vec<f64> = self
            .centers
            .iter()
            .zip(&g)
            .map(|(c, p)| if *p == 0.0 { 0.0 } else { -(z - c) * inv_b2 })
            .collect();
        let mean_a: f64 = g.iter().zip(&a).map(|(p, a)| p * a).sum();
        g.iter().zip(&a).map(|(p, a)| p * (a - mean_a)).collect()
    }
}

/// A basis width that is always accepted (`1e-154`; a little below it
/// `1 / b^2` overflows, so the activations and their derivatives are not defined).
pub const MIN_WIDTH: f64 = 1e-154;

/// Phase of step `t` of `steps`: `t / (steps - 1)` (0 for a single step).
pub fn phase(t: usize, steps: usize) -> f64 {
    if steps <= 1 {
        0.0
    } else {
        t as f64 / (steps - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_fewer_than_two() {
        assert!(Basis::new(1, None).is_err());
        assert!(Basis::new(0, None).is_err());
        assert!(Basis::new(3, Some(-1.0)).is_err());
        assert!(Basis::new(3, Some(f64::NAN)).is_err());
    }

    #[test]
    fn centers_and_default_width() {
        let b = Basis::new(5, None).unwrap();
        assert_eq!(b.centers, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert!((b.width - 0.175).abs() < 1e-15);
    }

    #[test]
    fn matches_unnormalized_formula() {
        // Independent recomputation of phi at z = 0.3 for N = 4, b = 0.2.
        let b = Basis::new(4, Some(0.2)).unwrap();
        let z: f64 = 0.3;
        let g: Vec<f64> = (0..4)
            .map(|i| {
                let c = i as f64 / 3.0;
                (-(z - c).powi(2) / (2.0 * 0.04)).exp()
            })
            .collect();
        let s: f64 = g.iter().sum();
        let phi = b.activations(z);
        for i in 0..4 {
            assert!((phi[i] - g[i] / s).abs() < 1e-14);
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let b = Basis::new(7, None).unwrap();
        for &z in &[0.0, 0.13, 0.5, 0.91] {
            let h = 1e-6;
            let p = b.activations(z + h);
            let m = b.activations(z - h);
            let d = b.derivatives(z);
            for i in 0..7 {
                let fd = (p[i] - m[i]) / (2.0 * h);
                assert!((fd - d[i]).abs() < 1e-6, "z={z} i={i} fd={fd} d={}", d[i]);
            }
        }
    }

    #[test]
    fn narrow_width_does_not_produce_nan() {
        let b = Basis::new(3, Some(1e-3)).unwrap();
        let phi = b.activations(0.25);
        assert!(phi.iter().all(|v| v.is_finite()));
        assert!((phi.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
