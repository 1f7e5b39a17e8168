//! A guide's input (the device's state) and output (force, torque, stiffness).

use super::*;

/// One device sample. Arrays are fixed-size so that an evaluation never
/// allocates: a 2-D guide reads `position[0..2]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuideInput {
    /// Device position (a 2-D guide ignores `z`).
    pub position: [f64; 3],
    /// Device orientation `(w, x, y, z)`, needed by a 6-D guide, ignored by
    /// position-only ones. Normalized before use.
    pub orientation: Option<[f64; 4]>,
    /// Device velocity, for damping across the mean (none: no damping).
    pub velocity: Option<[f64; 3]>,
    /// Device angular velocity (world frame, rad/s), for rotational damping.
    pub angular_velocity: Option<[f64; 3]>,
    /// Phase found at the previous sample: the search stays within
    /// [`GuideConfig::window`] of it. None: search the whole curve.
    pub prev_phase: Option<f64>,
}

impl GuideInput {
    /// An input from a position of 2 or 3 values (`z = 0` for 2 values).
    pub fn at(position: &[f64]) -> Result<GuideInput> {
        let mut p = [0.0; 3];
        match position.len() {
            2 | 3 => p[..position.len()].copy_from_slice(position),
            n => {
                return Err(Error::invalid(
                    "position",
                    format!("expected 2 or 3 coordinates, got {n}"),
                ))
            }
        }
        Ok(GuideInput {
            position: p,
            ..GuideInput::default()
        })
    }

    /// With the previous phase.
    pub fn with_prev_phase(mut self, z: Option<f64>) -> Self {
        self.prev_phase = z;
        self
    }

    /// With an orientation `(w, x, y, z)`.
    pub fn with_orientation(mut self, q: [f64; 4]) -> Self {
        self.orientation = Some(q);
        self
    }

    /// With a velocity.
    pub fn with_velocity(mut self, v: [f64; 3]) -> Self {
        self.velocity = Some(v);
        self
    }
}

/// The result of [`Guide::eval`]. Fixed-size arrays; the accessor methods
/// return the meaningful parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuideOutput {
    /// Force on the device; the first [`Guide::positions`] entries are used.
    pub force: [f64; 3],
    /// Torque on the device (world frame); zero for a position-only guide.
    pub torque: [f64; 3],
    /// Phase `z*` of the closest point of the mean (pass it back as
    /// [`GuideInput::prev_phase`]).
    pub phase: f64,
    /// Eigen-stiffnesses across the mean, ascending (the first is the
    /// smallest): `stiffness[i]` acts along `directions[i]`, the principal
    /// directions of the position covariance projected on the plane normal to
    /// the mean's tangent at `z*`. `p - 1` of them are used (1 for a 2-D
    /// guide, 2 for 3-D and 6-D); `p` when the mean does not move at all
    /// (no tangent: a plain spring in every direction).
    pub stiffness: [f64; 3],
    /// Unit directions of [`GuideOutput::stiffness`] (position space).
    pub directions: [[f64; 3]; 3],
    /// How many entries of `stiffness` / `directions` are used.
    pub n_stiffness: usize,
    /// The smallest stiffness across the mean (`stiffness[0]`).
    pub min_stiffness: f64,
    /// The stiffness matrix `K = sum_i k_i n_i n_i^T` (row-major, `p x p` used):
    /// its diagonal is the stiffness along each position DoF, zero along the
    /// tangent.
    pub stiffness_matrix: [[f64; 3]; 3],
    /// Rotational eigen-stiffnesses, ascending (6-D guides; zero otherwise).
    pub rot_stiffness: [f64; 3],
    /// Unit tangent of the mean at `z*` (zero when the mean does not move).
    pub tangent: [f64; 3],
    /// Mean position at `z*`.
    pub mean: [f64; 3],
    /// Distance from the mean across the tangent, `|e_perp|`.
    pub distance: f64,
    /// Orientation error angle (radians) to the mean orientation at `z*` (6-D).
    pub angle: f64,
    /// True when the force or the torque was saturated.
    pub saturated: bool,
    /// Number of position DoFs `p` of the guide.
    pub positions: usize,
    /// True for a 6-D guide.
    pub orientation: bool,
}

impl GuideOutput {
    /// The force (`p` values).
    pub fn force(&self) -> &[f64] {
        &self.force[..self.positions]
    }

    /// The torque (3 values for a 6-D guide, none otherwise).
    pub fn torque(&self) -> &[f64] {
        if self.orientation {
            &self.torque
        } else {
            &[]
        }
    }

    /// The eigen-stiffnesses across the mean (ascending).
    pub fn stiffness(&self) -> &[f64] {
        &self.stiffness[..self.n_stiffness]
    }
}
