//! The hot loops of the objectives: distances over a trajectory, eight
//! time steps at a time (see [`crate::simd`]), and the view of one
//! trajectory inside a batch workspace.

use super::*;

dispatch_wide! {
/// `(1/T) sum_t |(xs[t], ys[t]) - (from + z_t (to - from))|` with
/// `z_t = t / (T - 1)`: the 2-D `DirectPath` term. The distances are computed
/// and accumulated 8 lanes at a time (packed square roots, 8 independent
/// partial sums combined by [`sum_lanes`] in this sum's own lane order, then
/// the remainder): the same
/// value as the per-step sum up to rounding (a few ulps), and the same bits
/// on every machine and thread count.
pub(super) fn mean_dist_direct_2d(xs: &[f64], ys: &[f64], from: &[f64], to: &[f64]) -> f64 = direct_2d_body;
    features: ["avx512f", "avx2"]
}

#[inline(always)]
pub(super) fn direct_2d_body(xs: &[f64], ys: &[f64], from: &[f64], to: &[f64]) -> f64 {
    const L: usize = LANES;
    const LANE: [f64; L] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    let n = xs.len().min(ys.len());
    if n == 0 {
        return f64::NAN;
    }
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let (fx, fy) = (from[0], from[1]);
    let (gx, gy) = (to[0] - fx, to[1] - fy);
    // z_t = t * (1 / (T - 1)): one rounding more than the division, no divide in the loop.
    let step = if n <= 1 { 0.0 } else { 1.0 / (n - 1) as f64 };
    let mut acc = [0.0; L];
    let mut base = 0.0f64; // the chunk's first step as f64, exact
    for (x, y) in xs.chunks_exact(L).zip(ys.chunks_exact(L)) {
        for l in 0..L {
            let z = (base + LANE[l]) * step;
            let dx = x[l] - (fx + z * gx);
            let dy = y[l] - (fy + z * gy);
            acc[l] += (dx * dx + dy * dy).sqrt();
        }
        base += L as f64;
    }
    // Lanes 1 and 2 (and 5 and 6) are handed over swapped, so the helper's
    // tree adds ((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7)): this
    // sum's results stay bit for bit what they were. (In the natural lane
    // order its last bits change, and the arm's self-improvement loop,
    // which adds this term to every objective, amplifies them.)
    let mut total = sum_lanes([
        acc[0], acc[2], acc[1], acc[3], acc[4], acc[6], acc[5], acc[7],
    ]);
    for t in n - n % L..n {
        let z = t as f64 * step;
        let dx = xs[t] - (fx + z * gx);
        let dy = ys[t] - (fy + z * gy);
        total += (dx * dx + dy * dy).sqrt();
    }
    total / n as f64
}

/// `min_t |(xs[t], ys[t]) - p|` without bounds checks in the loop (8 lanes;
/// the comparison form compiles to packed minimum instructions).
#[inline]
pub(super) fn min_dist_2d(xs: &[f64], ys: &[f64], p: &[f64]) -> f64 {
    const L: usize = LANES;
    let (px, py) = (p[0], p[1]);
    let n = xs.len().min(ys.len());
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let mut best = [f64::INFINITY; L];
    let xc = xs.chunks_exact(L);
    let yc = ys.chunks_exact(L);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (x, y) in xc.zip(yc) {
        for l in 0..L {
            let dx = x[l] - px;
            let dy = y[l] - py;
            let d = dx * dx + dy * dy;
            best[l] = if d < best[l] { d } else { best[l] };
        }
    }
    // The lanes hold sums of squares (never NaN, never -0.0): any order of
    // the minimum gives the same bits.
    let mut b = min_lanes(best, |v, b| if v < b { v } else { b });
    for (x, y) in xr.iter().zip(yr) {
        let dx = x - px;
        let dy = y - py;
        let d = dx * dx + dy * dy;
        b = if d < b { d } else { b };
    }
    b.sqrt()
}

#[inline]
pub(super) fn for_dofs(n: usize, dofs: &Option<Vec<usize>>, mut f: impl FnMut(usize)) {
    match dofs {
        None => (0..n).for_each(&mut f),
        Some(ds) => ds.iter().copied().for_each(f),
    }
}

#[inline]
pub(super) fn dist2_all(v: &View<'_>, t: usize, p: &[f64]) -> f64 {
    let mut s = 0.0;
    for (d, pd) in p.iter().enumerate() {
        let x = v.at(t, d) - pd;
        s += x * x;
    }
    s
}

#[inline]
pub(super) fn dist2_sel(v: &View<'_>, t: usize, ds: &[usize], p: &[f64]) -> f64 {
    let mut s = 0.0;
    for (&d, pd) in ds.iter().zip(p) {
        let x = v.at(t, d) - pd;
        s += x * x;
    }
    s
}

dispatch_wide! {
/// `min_t |tau(t) - p|^2` over the first `full` rows, all DoFs: eight time
/// steps at a time, compiled for the widest vector unit available (the
/// same operations in the same order per time step as [`dist2_all`], so the
/// result is bit-identical to the plain loop).
pub(super) fn min_dist2_all(v: &View<'_>, full: usize, p: &[f64]) -> f64 = min_dist2_body;
    features: ["avx512f", "avx2"]
}

#[inline(always)]
pub(super) fn min_dist2_body(v: &View<'_>, full: usize, p: &[f64]) -> f64 {
    const L: usize = LANES;
    let mut acc = [f64::INFINITY; L];
    let mut t = 0;
    while t + L <= full {
        let mut s = [0.0f64; L];
        for (d, pd) in p.iter().enumerate() {
            let off = d * v.stride + t;
            let plane: &[f64; L] = v.data[off..off + L].try_into().expect("8 steps");
            for k in 0..L {
                let x = plane[k] - pd;
                s[k] += x * x;
            }
        }
        for k in 0..L {
            acc[k] = acc[k].min(s[k]);
        }
        t += L;
    }
    let mut best = min_lanes(acc, f64::min);
    for t in t..full {
        best = best.min(dist2_all(v, t, p));
    }
    best
}

#[inline]
pub(super) fn dist_all(v: &View<'_>, t: usize, p: &[f64]) -> f64 {
    dist2_all(v, t, p).sqrt()
}

/// A read-only view of one trajectory inside a batch workspace: DoF `d` at
/// row `t` is `data[d * stride + t]`.
pub(super) struct View<'a> {
    pub(super) data: &'a [f64],
    pub(super) stride: usize,
    pub(super) dofs: usize,
}

impl View<'_> {
    #[inline]
    pub(super) fn at(&self, t: usize, d: usize) -> f64 {
        self.data[d * self.stride + t]
    }
    #[inline]
    pub(super) fn plane(&self, d: usize, len: usize) -> &[f64] {
        &self.data[d * self.stride..d * self.stride + len]
    }
}
