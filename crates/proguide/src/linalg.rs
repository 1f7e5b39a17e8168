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
///
/// The tests' reference for [`spd_solve_in_place`], which the library uses.
#[cfg(test)]
pub fn spd_solve(a: &[f64], n: usize, b: &[f64], k: usize, what: &str) -> Result<Vec<f64>> {
    let am = view(a, n, n).to_owned();
    let llt = am
        .llt(Side::Lower)
        .map_err(|_| Error::not_positive_definite(format!("{what}: matrix")))?;
    let bm = view(b, n, k).to_owned();
    let x = faer::linalg::solvers::Solve::solve(&llt, &bm);
    Ok(to_row_major(x.as_ref()))
}

/// [`spd_solve`] in caller-provided memory (the same faer routines with the
/// same settings, so the same numbers bit for bit): factor `A` (`n x n`,
/// row-major, only its lower triangle read) into `l` (`n x n` scratch) and
/// overwrite `x`, which holds `B` (`n x k`) **column-major** on entry (entry
/// `(r, c)` at `c n + r`, i.e. `B^T` row-major), with `X = A^-1 B` in the same
/// layout. Allocates only for systems too large for a small stack buffer
/// (faer's `n` values of scratch). Errors with `what` if `A` is not positive definite.
pub(crate) fn spd_solve_in_place(
    a: &[f64],
    n: usize,
    l: &mut [f64],
    x: &mut [f64],
    k: usize,
    what: &str,
) -> Result<()> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt;
    assert!(
        a.len() == n * n && l.len() == n * n && x.len() == n * k,
        "spd_solve_in_place: wrong buffer sizes"
    );
    // What `Mat::llt` does: the lower triangle into a zeroed column-major
    // matrix, factored in place with faer's defaults, the upper part zeroed.
    for j in 0..n {
        for i in 0..n {
            l[j * n + i] = if i >= j { a[i * n + j] } else { 0.0 };
        }
    }
    let par = faer::get_global_parallelism();
    let req = llt::factor::cholesky_in_place_scratch::<f64>(n, par, Default::default());
    let mut stack_buf = [core::mem::MaybeUninit::<u8>::uninit(); 512];
    let mut heap;
    let stack = if req.unaligned_bytes_required() <= stack_buf.len() {
        MemStack::new(&mut stack_buf)
    } else {
        heap = MemBuffer::new(req);
        MemStack::new(&mut heap)
    };
    let mut lm = faer::MatMut::from_column_major_slice_mut(l, n, n);
    llt::factor::cholesky_in_place(
        lm.as_mut(),
        Default::default(),
        par,
        stack,
        Default::default(),
    )
    .map_err(|_| Error::not_positive_definite(format!("{what}: matrix")))?;
    for j in 1..n {
        for i in 0..j {
            lm[(i, j)] = 0.0;
        }
    }
    // `Solve::solve`: the solve in place on the right-hand side (it needs no scratch).
    let rhs = faer::MatMut::from_column_major_slice_mut(x, n, k);
    llt::solve::solve_in_place_with_conj(lm.as_ref(), faer::Conj::No, rhs, par, stack);
    Ok(())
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

/// Relative pivot tolerance of [`psd_cholesky`]: a pivot at most this times
/// its diagonal entry counts as 0 (a direction without variance).
pub const PSD_PIVOT_TOL: f64 = 1e-12;

/// Lower Cholesky factor `L` (row-major `n x n`, `L L^T = Sigma`) of a symmetric
/// positive **semi**-definite `Sigma`, for full-covariance PRO (docs/math.md).
///
/// Where the pivot of column `j` (its conditional variance given the
/// earlier weights) is at most [`PSD_PIVOT_TOL`] times `Sigma_jj`, the
/// direction has no variance: column `j` of `L` is set to 0 and `active[j]`
/// is false. A rank-deficient covariance (few demonstrations) therefore
/// factors without jitter. A pivot below `-1e-8 * Sigma_jj` means the matrix
/// is not positive semi-definite: an error naming `what`. Only the lower
/// triangle of `Sigma` is read. `n^3 / 3` multiply-adds.
pub fn psd_cholesky(sigma: &[f64], n: usize, what: &str) -> Result<(Vec<f64>, Vec<bool>)> {
    assert_eq!(sigma.len(), n * n, "psd_cholesky: expected an n x n matrix");
    let mut l = vec![0.0; n * n];
    let mut active = vec![false; n];
    for j in 0..n {
        let sjj = sigma[j * n + j];
        let lj = &l[j * n..j * n + j];
        let d = sjj - lj.iter().map(|x| x * x).sum::<f64>();
        if !d.is_finite() {
            return Err(Error::Numerical(format!(
                "{what}: covariance entry ({j}, {j}) gives a non-finite pivot"
            )));
        }
        if d <= PSD_PIVOT_TOL * sjj.abs() {
            if d < -1e-8 * sjj.abs() || sjj < 0.0 {
                return Err(Error::Numerical(format!(
                    "{what}: covariance is not positive semi-definite (pivot {d:.3e} of weight {j}, variance {sjj:.3e})"
                )));
            }
            continue; // column j stays 0
        }
        let ljj = d.sqrt();
        l[j * n + j] = ljj;
        active[j] = true;
        for i in (j + 1)..n {
            let (head, tail) = l.split_at_mut(i * n);
            let li = &tail[..j];
            let lj = &head[j * n..j * n + j];
            let dot: f64 = li.iter().zip(lj).map(|(a, b)| a * b).sum();
            tail[j] = (sigma[i * n + j] - dot) / ljj;
        }
    }
    Ok((l, active))
}

/// `y = L x` for a row-major lower-triangular `L` (`n x n`): `n^2 / 2`
/// multiply-adds.
pub fn lower_mat_vec(l: &[f64], n: usize, x: &[f64], y: &mut [f64]) {
    for i in 0..n {
        let row = &l[i * n..i * n + i + 1];
        y[i] = row.iter().zip(x).map(|(a, b)| a * b).sum();
    }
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

    /// The in-place solve gives [`spd_solve`]'s numbers bit for bit, on
    /// random systems of every size up to past faer's recursion thresholds
    /// (`n` > 4 blocks the triangular solves, `k` > 64 splits the columns),
    /// badly scaled ones included, and refuses what it refuses.
    #[test]
    fn spd_solve_in_place_equals_spd_solve() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut checked = 0;
        for &n in &[1usize, 2, 3, 4, 5, 7, 9] {
            for &k in &[1usize, 2, 20, 65, 140] {
                for rep in 0..20 {
                    let scale = 10f64.powi(rep % 9 - 4);
                    let m: Vec<f64> = (0..n * (n + 2)).map(|_| next()).collect();
                    let mut a = vec![0.0; n * n];
                    for i in 0..n {
                        for j in 0..n {
                            a[i * n + j] = scale
                                * (0..n + 2)
                                    .map(|q| m[i * (n + 2) + q] * m[j * (n + 2) + q])
                                    .sum::<f64>();
                        }
                        a[i * n + i] += 1e-9 * scale;
                    }
                    let b: Vec<f64> = (0..n * k).map(|_| next() * 10f64.powi(rep % 5)).collect();
                    let want = spd_solve(&a, n, &b, k, "t").unwrap();
                    // B^T row-major is B column-major.
                    let mut x: Vec<f64> = (0..n * k).map(|q| b[(q % n) * k + q / n]).collect();
                    let mut l = vec![f64::NAN; n * n];
                    spd_solve_in_place(&a, n, &mut l, &mut x, k, "t").unwrap();
                    for r in 0..n {
                        for c in 0..k {
                            assert_eq!(
                                x[c * n + r].to_bits(),
                                want[r * k + c].to_bits(),
                                "n {n} k {k} rep {rep} entry ({r}, {c})"
                            );
                        }
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 7 * 5 * 20);
        let mut l = [0.0; 4];
        let mut x = [1.0, 1.0];
        assert!(spd_solve_in_place(&[1.0, 2.0, 2.0, 1.0], 2, &mut l, &mut x, 1, "t").is_err());
        let mut x = [2.0, 1.0];
        spd_solve_in_place(&[4.0, 2.0, 2.0, 3.0], 2, &mut l, &mut x, 1, "t").unwrap();
        assert!((x[0] - 0.5).abs() < 1e-14 && x[1].abs() < 1e-14);
    }

    fn gram(l: &[f64], n: usize) -> Vec<f64> {
        (0..n * n)
            .map(|k| {
                (0..n)
                    .map(|m| l[(k / n) * n + m] * l[(k % n) * n + m])
                    .sum()
            })
            .collect()
    }

    #[test]
    fn psd_cholesky_matches_hand_factor_and_handles_rank_deficiency() {
        // [[4, 2], [2, 5]] = L L^T with L = [[2, 0], [1, 2]].
        let (l, act) = psd_cholesky(&[4.0, 2.0, 2.0, 5.0], 2, "t").unwrap();
        assert_eq!(l, vec![2.0, 0.0, 1.0, 2.0]);
        assert_eq!(act, vec![true, true]);
        // Rank 1 plus a zero-variance weight: v v^T (v = (1, 2, 3)) bordered by a zero row/column.
        let v = [1.0, 2.0, 0.0, 3.0];
        let s: Vec<f64> = (0..16).map(|k| v[k / 4] * v[k % 4]).collect();
        let (l, act) = psd_cholesky(&s, 4, "t").unwrap();
        assert_eq!(act, vec![true, false, false, false]);
        let g = gram(&l, 4);
        for k in 0..16 {
            assert!((g[k] - s[k]).abs() < 1e-12, "{k}: {} vs {}", g[k], s[k]);
        }
        // Not positive semi-definite: an error naming the matrix.
        let e = psd_cholesky(&[1.0, 2.0, 2.0, 1.0], 2, "cov").unwrap_err();
        assert!(
            e.to_string().contains("cov") && e.to_string().contains("semi-definite"),
            "{e}"
        );
        assert!(psd_cholesky(&[-1.0], 1, "cov").is_err());
    }

    #[test]
    fn lower_mat_vec_reads_only_the_lower_triangle() {
        let l = [2.0, 99.0, 1.0, 3.0];
        let mut y = [0.0; 2];
        lower_mat_vec(&l, 2, &[1.0, -1.0], &mut y);
        assert_eq!(y, [2.0, -2.0]);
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
