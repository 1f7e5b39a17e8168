//! Packed lower-triangular Cholesky factors and the dense kernels used by the
//! GP mapping (forward and back substitution, dot products).
//!
//! A factor `L` (`m x m`, lower triangular) is stored row-major and packed:
//! row `i` holds its `i + 1` entries `L[i, 0..=i]` at offset `i (i + 1) / 2`.
//! Forward substitution reads the rows in order and back substitution reads
//! them in reverse order, so both stream the storage sequentially; appending
//! a row (incremental [`add`](super::Mapping::add)) is a `Vec` extension.
//!
//! Every kernel here is sequential with a fixed summation order, so results
//! do not depend on how many threads run them side by side.

use crate::simd::{sum_lanes, LANES};

/// Offset of row `i` in packed row-major lower-triangular storage.
#[inline]
pub(crate) fn row_offset(i: usize) -> usize {
    i * (i + 1) / 2
}

/// Dot product with [`LANES`] independent accumulators combined by
/// [`sum_lanes`], then the remainder (vectorizes; fixed order).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; LANES];
    let ca = a.chunks_exact(LANES);
    let cb = b.chunks_exact(LANES);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = sum_lanes(acc);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `y -= a * x` elementwise.
#[inline]
fn axpy_neg(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi -= a * xi;
    }
}

/// A lower-triangular matrix in packed row-major storage.
#[derive(Clone, Debug, Default)]
pub(crate) struct Packed {
    data: Vec<f64>,
    n: usize,
}

impl Packed {
    /// An empty factor with room for `rows` rows.
    pub(crate) fn with_rows_capacity(rows: usize) -> Self {
        Packed {
            data: Vec::with_capacity(row_offset(rows)),
            n: 0,
        }
    }

    /// Number of rows (and columns).
    pub(crate) fn dim(&self) -> usize {
        self.n
    }

    /// Bytes currently reserved for the entries.
    pub(crate) fn capacity_bytes(&self) -> usize {
        self.data.capacity() * std::mem::size_of::<f64>()
    }

    /// Row `i`: the entries `L[i, 0..=i]` (diagonal last).
    #[inline]
    pub(crate) fn row(&self, i: usize) -> &[f64] {
        let s = row_offset(i);
        &self.data[s..s + i + 1]
    }

    /// Diagonal entry `L[i, i]`.
    #[inline]
    pub(crate) fn diag(&self, i: usize) -> f64 {
        self.data[row_offset(i) + i]
    }

    /// Append a row: `offdiag = L[n, 0..n]` and the diagonal `d`.
    ///
    /// Capacity grows by at least `max(16, n / 16)` rows at a time, so the
    /// amortized cost of reallocation is small and the slack stays below
    /// about 13 % of the factor.
    pub(crate) fn push_row(&mut self, offdiag: &[f64], d: f64) {
        assert_eq!(offdiag.len(), self.n, "packed row has the wrong length");
        let need = row_offset(self.n + 1);
        if need > self.data.capacity() {
            let extra_rows = (self.n / 16).max(16);
            let target = row_offset(self.n + 1 + extra_rows);
            self.data.reserve_exact(target - self.data.len());
        }
        self.data.extend_from_slice(offdiag);
        self.data.push(d);
        self.n += 1;
    }

    /// Keep only the leading `m x m` block (itself the Cholesky factor of the
    /// leading block of the factored matrix).
    pub(crate) fn truncate(&mut self, m: usize) {
        if m < self.n {
            self.data.truncate(row_offset(m));
            self.n = m;
        }
    }

    /// Copy the lower triangle of a column-major `n x n` matrix (`col(j)` is
    /// column `j`) into packed storage, column blocks at a time so both the
    /// reads and the writes stay in cache.
    pub(crate) fn from_col_major_lower<'a>(n: usize, col: impl Fn(usize) -> &'a [f64]) -> Self {
        let mut data = vec![0.0; row_offset(n)];
        const B: usize = 32;
        let mut jb = 0;
        while jb < n {
            let je = (jb + B).min(n);
            let cols: Vec<&[f64]> = (jb..je).map(&col).collect();
            for i in jb..n {
                let off = row_offset(i);
                let jmax = je.min(i + 1);
                for (d, c) in data[off + jb..off + jmax].iter_mut().zip(&cols) {
                    *d = c[i];
                }
            }
            jb = je;
        }
        Packed { data, n }
    }

    /// In place `b <- L^-1 b` (forward substitution), `b.len() == n`.
    pub(crate) fn forward(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n);
        for i in 0..self.n {
            let r = self.row(i);
            let s = dot(&r[..i], &b[..i]);
            b[i] = (b[i] - s) / r[i];
        }
    }

    /// `|L^-1 b|^2`, using `work` (length `n`) for `L^-1 b`.
    pub(crate) fn forward_norm_sq(&self, b: &[f64], work: &mut [f64]) -> f64 {
        assert_eq!(b.len(), self.n);
        assert_eq!(work.len(), self.n);
        let mut sq = 0.0;
        for i in 0..self.n {
            let r = self.row(i);
            let s = dot(&r[..i], &work[..i]);
            let v = (b[i] - s) / r[i];
            work[i] = v;
            sq += v * v;
        }
        sq
    }

    /// Continue forward substitutions `v_j = L^-1 b_j` for several right-hand
    /// sides at once: every `vs[j]` holds the first `vs[j].len()` entries
    /// (all the same length, possibly 0) and is extended to `end.min(n)`
    /// entries, with
    /// `sq[j]` accumulating `v_j[i]^2` in row order. Each row of `L` is read
    /// from memory once for all right-hand sides. The arithmetic per
    /// right-hand side is exactly that of [`Packed::forward`] and
    /// [`Packed::forward_norm_sq`].
    pub(crate) fn forward_extend(
        &self,
        rhs: &[&[f64]],
        vs: &mut [Vec<f64>],
        sq: &mut [f64],
        end: usize,
    ) {
        let end = end.min(self.n);
        let start = vs.first().map_or(end, |v| v.len());
        assert!(vs.iter().all(|v| v.len() == start));
        assert!(rhs.len() == vs.len() && sq.len() == vs.len());
        assert!(rhs.iter().all(|b| b.len() >= end));
        for i in start..end {
            let r = self.row(i);
            let (off, d) = (&r[..i], r[i]);
            for ((v, b), s) in vs.iter_mut().zip(rhs).zip(sq.iter_mut()) {
                let x = (b[i] - dot(off, &v[..i])) / d;
                v.push(x);
                *s += x * x;
            }
        }
    }

    /// In place `b <- L^-T b` (back substitution), `b.len() == n`. Reads the
    /// rows from last to first (column-oriented updates of the transpose).
    pub(crate) fn backward(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n);
        for i in (0..self.n).rev() {
            let r = self.row(i);
            let xi = b[i] / r[i];
            b[i] = xi;
            axpy_neg(&mut b[..i], xi, &r[..i]);
        }
    }
}

/// The Cholesky factor of `I + a u u^T` for a vector `u` that is zero before
/// row `p`: identity there, and from row `p` on (Gill, Golub, Murray and
/// Saunders 1974) diagonal `d_j` and strictly lower part `u_i beta_j`
/// (`i > j`). Applying it or its inverse costs `O(M - p)`.
#[derive(Clone, Debug)]
pub(crate) struct Rank1Factor {
    /// First row where `u` is nonzero.
    pub(crate) p: usize,
    /// `u[p..]`.
    pub(crate) u: Vec<f64>,
    /// `d[p..]`.
    pub(crate) d: Vec<f64>,
    /// `beta[p..]`.
    pub(crate) beta: Vec<f64>,
}

impl Rank1Factor {
    /// The factor of `I + a u u^T` (`u` given from row `p` on), or `None`
    /// if `I + a u u^T` is not numerically positive definite (a downdate,
    /// `a < 0`, that removes more than there is).
    pub(crate) fn new(p: usize, u: Vec<f64>, mut a: f64) -> Option<Rank1Factor> {
        let mut d = Vec::with_capacity(u.len());
        let mut beta = Vec::with_capacity(u.len());
        for &uj in &u {
            let t = 1.0 + a * uj * uj;
            if !(t.is_finite() && t > f64::EPSILON) {
                return None;
            }
            let dj = t.sqrt();
            d.push(dj);
            beta.push(a * uj / dj);
            a /= t;
        }
        Some(Rank1Factor { p, u, d, beta })
    }

    /// In place `x <- F^-1 x` (forward substitution with the structured
    /// factor; rows before `p` are unchanged).
    pub(crate) fn solve(&self, x: &mut [f64]) {
        let mut r = 0.0;
        for (k, xi) in x[self.p..].iter_mut().enumerate() {
            let y = (*xi - self.u[k] * r) / self.d[k];
            *xi = y;
            r += self.beta[k] * y;
        }
    }
}

impl Packed {
    /// `u = L^-1 e_p` from row `p` on (`u` is zero before `p`): a forward
    /// substitution over the trailing rows only, `O((n - p)^2)`. Returns
    /// `u[p..]`.
    pub(crate) fn forward_unit(&self, p: usize) -> Vec<f64> {
        let n = self.n;
        let mut u = Vec::with_capacity(n - p);
        for i in p..n {
            let r = self.row(i);
            let s = dot(&r[p..i], &u);
            let b = if i == p { 1.0 } else { 0.0 };
            u.push((b - s) / r[i]);
        }
        u
    }

    /// Delete row and column `q` of the factored matrix `A = L L^T`: rows
    /// before `q` are unchanged, every later row moves up by one and loses
    /// its entry in column `q`. Returns the removed column below the diagonal,
    /// `l = L[q+1.., q]`. The trailing block is then `L33` of
    /// `A' = [[A11, A13], [A31, A33]]` only after the rank-one update
    /// `L33 L33^T + l l^T` (see [`super::Mapping::remove`]), which this does
    /// not do. `O((n - q) n)` moves, in place.
    pub(crate) fn remove_row(&mut self, q: usize) -> Vec<f64> {
        let n = self.n;
        assert!(q < n, "remove_row: row {q} of {n}");
        let mut col = Vec::with_capacity(n - q - 1);
        let mut write = row_offset(q);
        for i in q + 1..n {
            let read = row_offset(i);
            col.push(self.data[read + q]);
            // Columns 0..q, then q+1..=i (shifted left by one).
            self.data.copy_within(read..read + q, write);
            write += q;
            self.data.copy_within(read + q + 1..read + i + 1, write);
            write += i - q;
        }
        self.data.truncate(write);
        self.n = n - 1;
        col
    }

    /// Solve `L[p.., p..] v = b` (the trailing block from row and column `p`,
    /// `b.len() == n - p`) by forward substitution, `O((n - p)^2)`.
    pub(crate) fn forward_trailing(&self, p: usize, b: &mut [f64]) {
        assert_eq!(b.len(), self.n - p);
        for (k, i) in (p..self.n).enumerate() {
            let r = self.row(i);
            let s = dot(&r[p..i], &b[..k]);
            b[k] = (b[k] - s) / r[i];
        }
    }

    /// `L <- L F` for the structured factor `F` of a rank-one change at row
    /// `f.p` (then `L F (L F)^T = L L^T + a v v^T` for `u = L^-1 v`): rows
    /// before `p` and columns before `p` are unchanged; for row `i >= p`,
    /// `L'_ik = d_k L_ik + beta_k sum_{p <= j, k < j <= i} L_ij u_j` for
    /// `k = p..=i`, one backward sweep per row, `O((n - p)^2)` in all.
    pub(crate) fn multiply_rank1(&mut self, f: &Rank1Factor) {
        let p = f.p;
        let n = self.n;
        // The backward sweep of a row is a chain of dependent additions; four
        // rows at a time keep four independent chains in flight. Each row's
        // arithmetic is the same, in the same order, as one row alone.
        let mut i = p;
        while i + 4 <= n {
            let (head, rest) = self.data.split_at_mut(row_offset(i + 1));
            let (r1, rest) = rest.split_at_mut(i + 2);
            let (r2, rest) = rest.split_at_mut(i + 3);
            let r3 = &mut rest[..i + 4];
            let r0 = &mut head[row_offset(i)..];
            let mut rows: [&mut [f64]; 4] =
                [&mut r0[p..], &mut r1[p..], &mut r2[p..], &mut r3[p..]];
            let mut s = [0.0f64; 4];
            // The leading entries of the longer rows (columns above i).
            for (r, row) in rows.iter_mut().enumerate().skip(1) {
                for k in (i + 1 - p..i + 1 + r - p).rev() {
                    let l = row[k];
                    row[k] = f.d[k] * l + f.beta[k] * s[r];
                    s[r] += l * f.u[k];
                }
            }
            // Columns p..=i of all four rows in step.
            for k in (0..i + 1 - p).rev() {
                let (d, b, u) = (f.d[k], f.beta[k], f.u[k]);
                for r in 0..4 {
                    let l = rows[r][k];
                    rows[r][k] = d * l + b * s[r];
                    s[r] += l * u;
                }
            }
            i += 4;
        }
        for i in i..n {
            let off = row_offset(i);
            let row = &mut self.data[off + p..off + i + 1];
            let (u, d, beta) = (&f.u[..row.len()], &f.d[..row.len()], &f.beta[..row.len()]);
            let mut s = 0.0;
            for k in (0..row.len()).rev() {
                let l = row[k];
                row[k] = d[k] * l + beta[k] * s;
                s += l * u[k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> (Vec<Vec<f64>>, Packed) {
        let l = vec![
            vec![2.0, 0.0, 0.0],
            vec![0.5, 1.5, 0.0],
            vec![-1.0, 0.25, 3.0],
        ];
        let mut p = Packed::with_rows_capacity(1);
        for (i, row) in l.iter().enumerate() {
            p.push_row(&row[..i], row[i]);
        }
        (l, p)
    }

    #[test]
    fn forward_and_backward_solve_triangular_systems() {
        let (l, p) = example();
        let x = [1.0, -2.0, 0.5];
        // b = L x and c = L^T x, computed densely.
        let b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| l[i][j] * x[j]).sum())
            .collect();
        let c: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| l[j][i] * x[j]).sum())
            .collect();
        let mut fb = b.clone();
        p.forward(&mut fb);
        let mut bc = c.clone();
        p.backward(&mut bc);
        let mut w = vec![0.0; 3];
        let sq = p.forward_norm_sq(&b, &mut w);
        for i in 0..3 {
            assert!((fb[i] - x[i]).abs() < 1e-14);
            assert!((bc[i] - x[i]).abs() < 1e-14);
        }
        assert!((sq - 5.25).abs() < 1e-13);
    }

    #[test]
    fn column_major_copy_and_truncate() {
        let (l, p) = example();
        let cm: Vec<f64> = (0..3)
            .flat_map(|j| (0..3).map(move |i| (i, j)))
            .map(|(i, j)| l[i][j])
            .collect();
        let q = Packed::from_col_major_lower(3, |j| &cm[3 * j..3 * j + 3]);
        assert_eq!(q.data, p.data);
        let mut t = p.clone();
        t.truncate(2);
        assert_eq!(t.dim(), 2);
        assert_eq!(t.row(1), &[0.5, 1.5]);
        assert_eq!(t.diag(1), 1.5);
    }

    /// A random SPD matrix's factor, updated at a row by +delta and by
    /// -delta on the diagonal, equals the factor of the changed matrix.
    #[test]
    fn rank_one_diagonal_change_matches_a_fresh_factorization() {
        let n = 9;
        // A = B B^T + I, B pseudo-random.
        let b: Vec<f64> = (0..n * n)
            .map(|k| ((k * 7919 % 97) as f64 / 97.0) - 0.5)
            .collect();
        let a = |i: usize, j: usize| -> f64 {
            (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                + if i == j { 1.0 } else { 0.0 }
        };
        let chol = |m: &dyn Fn(usize, usize) -> f64| -> Packed {
            let mut l = vec![vec![0.0; n]; n];
            for i in 0..n {
                for j in 0..=i {
                    let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                    l[i][j] = if i == j {
                        (m(i, i) - s).sqrt()
                    } else {
                        (m(i, j) - s) / l[j][j]
                    };
                }
            }
            let mut p = Packed::with_rows_capacity(n);
            for (i, row) in l.iter().enumerate() {
                p.push_row(&row[..i], row[i]);
            }
            p
        };
        for (p_row, delta) in [(0usize, 0.7f64), (4, 0.3), (4, -0.3), (8, -0.5), (2, 2.0)] {
            let mut l = chol(&a);
            let u: Vec<f64> = l
                .forward_unit(p_row)
                .into_iter()
                .map(|x| x * delta.abs().sqrt())
                .collect();
            let f = Rank1Factor::new(p_row, u, delta.signum()).unwrap();
            l.multiply_rank1(&f);
            let changed =
                |i: usize, j: usize| a(i, j) + if i == j && i == p_row { delta } else { 0.0 };
            let want = chol(&changed);
            for (x, y) in l.data.iter().zip(&want.data) {
                assert!(
                    (x - y).abs() < 1e-12,
                    "row {p_row}, delta {delta}: {x} vs {y}"
                );
            }
            // F^-1 L^-1 b == L'^-1 b.
            let mut x: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
            let mut y = x.clone();
            chol(&a).forward(&mut x);
            f.solve(&mut x);
            want.forward(&mut y);
            for (p, q) in x.iter().zip(&y) {
                assert!((p - q).abs() < 1e-12);
            }
        }
        // A downdate larger than the matrix allows is refused.
        let l = chol(&a);
        let u: Vec<f64> = l.forward_unit(3).into_iter().map(|x| x * 10.0).collect();
        assert!(Rank1Factor::new(3, u, -1.0).is_none());
    }

    #[test]
    fn dot_matches_naive() {
        let a: Vec<f64> = (0..37).map(|i| (i as f64).sin()).collect();
        let b: Vec<f64> = (0..37).map(|i| (i as f64 * 0.3).cos()).collect();
        let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - naive).abs() < 1e-12);
    }
}
