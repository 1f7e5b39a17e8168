//! Small dense linear-algebra helpers on row-major `f64` slices, backed by faer.
//!
//! Conventions: matrices are row-major `Vec<f64>`; factorizations are
//! Cholesky (never explicit inverses); symmetric positive *semi*-definite
//! matrices are handled with an eigendecomposition.

use crate::error::{Error, Result};
use faer::{Mat, MatRef, Side};

/// View a row-major `rows x cols` slice as a faer matrix.
pub(crate) fn view(a: &[f64], rows: usize, cols: usize) -> MatRef<'_, f64> {
    MatRef::from_row_major_slice(a, rows, cols)
}

/// Copy a faer matrix into a row-major vector.
pub(crate) fn to_row_major(m: MatRef<'_, f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            out.push(m[(i, j)]);
        }
    }
    out
}

/// Solve `A X = B` for symmetric positive definite `A` (`n x n`) and `B` (`n x k`),
/// by Cholesky. Errors with `what` in the message if `A` is not positive definite.
pub fn spd_solve(a: &[f64], n: usize, b: &[f64], k: usize, what: &str) -> Result<Vec<f64>> {
    let am = view(a, n, n).to_owned();
    let llt = am
        .llt(Side::Lower)
        .map_err(|_| Error::Numerical(format!("{what}: matrix is not positive definite")))?;
    let bm = view(b, n, k).to_owned();
    let x = faer::linalg::solvers::Solve::solve(&llt, &bm);
    Ok(to_row_major(x.as_ref()))
}

/// Symmetrize a square row-major matrix in place: `A <- (A + A^T) / 2`.
pub fn symmetrize(a: &mut [f64], n: usize) {
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

/// Eigendecomposition of a symmetric `n x n` matrix: eigenvalues (ascending) and
/// the eigenvector matrix `U` (row-major, columns are eigenvectors).
pub fn sym_eigen(a: &[f64], n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let am: Mat<f64> = view(a, n, n).to_owned();
    let evd = am
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| Error::Numerical(format!("eigendecomposition failed: {e:?}")))?;
    let s = evd.S();
    let vals: Vec<f64> = (0..n).map(|i| s[i]).collect();
    Ok((vals, to_row_major(evd.U())))
}

/// A square-root factor `A` with `A A^T = Sigma` for a symmetric positive
/// semi-definite `Sigma` (row-major `n x n`).
///
/// Eigenvalues down to `-1e-12 * trace` are treated as 0 (rank-deficient
/// covariances from few demonstrations are normal, docs/math.md); anything more
/// negative is an error naming `what`.
pub fn psd_sqrt(sigma: &[f64], n: usize, what: &str) -> Result<Vec<f64>> {
    crate::error::check_finite(what, sigma)?;
    let mut s = sigma.to_vec();
    symmetrize(&mut s, n);
    let trace: f64 = (0..n).map(|i| s[i * n + i]).sum();
    let (vals, vecs) = sym_eigen(&s, n)?;
    let tol = 1e-12 * trace.abs().max(f64::MIN_POSITIVE);
    let mut a = vec![0.0; n * n];
    for (j, &l) in vals.iter().enumerate() {
        if l < -tol {
            return Err(Error::Numerical(format!(
                "{what}: covariance is not positive semi-definite (eigenvalue {l:.3e}, trace {trace:.3e})"
            )));
        }
        let r = l.max(0.0).sqrt();
        for i in 0..n {
            a[i * n + j] = vecs[i * n + j] * r;
        }
    }
    Ok(a)
}

/// `y = A x` for row-major `A` (`rows x cols`).
pub fn mat_vec(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    for i in 0..rows {
        let row = &a[i * cols..(i + 1) * cols];
        y[i] = row.iter().zip(x).map(|(a, b)| a * b).sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spd_solve_matches_hand_solution() {
        // [[4, 2], [2, 3]] x = [2, 1] -> x = [0.5, 0]
        let x = spd_solve(&[4.0, 2.0, 2.0, 3.0], 2, &[2.0, 1.0], 1, "t").unwrap();
        assert!((x[0] - 0.5).abs() < 1e-14 && x[1].abs() < 1e-14);
        assert!(spd_solve(&[1.0, 2.0, 2.0, 1.0], 2, &[1.0, 1.0], 1, "t").is_err());
    }

    #[test]
    fn psd_sqrt_reconstructs_rank_deficient() {
        // rank-1: v v^T with v = (1, 2, 3)
        let v = [1.0, 2.0, 3.0];
        let s: Vec<f64> = (0..9).map(|k| v[k / 3] * v[k % 3]).collect();
        let a = psd_sqrt(&s, 3, "cov").unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| a[i * 3 + k] * a[j * 3 + k]).sum();
                assert!((r - s[i * 3 + j]).abs() < 1e-12);
            }
        }
        assert!(psd_sqrt(&[1.0, 0.0, 0.0, -1.0], 2, "cov").is_err());
    }
}
