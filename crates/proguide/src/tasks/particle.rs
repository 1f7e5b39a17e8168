//! The point-particle task (SPEC §8.3, paper §5.2): a particle in the world
//! `[0, 10] x [0, 10]` moves from the fixed [`START`] through the hole of a
//! vertical wall to a goal.
//!
//! An environment `e = (x_c, y_c, x_g, y_g)` ([`ParticleEnv`]) places the wall
//! `x in [x_c - 1, x_c + 1]` over the full height, except the hole
//! `y in (y_c - 1, y_c + 1)`, and the goal `g = (x_g, y_g)`.

use crate::error::{check_finite, Error, Result};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The fixed start position `s` of every particle trajectory.
pub const START: [f64; 2] = [0.5, 5.0];

/// Half-width of the wall in x (the wall is `x in [x_c - 1, x_c + 1]`).
pub const WALL_HALF_WIDTH: f64 = 1.0;

/// Half-height of the hole in y (the hole is `y in (y_c - 1, y_c + 1)`).
pub const HOLE_HALF_HEIGHT: f64 = 1.0;

/// Size of the square world `[0, WORLD] x [0, WORLD]`.
pub const WORLD: f64 = 10.0;

/// One environment of the particle task: hole center `(xc, yc)` and goal `(xg, yg)`.
///
/// The environment vector used by the GP mapping (SPEC §4) is
/// `[xc, yc, xg, yg]`, in that order ([`ParticleEnv::to_vec`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParticleEnv {
    /// x coordinate of the hole center (the wall's center line).
    pub xc: f64,
    /// y coordinate of the hole center.
    pub yc: f64,
    /// x coordinate of the goal.
    pub xg: f64,
    /// y coordinate of the goal.
    pub yg: f64,
}

impl ParticleEnv {
    /// Build from an environment vector `[xc, yc, xg, yg]`.
    ///
    /// Errors (field `env`) if the length is not 4 or a value is not finite.
    /// The values are not required to lie in the sampling ranges of §8.3.
    pub fn from_slice(e: &[f64]) -> Result<Self> {
        if e.len() != 4 {
            return Err(Error::invalid(
                "env",
                format!(
                    "the particle task needs 4 values [xc, yc, xg, yg], got {}",
                    e.len()
                ),
            ));
        }
        check_finite("env", e)?;
        Ok(ParticleEnv {
            xc: e[0],
            yc: e[1],
            xg: e[2],
            yg: e[3],
        })
    }

    /// The environment vector `[xc, yc, xg, yg]`.
    pub fn to_vec(&self) -> Vec<f64> {
        vec![self.xc, self.yc, self.xg, self.yg]
    }

    /// The goal `g = (xg, yg)`.
    pub fn goal(&self) -> [f64; 2] {
        [self.xg, self.yg]
    }

    /// The center of the hole `c = (xc, yc)`.
    pub fn hole_center(&self) -> [f64; 2] {
        [self.xc, self.yc]
    }

    /// Signed distance of `p` to the wall, as in the authors' implementation
    /// (SPEC §8.3). Positive is free space, negative is inside the wall.
    ///
    /// With `x0 = xc - 1`, `x1 = xc + 1`, `ylo = yc - 1`, `yhi = yc + 1`:
    /// - left of the wall (`x <= x0`): `x0 - x` if `y` is outside the hole's
    ///   y-range, else the distance to the nearer hole corner `(x0, yc +- 1)`;
    /// - right of the wall (`x >= x1`): symmetric, `x - x1` or the distance to
    ///   the nearer corner `(x1, yc +- 1)`;
    /// - inside the wall's x-range (`x0 < x < x1`): `yhi - y` above the hole,
    ///   `y - ylo` below it (both negative: the wall boxes extend to infinity
    ///   in y, so the way out always points at the hole), and
    ///   `min(yhi - y, y - ylo)` inside the hole (positive).
    ///
    /// Equivalently, with `dx = max(x0 - x, x - x1)` and
    /// `dy = min(y - ylo, yhi - y)`: `sd = sqrt(dx^2 + max(dy, 0)^2)` if
    /// `dx >= 0`, else `sd = dy`.
    ///
    /// The function is continuous everywhere except across the wall's vertical
    /// faces outside the hole: at `x = x0` (outside the hole) it is 0, just
    /// inside it jumps to `-(y - yhi)` or `-(ylo - y)`. That is the authors'
    /// definition and is kept.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        let (x, y) = (p[0], p[1]);
        let dx = (self.xc - WALL_HALF_WIDTH - x).max(x - (self.xc + WALL_HALF_WIDTH));
        let dy = (y - (self.yc - HOLE_HALF_HEIGHT)).min(self.yc + HOLE_HALF_HEIGHT - y);
        if dx >= 0.0 {
            let dyp = dy.max(0.0);
            (dx * dx + dyp * dyp).sqrt()
        } else {
            dy
        }
    }

    /// Draw an environment uniformly from the ranges of SPEC §8.3:
    /// `2 <= xc <= 8`, `1 <= yc <= 9`, `xc + 1.5 <= xg <= 10`, `0 <= yg <= 10`
    /// (`xg` uniform given `xc`). Consumes four uniform draws, in the order
    /// `xc, yc, xg, yg`.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let xc = rng.random_range(2.0..=8.0);
        let yc = rng.random_range(1.0..=9.0);
        let xg = rng.random_range((xc + 1.5)..=WORLD);
        let yg = rng.random_range(0.0..=WORLD);
        ParticleEnv { xc, yc, xg, yg }
    }

    /// The two wall boxes as `(x0, y0, x1, y1)` clipped to the world
    /// `[0, 10]^2`, for plotting: `[lower box, upper box]`. A box may be
    /// degenerate (zero height) when the hole touches the world's border.
    pub fn wall_boxes(&self) -> [[f64; 4]; 2] {
        let x0 = (self.xc - WALL_HALF_WIDTH).clamp(0.0, WORLD);
        let x1 = (self.xc + WALL_HALF_WIDTH).clamp(0.0, WORLD);
        let ylo = (self.yc - HOLE_HALF_HEIGHT).clamp(0.0, WORLD);
        let yhi = (self.yc + HOLE_HALF_HEIGHT).clamp(0.0, WORLD);
        [[x0, 0.0, x1, ylo], [x0, yhi, x1, WORLD]]
    }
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

/// Minimum over `t` of [`ParticleEnv::signed_distance`] along a trajectory
/// given as separate x and y slices (`min_t sd(tau(t))`, the clearance of
/// SPEC §8.3).
///
/// Allocation-free and branch-free in the loop: the squared outside
/// distances and the inside distances are minimized separately (one `sqrt`
/// at the end), four lanes at a time. Returns `f64::INFINITY` for an empty
/// trajectory and NaN if any coordinate is NaN or infinite.
///
/// # Panics
/// If `xs` and `ys` have different lengths.
#[track_caller]
pub fn min_signed_distance(env: &ParticleEnv, xs: &[f64], ys: &[f64]) -> f64 {
    assert_eq!(
        xs.len(),
        ys.len(),
        "min_signed_distance: xs and ys must have the same length"
    );
    const L: usize = 4;
    let x0 = env.xc - WALL_HALF_WIDTH;
    let x1 = env.xc + WALL_HALF_WIDTH;
    let ylo = env.yc - HOLE_HALF_HEIGHT;
    let yhi = env.yc + HOLE_HALF_HEIGHT;
    let inf = f64::INFINITY;
    // min of dx^2 + max(dy,0)^2 over points outside the wall's x-range,
    // min of dy over points inside it, and a NaN guard (x - x is 0 for finite x).
    let mut out2 = [inf; L];
    let mut inside = [inf; L];
    let mut guard = [0.0f64; L];
    let step = |x: f64, y: f64, out2: &mut f64, inside: &mut f64, guard: &mut f64| {
        let dx = fast_max(x0 - x, x - x1);
        let dy = fast_min(y - ylo, yhi - y);
        let dyp = if dy > 0.0 { dy } else { 0.0 };
        let d2 = dx * dx + dyp * dyp;
        let is_out = dx >= 0.0;
        *out2 = fast_min(if is_out { d2 } else { inf }, *out2);
        *inside = fast_min(if is_out { inf } else { dy }, *inside);
        *guard += (x - x) + (y - y);
    };
    let xc = xs.chunks_exact(L);
    let yc = ys.chunks_exact(L);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (cx, cy) in xc.zip(yc) {
        for k in 0..L {
            step(cx[k], cy[k], &mut out2[k], &mut inside[k], &mut guard[k]);
        }
    }
    for (k, (&x, &y)) in xr.iter().zip(yr).enumerate() {
        step(x, y, &mut out2[k], &mut inside[k], &mut guard[k]);
    }
    let mut o = inf;
    let mut i = inf;
    let mut g = 0.0;
    for k in 0..L {
        o = fast_min(out2[k], o);
        i = fast_min(inside[k], i);
        g += guard[k];
    }
    fast_min(o.sqrt(), i) + g
}

/// [`min_signed_distance`] for a trajectory given as points (e.g. a
/// demonstration from [`particle_demonstrations`]). Not meant for hot loops.
pub fn min_signed_distance_points(env: &ParticleEnv, points: &[[f64; 2]]) -> f64 {
    points
        .iter()
        .map(|&p| env.signed_distance(p))
        .fold(f64::INFINITY, |m, v| if v.is_nan() || m.is_nan() { f64::NAN } else { m.min(v) })
}

