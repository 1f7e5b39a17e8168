//! A vertical wall with a rectangular hole in the plane (the particle task's
//! obstacle, paper §5.2), with the signed distance of the authors'
//! implementation.

/// A wall `x in [xc - half_width, xc + half_width]` over the full height of
/// the plane, except the hole `y in (yc - hole_half_height, yc + hole_half_height)`:
/// two boxes that extend to infinity in `y`.
///
/// The particle task uses `half_width = hole_half_height = 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallWithHole {
    /// x of the wall's center line (and of the hole center).
    pub xc: f64,
    /// y of the hole center.
    pub yc: f64,
    /// Half the wall's thickness in x.
    pub half_width: f64,
    /// Half the hole's height in y.
    pub hole_half_height: f64,
}

/// `a < b ? a : b` without `f64::min`'s NaN handling, so loops vectorize.
#[inline(always)]
fn fast_min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// `a > b ? a : b`, see [`fast_min`].
#[inline(always)]
fn fast_max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

impl WallWithHole {
    /// Signed distance of `p` to the wall, as in the authors' implementation.
    /// Positive is free space, negative is inside the wall.
    ///
    /// With `x0 = xc - half_width`, `x1 = xc + half_width`,
    /// `ylo = yc - hole_half_height`, `yhi = yc + hole_half_height`:
    /// - left of the wall (`x <= x0`): `x0 - x` if `y` is outside the hole's
    ///   y-range, else the distance to the nearer hole corner `(x0, ylo|yhi)`;
    /// - right of the wall (`x >= x1`): symmetric;
    /// - inside the wall's x-range (`x0 < x < x1`): `yhi - y` above the hole,
    ///   `y - ylo` below it (both negative: the wall boxes extend to infinity
    ///   in y, so the way out always points at the hole), and
    ///   `min(yhi - y, y - ylo)` inside the hole (positive).
    ///
    /// Equivalently, with `dx = max(x0 - x, x - x1)` and
    /// `dy = min(y - ylo, yhi - y)`: `sd = sqrt(dx^2 + max(dy, 0)^2)` if
    /// `dx >= 0`, else `sd = dy`.
    ///
    /// The function is continuous everywhere except across the wall's
    /// vertical faces outside the hole: at `x = x0` (outside the hole) it is
    /// 0, just inside it jumps to the vertical depth. That is the authors'
    /// definition and is kept.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        let (x, y) = (p[0], p[1]);
        let dx = (self.xc - self.half_width - x).max(x - (self.xc + self.half_width));
        let dy = (y - (self.yc - self.hole_half_height)).min(self.yc + self.hole_half_height - y);
        if dx >= 0.0 {
            let dyp = dy.max(0.0);
            (dx * dx + dyp * dyp).sqrt()
        } else {
            dy
        }
    }

    /// Minimum over `t` of [`WallWithHole::signed_distance`] along a
    /// trajectory given as separate x and y slices.
    ///
    /// Allocation-free and branch-free in the loop. Each point gets the
    /// monotone key `sd * |sd|` (`dx^2 + max(dy, 0)^2` outside the wall's
    /// x-range, `dy |dy|` inside it), so the loop needs no `sqrt`. The keys
    /// are minimized eight lanes at a time and converted back with one
    /// `sqrt` at the end. Returns `f64::INFINITY` for an empty trajectory and
    /// NaN if any coordinate is NaN or infinite.
    ///
    /// # Panics
    /// If `xs` and `ys` have different lengths.
    #[track_caller]
    pub fn min_signed_distance(&self, xs: &[f64], ys: &[f64]) -> f64 {
        assert_eq!(
            xs.len(),
            ys.len(),
            "min_signed_distance: xs and ys must have the same length"
        );
        min_sd(self, xs, ys)
    }

    /// [`WallWithHole::min_signed_distance`] for a trajectory given as
    /// points. Not meant for hot loops.
    pub fn min_signed_distance_points(&self, points: &[[f64; 2]]) -> f64 {
        points
            .iter()
            .map(|&p| self.signed_distance(p))
            .fold(f64::INFINITY, |m, v| {
                if v.is_nan() || m.is_nan() {
                    f64::NAN
                } else {
                    m.min(v)
                }
            })
    }

    /// The two wall boxes as `(x0, y0, x1, y1)` clipped to `[lo, hi]^2`, for
    /// plotting: `[lower box, upper box]`. A box may be degenerate (zero
    /// height) when the hole touches the border.
    pub fn boxes_within(&self, lo: f64, hi: f64) -> [[f64; 4]; 2] {
        let x0 = (self.xc - self.half_width).clamp(lo, hi);
        let x1 = (self.xc + self.half_width).clamp(lo, hi);
        let ylo = (self.yc - self.hole_half_height).clamp(lo, hi);
        let yhi = (self.yc + self.hole_half_height).clamp(lo, hi);
        [[x0, lo, x1, ylo], [x0, yhi, x1, hi]]
    }
}

crate::simd::dispatch_wide! {
    /// [`WallWithHole::min_signed_distance`], compiled for wider vectors
    /// where available. Only min/max, +, - and * appear (no fused
    /// multiply-add), so every copy gives bit-identical results.
    fn min_sd(w: &WallWithHole, xs: &[f64], ys: &[f64]) -> f64 = min_sd_body;
    features: ["avx512f", "avx2"]
}

/// The body of [`WallWithHole::min_signed_distance`] (inlined into each
/// feature-specific copy).
#[inline(always)]
fn min_sd_body(w: &WallWithHole, xs: &[f64], ys: &[f64]) -> f64 {
    const L: usize = crate::simd::LANES;
    let x0 = w.xc - w.half_width;
    let x1 = w.xc + w.half_width;
    let ylo = w.yc - w.hole_half_height;
    let yhi = w.yc + w.hole_half_height;
    #[inline(always)]
    fn key(x: f64, y: f64, x0: f64, x1: f64, ylo: f64, yhi: f64) -> f64 {
        let dx = fast_max(x0 - x, x - x1);
        let dy = fast_min(y - ylo, yhi - y);
        let dyp = fast_max(dy, 0.0);
        let out = dx * dx + dyp * dyp;
        let inside = dy * dy.abs();
        if dx >= 0.0 {
            out
        } else {
            inside
        }
    }
    let mut acc = [f64::INFINITY; L];
    // 0 * v is 0 for finite v and NaN for NaN or infinite v: the guard sum
    // makes the result NaN for bad input (the minimum alone would skip NaN).
    let mut guard = [0.0f64; L];
    let xc = xs.chunks_exact(L);
    let yc = ys.chunks_exact(L);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (cx, cy) in xc.zip(yc) {
        for k in 0..L {
            acc[k] = fast_min(key(cx[k], cy[k], x0, x1, ylo, yhi), acc[k]);
            guard[k] += 0.0 * cx[k] + 0.0 * cy[k];
        }
    }
    for (k, (&x, &y)) in xr.iter().zip(yr).enumerate() {
        acc[k] = fast_min(key(x, y, x0, x1, ylo, yhi), acc[k]);
        guard[k] += 0.0 * x + 0.0 * y;
    }
    // The guard is a NaN flag (each lane 0 or NaN), not a numeric sum: its
    // order cannot change the result, and the plain fold keeps this loop as
    // fast as it was (the lane tree of `sum_lanes` here, like a tree for the
    // minimum, made the particle task's PRO about 1.3 times slower).
    let m = crate::simd::min_lanes(acc, fast_min) + guard.iter().sum::<f64>();
    if m.is_nan() {
        f64::NAN
    } else if m >= 0.0 {
        m.sqrt()
    } else {
        -(-m).sqrt()
    }
}
