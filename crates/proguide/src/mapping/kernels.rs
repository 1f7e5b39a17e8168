//! The squared-exponential kernel (paper §4, Eq. 8) and the dense loops
//! of the GP: the kernel row `k_*`, the posterior mean from the cached
//! `alpha_n` table, and the Cholesky factor of `K + Sigma_n`.

use super::*;

/// The kernel `k(a, b) = exp(-alpha |a - b|^2)` (paper §4, Eq. 8 entries).
#[inline(always)]
pub(crate) fn kernel(alpha: f64, a: &[f64], b: &[f64]) -> f64 {
    let mut d2 = 0.0;
    for (x, y) in a.iter().zip(b) {
        let d = x - y;
        d2 += d * d;
    }
    exp_nonpositive(-alpha * d2)
}

/// `exp(x)` for `x <= 0` (the kernel's argument), without a libm call:
/// Cody-Waite reduction `x = n ln 2 + r`, `|r| <= ln 2 / 2`, a degree-13
/// Taylor polynomial for `exp(r)` and `2^n` built from its exponent bits.
/// Measured relative error against `f64::exp` at most `2.3e-16` (about one
/// ulp) over `[-707, 0]`; arguments below `-708` are clamped (the result,
/// about `3e-308`, is then not exact but far below any kernel value that
/// matters). Pure arithmetic in a fixed order, so it gives the same bits on
/// every x86-64 and aarch64 machine, unlike libm implementations.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 * 2^52: adding it rounds to the nearest integer.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = if x < -708.0 { -708.0 } else { x };
    let t = x * std::f64::consts::LOG2_E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^n from the low bits of t (n in [-1022, 0]).
    let bits = t.to_bits().wrapping_sub(MAGIC.to_bits()).wrapping_add(1023) << 52;
    p * f64::from_bits(bits)
}

dispatch_wide! {
    /// `k_*` for `env` against `M x E` row-major environments (compiled for
    /// AVX2 where available: the same operations per element, bit-identical).
    pub(crate) fn kstar(alpha: f64, env_flat: &[f64], e: usize, env: &[f64]) -> Vec<f64> = kstar_body;
    features: ["avx2"]
}

#[inline(always)]
pub(super) fn kstar_body(alpha: f64, env_flat: &[f64], e: usize, env: &[f64]) -> Vec<f64> {
    env_flat
        .chunks_exact(e)
        .map(|row| kernel(alpha, row, env))
        .collect()
}

dispatch_wide! {
    /// `mu_n + sum_m k_m alpha_n[m]` for all `n`, one pass over the `M x W`
    /// table (compiled for AVX2 where available: the same operations in the
    /// same order per weight, no fused multiply-add, bit-identical).
    pub(crate) fn mean_from(ks: &[f64], alpha_rows: &[f64], prior_mean: &[f64]) -> Vec<f64> = mean_from_body;
    features: ["avx2"]
}

#[inline(always)]
pub(super) fn mean_from_body(ks: &[f64], alpha_rows: &[f64], prior_mean: &[f64]) -> Vec<f64> {
    let w = prior_mean.len();
    let mut acc = vec![0.0; w];
    for (k, row) in ks.iter().zip(alpha_rows.chunks_exact(w)) {
        for (a, r) in acc.iter_mut().zip(row) {
            *a += k * r;
        }
    }
    acc.iter().zip(prior_mean).map(|(a, mu)| mu + a).collect()
}

/// Cholesky factor of `K + diag(noise)` (lower triangle of `kmat`, column
/// major), or `None` if a pivot is numerically non-positive. Sequential.
pub(super) fn factor_one(kmat: &[f64], m: usize, noise: impl Fn(usize) -> f64) -> Option<Packed> {
    let mut a = Mat::<f64>::from_fn(m, m, |i, j| {
        if i > j {
            kmat[j * m + i]
        } else if i == j {
            kmat[j * m + i] + noise(i)
        } else {
            0.0
        }
    });
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        m,
        Par::Seq,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .ok()?;
    let l = Packed::from_col_major_lower(m, |j| a.col_as_slice(j));
    for i in 0..m {
        let d = l.diag(i);
        if !pivot_ok(d * d, kmat[i * m + i] + noise(i)) {
            return None;
        }
    }
    Some(l)
}
