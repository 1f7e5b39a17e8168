//! Small fixed-size vector helpers, Hermite interpolation and the 2 x 2 eigendecomposition.

use super::*;

pub(super) fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(super) fn norm3(a: &[f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

pub(super) fn sub3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(super) fn scale3(a: &[f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(super) fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a^T S b` for a row-major symmetric 3 x 3.
pub(super) fn quad(s: &[f64; 9], a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let mut acc = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            acc += a[i] * s[i * 3 + j] * b[j];
        }
    }
    acc
}

/// Cubic Hermite basis at `s` and its derivative (per unit `s`).
#[inline]
pub(super) fn hermite(s: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let s2 = s * s;
    let s3 = s2 * s;
    (
        [
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        ],
        [
            6.0 * s2 - 6.0 * s,
            3.0 * s2 - 4.0 * s + 1.0,
            -6.0 * s2 + 6.0 * s,
            3.0 * s2 - 2.0 * s,
        ],
        [
            12.0 * s - 6.0,
            6.0 * s - 4.0,
            -12.0 * s + 6.0,
            6.0 * s - 2.0,
        ],
    )
}

/// Principal directions of `sp` restricted to the plane spanned by the
/// orthonormal `n1`, `n2` (closed-form 2 x 2 symmetric eigendecomposition),
/// with their stiffnesses; the larger variance (smaller stiffness) first.
pub(super) fn eig2(
    sp: &[f64; 9],
    n1: &[f64; 3],
    n2: &[f64; 3],
    cfg: &GuideConfig,
    dirs: &mut [[f64; 3]; 3],
    ks: &mut [f64; 3],
) {
    let a11 = quad(sp, n1, n1);
    let a22 = quad(sp, n2, n2);
    let a12 = quad(sp, n1, n2);
    let mid = 0.5 * (a11 + a22);
    let rad = (0.25 * (a11 - a22) * (a11 - a22) + a12 * a12).sqrt();
    let phi = 0.5 * (2.0 * a12).atan2(a11 - a22);
    let (cs, sn) = (phi.cos(), phi.sin());
    for k in 0..3 {
        dirs[0][k] = cs * n1[k] + sn * n2[k];
        dirs[1][k] = -sn * n1[k] + cs * n2[k];
    }
    ks[0] = cfg.stiffness((mid + rad).max(0.0).sqrt());
    ks[1] = cfg.stiffness((mid - rad).max(0.0).sqrt());
}
