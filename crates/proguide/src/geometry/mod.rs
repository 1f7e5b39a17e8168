//! Shapes and signed distances, below the objectives and the tasks.
//!
//! - [`WallWithHole`]: the particle task's wall with a hole (paper §5.2) and
//!   the signed distance of the authors' implementation.
//! - [`shapes`]: rectangles, boxes, vertical cylinders, capsules and oriented
//!   boxes with exact distances and a separating-axis overlap test, for the
//!   arm (links as capsules around a cylinder, paper §5.3) and the beam
//!   through a window (paper §5.1).

pub mod shapes;
mod wall;

pub use shapes::{Aabb, Capsule, Cylinder, OrientedBox, Rect};
pub use wall::WallWithHole;

/// Half the thickness of the particle task's wall (its `x` extent is
/// `x_c +- 1`).
pub const WALL_HALF_WIDTH: f64 = 1.0;

/// Half the height of the particle task's hole (`y in (y_c - 1, y_c + 1)`).
pub const HOLE_HALF_HEIGHT: f64 = 1.0;
