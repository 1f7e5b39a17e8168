//! The point-particle task (docs/tasks.md, paper §5.2): a particle in the world
//! `[0, 10] x [0, 10]` moves from a start through the hole of a vertical
//! wall to a goal.
//!
//! An environment ([`ParticleEnv`]) places the wall
//! `x in [x_c - 1, x_c + 1]` over the full height, except the hole
//! `y in (y_c - 1, y_c + 1)`, and the goal `g = (x_g, y_g)`. Two layouts of
//! the environment vector ([`StartLayout`]):
//! - fixed start (the default): `e = (x_c, y_c, x_g, y_g)`, start
//!   `s = (0.5, 5)` ([`START`]);
//! - free start (the authors' own layout): `e = (x_s, y_s, x_c, y_c, x_g, y_g)`,
//!   the start drawn with `x_s in [0, x_c - 1.5]`, `y_s in [0, 10]`.

use crate::demonstrator::Demonstrator;
use crate::error::{check_finite, Error, Result};
use crate::geometry::WallWithHole;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The fixed start position `s` of the fixed-start layout.
pub const START: [f64; 2] = [0.5, 5.0];

pub use crate::geometry::{HOLE_HALF_HEIGHT, WALL_HALF_WIDTH};

/// Size of the square world `[0, WORLD] x [0, WORLD]`.
pub const WORLD: f64 = 10.0;

/// Smallest distance between a free start and the hole center in `x`
/// (`x_s <= x_c - 1.5`, half a unit in front of the wall).
pub const START_MARGIN: f64 = 1.5;

mod demos;
mod task;
pub use demos::*;
pub use task::*;

/// Which environment vector the particle task uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartLayout {
    /// `e = (x_c, y_c, x_g, y_g)`, start fixed at [`START`].
    #[default]
    Fixed,
    /// `e = (x_s, y_s, x_c, y_c, x_g, y_g)`, start drawn with the environment.
    Free,
}

impl StartLayout {
    /// `"fixed"` or `"free"`.
    pub fn name(&self) -> &'static str {
        match self {
            StartLayout::Fixed => "fixed",
            StartLayout::Free => "free",
        }
    }

    /// Length of the environment vector: 4 or 6.
    pub fn env_dim(&self) -> usize {
        match self {
            StartLayout::Fixed => 4,
            StartLayout::Free => 6,
        }
    }

    /// The names of the environment vector's entries, in order.
    pub fn env_names(&self) -> Vec<String> {
        let names: &[&str] = match self {
            StartLayout::Fixed => &["xc", "yc", "xg", "yg"],
            StartLayout::Free => &["xs", "ys", "xc", "yc", "xg", "yg"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }

    /// The sampling range of each entry (for a free start, `x_s`'s upper
    /// bound depends on `x_c`: the widest range `[0, 8 - 1.5]` is given).
    pub fn env_ranges(&self) -> Vec<[f64; 2]> {
        let base = [[2.0, 8.0], [1.0, 9.0], [3.5, WORLD], [0.0, WORLD]];
        match self {
            StartLayout::Fixed => base.to_vec(),
            StartLayout::Free => {
                let mut v = vec![[0.0, 8.0 - START_MARGIN], [0.0, WORLD]];
                v.extend(base);
                v
            }
        }
    }
}

/// One environment of the particle task: start, hole center `(xc, yc)` and
/// goal `(xg, yg)`.
///
/// The environment vector used by the GP mapping (docs/math.md) is
/// `[xc, yc, xg, yg]` (fixed start) or `[xs, ys, xc, yc, xg, yg]` (free
/// start), see [`ParticleEnv::to_vec`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParticleEnv {
    /// The start `s` ([`START`] in the fixed layout).
    pub start: [f64; 2],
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
    /// An environment with the fixed start [`START`].
    pub const fn fixed(xc: f64, yc: f64, xg: f64, yg: f64) -> Self {
        ParticleEnv {
            start: START,
            xc,
            yc,
            xg,
            yg,
        }
    }

    /// Build from an environment vector in the given layout:
    /// `[xc, yc, xg, yg]` or `[xs, ys, xc, yc, xg, yg]`.
    ///
    /// Errors (field `env`) if the length does not match the layout or a
    /// value is not finite. The values are not required to lie in the
    /// sampling ranges.
    pub fn from_layout(e: &[f64], layout: StartLayout) -> Result<Self> {
        if e.len() != layout.env_dim() {
            return Err(Error::invalid(
                "env",
                format!(
                    "the particle task with a {} start needs {} values [{}], got {}",
                    layout.name(),
                    layout.env_dim(),
                    layout.env_names().join(", "),
                    e.len()
                ),
            ));
        }
        check_finite("env", e)?;
        Ok(match layout {
            StartLayout::Fixed => ParticleEnv::fixed(e[0], e[1], e[2], e[3]),
            StartLayout::Free => ParticleEnv {
                start: [e[0], e[1]],
                xc: e[2],
                yc: e[3],
                xg: e[4],
                yg: e[5],
            },
        })
    }

    /// Build from an environment vector `[xc, yc, xg, yg]` (fixed start).
    ///
    /// Errors (field `env`) if the length is not 4 or a value is not finite.
    pub fn from_slice(e: &[f64]) -> Result<Self> {
        Self::from_layout(e, StartLayout::Fixed)
    }

    /// The environment vector `[xc, yc, xg, yg]` (the fixed layout; the
    /// start is left out).
    pub fn to_vec(&self) -> Vec<f64> {
        vec![self.xc, self.yc, self.xg, self.yg]
    }

    /// The environment vector in `layout`.
    pub fn to_layout(&self, layout: StartLayout) -> Vec<f64> {
        match layout {
            StartLayout::Fixed => self.to_vec(),
            StartLayout::Free => vec![
                self.start[0],
                self.start[1],
                self.xc,
                self.yc,
                self.xg,
                self.yg,
            ],
        }
    }

    /// The goal `g = (xg, yg)`.
    pub fn goal(&self) -> [f64; 2] {
        [self.xg, self.yg]
    }

    /// The center of the hole `c = (xc, yc)`.
    pub fn hole_center(&self) -> [f64; 2] {
        [self.xc, self.yc]
    }

    /// The wall with its hole ([`WallWithHole`], half sizes
    /// [`WALL_HALF_WIDTH`] and [`HOLE_HALF_HEIGHT`]).
    #[inline]
    pub fn wall(&self) -> WallWithHole {
        WallWithHole {
            xc: self.xc,
            yc: self.yc,
            half_width: WALL_HALF_WIDTH,
            hole_half_height: HOLE_HALF_HEIGHT,
        }
    }

    /// Signed distance of `p` to the wall ([`WallWithHole::signed_distance`],
    /// the authors' definition). Positive is free space, negative is inside
    /// the wall.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        self.wall().signed_distance(p)
    }

    /// Draw an environment uniformly from the ranges of docs/tasks.md:
    /// `2 <= xc <= 8`, `1 <= yc <= 9`, `xc + 1.5 <= xg <= 10`, `0 <= yg <= 10`
    /// (`xg` uniform given `xc`), start [`START`]. Consumes four uniform
    /// draws, in the order `xc, yc, xg, yg`.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let xc = rng.random_range(2.0..=8.0);
        let yc = rng.random_range(1.0..=9.0);
        let xg = rng.random_range((xc + 1.5)..=WORLD);
        let yg = rng.random_range(0.0..=WORLD);
        ParticleEnv::fixed(xc, yc, xg, yg)
    }

    /// Draw an environment in `layout`: [`ParticleEnv::sample`], then for a
    /// free start two more uniform draws `xs in [0, xc - 1.5]`,
    /// `ys in [0, 10]`.
    pub fn sample_layout<R: Rng + ?Sized>(rng: &mut R, layout: StartLayout) -> Self {
        let mut e = Self::sample(rng);
        if layout == StartLayout::Free {
            let xs = rng.random_range(0.0..=(e.xc - START_MARGIN));
            let ys = rng.random_range(0.0..=WORLD);
            e.start = [xs, ys];
        }
        e
    }

    /// The two wall boxes as `(x0, y0, x1, y1)` clipped to the world
    /// `[0, 10]^2`, for plotting: `[lower box, upper box]`. A box may be
    /// degenerate (zero height) when the hole touches the world's border.
    pub fn wall_boxes(&self) -> [[f64; 4]; 2] {
        self.wall().boxes_within(0.0, WORLD)
    }
}

/// Minimum over `t` of the signed distance to the wall along a trajectory
/// given as separate x and y slices (the clearance `min_t sd(tau(t))`); see
/// [`WallWithHole::min_signed_distance`].
///
/// # Panics
/// If `xs` and `ys` have different lengths.
#[track_caller]
pub fn min_signed_distance(env: &ParticleEnv, xs: &[f64], ys: &[f64]) -> f64 {
    env.wall().min_signed_distance(xs, ys)
}

/// [`min_signed_distance`] for a trajectory given as points (e.g. a
/// demonstration from [`particle_demonstrations`]). Not meant for hot loops.
pub fn min_signed_distance_points(env: &ParticleEnv, points: &[[f64; 2]]) -> f64 {
    env.wall().min_signed_distance_points(points)
}

/// Probability that a simulated demonstration includes the waypoint at the
/// hole's exit `(xc + 1, yc)` (see [`particle_demonstrations`]).
pub const EXIT_WAYPOINT_PROBABILITY: f64 = 0.3;

#[cfg(test)]
mod tests;
