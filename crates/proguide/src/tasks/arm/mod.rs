//! The 7-DoF arm task (paper §5.3, Figs. 2, 9, 10): a KUKA LBR iiwa 14 with
//! its base at the origin of a table (`z = 0`) moves a tool, pointing down,
//! from a fixed start to a target on the table around a cylinder standing on
//! it.
//!
//! - The tool tip is [`TOOL_LENGTH`] (0.225 m: a 0.045 m flange and a 0.18 m
//!   tool) beyond the link-7 frame along its z axis and moves at the fixed
//!   height [`TIP_HEIGHT`] (0.25 m), the tool axis pointing down.
//! - Start `s = (0.45, −0.30)` ([`START`]); the cylinder (radius 0.04 m,
//!   height 0.30 m) at `p = (x_p, y_p)`, the target `g = (x_g, y_g)`, both in
//!   the table region `x ∈ [0.40, 0.70]`, `y ∈ [−0.35, 0.35]` ([`TABLE`]).
//!   The environment vector is `e = (x_p, y_p, x_g, y_g)` ([`ArmEnv`]).
//! - The ProMP is over the tool tip's `(x, y)`, `T = 100`, `N = 10` per DoF.
//! - The objectives (paper §5.3): `o1 = |tau(0) − s| + d`,
//!   `o2 = max(−min_t |tau(t) − p|, −0.2) + d`, `o3 = |tau(T) − g| + d`, with
//!   `d = (1/T) sum_t |tau(t) − tau_direct(t)|` the mean distance to the
//!   direct path from `s` to `g`; `beta = 200`, at most 50 PRO iterations of
//!   100 samples; the GP kernel `alpha = 1`.
//! - The success test ([`ArmTask::check`]): tool-tip start and end errors at
//!   most 0.02 m, tool tip at least 0.10 m from the cylinder's axis at every
//!   step, the inverse kinematics feasible along the whole path within the
//!   joint limits (position error ≤ 1 mm, tool axis within 1° of down), and
//!   no link capsule (between consecutive joint origins, radius 0.07 m; the
//!   tool, radius 0.02 m) intersecting the cylinder. The IK and capsule part
//!   is only run on mean trajectories (the loop's inferences and PRO's
//!   results, the held-out set), never inside PRO.
//!
//! Data: 20 demonstrated environments × 3 simulated kinesthetic
//! demonstrations ([`arm_demonstrations`]), and prior-knowledge ProMPs on a
//! grid of cylinder and target positions ([`prior_grid`]) whose mean is the
//! direct path and whose variance is the demonstrations' average per weight
//! ([`arm_initial_dataset`]).

use crate::demonstrator::Demonstrator;
use crate::error::{check_finite, Error, Result};
use crate::geometry::{Capsule, Cylinder};
use crate::robot::{Chain, IkConfig, IkPath, IkSolver, IkTarget};
use nalgebra::Vector3;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The fixed start `s` of the tool tip on the table (m).
pub const START: [f64; 2] = [0.45, -0.30];
/// Height of the tool tip above the table (m).
pub const TIP_HEIGHT: f64 = 0.25;
/// Tool length beyond the link-7 frame along its z axis (m).
pub const TOOL_LENGTH: f64 = crate::robot::ARM_TOOL_LENGTH;
/// Radius of the cylinder (m).
pub const CYLINDER_RADIUS: f64 = 0.04;
/// Height of the cylinder, standing on the table (m).
pub const CYLINDER_HEIGHT: f64 = 0.30;
/// The table region of the cylinder and the target: `[[x_min, x_max], [y_min, y_max]]` (m).
pub const TABLE: [[f64; 2]; 2] = [[0.40, 0.70], [-0.35, 0.35]];
/// Environments whose cylinder and target are closer than this, or whose
/// cylinder is closer than this to the start, are excluded (m).
pub const MIN_SEPARATION: f64 = 0.10;

/// The virtual guide's re-acquisition distance for the arm (m,
/// `GuideConfig::reacquire`): an operator who has cut across a loop or hook
/// of the mean more than this far from it picks the mean up ahead. Without
/// it (seed 0, 100 trials of the teleoperation study, the arm model of
/// `reproduce all`, the guides as inferred) 8 guided trials stalled behind
/// such loops, held 5–7 cm short of the target; with it 1.
pub const GUIDE_REACQUIRE: f64 = 0.03;

/// The virtual guide's end capture for the arm (m, `GuideConfig::end_capture`):
/// half of [`MIN_SEPARATION`], the smallest distance between the target and
/// the cylinder's axis, so the captured region keeps 0.05 m from the axis.
/// Without it (seed 0, 100 trials of the teleoperation study) 5 guided
/// trials ended held 2–6 cm from the target where the mode's mean, ended on
/// the target, hooks past it first; with it none.
pub const GUIDE_END_CAPTURE: f64 = 0.5 * MIN_SEPARATION;

/// Both guide lengths of the arm ([`crate::task::Task::guide_lengths`]).
pub const GUIDE_LENGTHS: crate::task::GuideLengths = crate::task::GuideLengths {
    reacquire: GUIDE_REACQUIRE,
    end_capture: GUIDE_END_CAPTURE,
};
/// The clip of `o2`: distances to the cylinder beyond it earn nothing more (m).
pub const CLEARANCE_CLIP: f64 = 0.2;
/// Grid points per coordinate of the prior-knowledge grid.
pub const GRID_POINTS: usize = 7;
/// Demonstrated environments.
pub const DEMO_ENVIRONMENTS: usize = 20;
/// Demonstrations per demonstrated environment.
pub const DEMOS_PER_ENVIRONMENT: usize = 3;
/// A home posture of the iiwa from which the start configuration is solved
/// (elbow up, the tool roughly down over the table).
pub const HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];

/// A home posture of the Franka Panda from which its start configuration is
/// solved (the panda offers the task's table too, for `plan --robot panda`).
pub const PANDA_HOME: [f64; 7] = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];

/// Names of the environment vector's entries.
pub const ENV_NAMES: [&str; 4] = ["xp", "yp", "xg", "yg"];

mod demos;
mod robot;
mod task;
pub use demos::*;
pub use robot::*;
pub use task::*;

/// One environment of the arm task: the cylinder's axis `p = (x_p, y_p)`
/// and the target `g = (x_g, y_g)` on the table; the vector is
/// `e = (x_p, y_p, x_g, y_g)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmEnv {
    /// The cylinder's axis position `p`.
    pub obstacle: [f64; 2],
    /// The target `g`.
    pub goal: [f64; 2],
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl ArmEnv {
    /// `e = (x_p, y_p, x_g, y_g)`.
    pub const fn new(xp: f64, yp: f64, xg: f64, yg: f64) -> Self {
        ArmEnv {
            obstacle: [xp, yp],
            goal: [xg, yg],
        }
    }

    /// Build from `e = (x_p, y_p, x_g, y_g)`. Errors (field `env`) if the
    /// length is not 4 or a value is not finite. The values are not required
    /// to lie on the table.
    pub fn from_slice(e: &[f64]) -> Result<Self> {
        if e.len() != 4 {
            return Err(Error::invalid(
                "env",
                format!(
                    "the arm task needs 4 values [xp, yp, xg, yg], got {}",
                    e.len()
                ),
            ));
        }
        check_finite("env", e)?;
        Ok(ArmEnv::new(e[0], e[1], e[2], e[3]))
    }

    /// The vector `[x_p, y_p, x_g, y_g]`.
    pub fn to_vec(&self) -> Vec<f64> {
        vec![
            self.obstacle[0],
            self.obstacle[1],
            self.goal[0],
            self.goal[1],
        ]
    }

    /// Whether the environment is admissible (the rules of the grid and of
    /// the random environments): cylinder and target at least
    /// [`MIN_SEPARATION`] apart, and the cylinder at least that far from
    /// [`START`] (with a 1e-9 m tolerance, so grid pairs exactly 0.1 m apart
    /// are kept despite rounding).
    pub fn admissible(&self) -> bool {
        let tol = 1e-9;
        dist(self.obstacle, self.goal) >= MIN_SEPARATION - tol
            && dist(self.obstacle, START) >= MIN_SEPARATION - tol
    }

    /// Whether both positions lie in the table region [`TABLE`].
    pub fn on_table(&self) -> bool {
        let inside = |p: [f64; 2]| {
            (TABLE[0][0]..=TABLE[0][1]).contains(&p[0])
                && (TABLE[1][0]..=TABLE[1][1]).contains(&p[1])
        };
        inside(self.obstacle) && inside(self.goal)
    }

    /// Draw an environment uniformly over the table region, rejecting
    /// inadmissible ones ([`ArmEnv::admissible`]). Each attempt consumes four
    /// uniform draws, in the order `x_p, y_p, x_g, y_g`.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        loop {
            let xp = rng.random_range(TABLE[0][0]..=TABLE[0][1]);
            let yp = rng.random_range(TABLE[1][0]..=TABLE[1][1]);
            let xg = rng.random_range(TABLE[0][0]..=TABLE[0][1]);
            let yg = rng.random_range(TABLE[1][0]..=TABLE[1][1]);
            let e = ArmEnv::new(xp, yp, xg, yg);
            if e.admissible() {
                return e;
            }
        }
    }

    /// The cylinder as a solid ([`Cylinder`]) standing on the table.
    pub fn cylinder(&self) -> Cylinder {
        Cylinder {
            axis: self.obstacle,
            base: 0.0,
            height: CYLINDER_HEIGHT,
            radius: CYLINDER_RADIUS,
        }
    }

    /// The direct path `tau_direct(t) = s + z_t (g − s)`, `z_t = t / (T − 1)`,
    /// as `steps` points.
    pub fn direct_path(&self, steps: usize) -> Vec<[f64; 2]> {
        (0..steps)
            .map(|t| {
                let z = crate::basis::phase(t, steps);
                [
                    START[0] + z * (self.goal[0] - START[0]),
                    START[1] + z * (self.goal[1] - START[1]),
                ]
            })
            .collect()
    }
}

/// The prior-knowledge grid (paper §5.3): [`GRID_POINTS`] positions per
/// coordinate evenly spaced over the table region (corners included) for the
/// cylinder and for the target, `7⁴ = 2401` combinations, of which the
/// inadmissible ones ([`ArmEnv::admissible`]) are excluded: 1990 remain (the
/// paper had 2004). Order: `x_p`, `y_p`, `x_g`, `y_g`, the last fastest.
pub fn prior_grid() -> Vec<ArmEnv> {
    let axis = |r: [f64; 2]| -> Vec<f64> {
        (0..GRID_POINTS)
            .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (GRID_POINTS - 1) as f64)
            .collect()
    };
    let (xs, ys) = (axis(TABLE[0]), axis(TABLE[1]));
    let mut out = Vec::new();
    for &xp in &xs {
        for &yp in &ys {
            for &xg in &xs {
                for &yg in &ys {
                    let e = ArmEnv::new(xp, yp, xg, yg);
                    if e.admissible() {
                        out.push(e);
                    }
                }
            }
        }
    }
    out
}

/// Settings of the arm task (paper §5.3); every field has the paper's value
/// (or the success test's) as default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmSettings {
    /// PRO settings (keys `beta`, `samples`, ...): `beta = 200`, `S = 100`,
    /// at most 50 iterations, `S_rel = 100`, `sigma_rel^2 = 1e-6` m² per
    /// weight (the weights are positions in metres), `z_rel = 0` (the
    /// paper's Algorithm 1), a diagonal covariance.
    #[serde(flatten)]
    pub pro: crate::settings::ProSettings,
    /// ProMP fit and shape (keys `steps`, `basis`, `width`, `ridge`,
    /// `phase`): `T = 100`, `N = 10`, the default width, ridge `1e-6`,
    /// samples placed by index.
    #[serde(flatten)]
    pub fit: crate::promp::FitConfig,
    /// Start and end tolerance of the success test (0.02 m).
    pub tolerance: f64,
    /// Smallest tool-tip distance to the cylinder's axis (0.10 m).
    pub min_axis_distance: f64,
    /// Largest IK position error along the path (1e-3 m).
    pub ik_position_tolerance: f64,
    /// Largest angle between the tool axis and the vertical (1°, in degrees).
    pub ik_axis_tolerance_deg: f64,
    /// Radius of the link capsules (0.07 m).
    pub link_radius: f64,
    /// Radius of the tool capsule (0.02 m).
    pub tool_radius: f64,
}

impl Default for ArmSettings {
    fn default() -> Self {
        ArmSettings {
            pro: crate::settings::ProSettings {
                beta: 200.0,
                samples: 100,
                max_iterations: 50,
                relevance_samples: 100,
                sigma_rel2: 1e-6,
                z_rel: 0.0,
                epsilon: None,
                cov: crate::optimizer::CovChoice::Diag,
            },
            fit: crate::promp::FitConfig {
                steps: 100,
                basis: 10,
                ..Default::default()
            },
            tolerance: 0.02,
            min_axis_distance: 0.10,
            ik_position_tolerance: 1e-3,
            ik_axis_tolerance_deg: 1.0,
            link_radius: 0.07,
            tool_radius: 0.02,
        }
    }
}

impl ArmSettings {
    /// Check every field (errors name it): the fit settings
    /// ([`crate::promp::FitConfig::check`]: `steps >= 2`, the basis, the
    /// ridge), the PRO settings ([`crate::settings::ProSettings::validate`]),
    /// and positive tolerances and radii. Run it before anything is built
    /// from the settings ([`ArmTask::new`] does).
    pub fn validate(&self) -> Result<()> {
        self.fit.check()?;
        self.pro.validate()?;
        for (name, v) in [
            ("tolerance", self.tolerance),
            ("min_axis_distance", self.min_axis_distance),
            ("ik_position_tolerance", self.ik_position_tolerance),
            ("ik_axis_tolerance_deg", self.ik_axis_tolerance_deg),
            ("link_radius", self.link_radius),
            ("tool_radius", self.tool_radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be a positive number, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The default settings with the ProMP shape of a model (`T`, `N`,
    /// width): the task a model of the arm was trained for, to score or
    /// plan with it.
    pub fn for_shape(shape: &crate::mapping::PrompShape) -> ArmSettings {
        let d = ArmSettings::default();
        ArmSettings {
            fit: crate::promp::FitConfig {
                steps: shape.steps,
                basis: shape.basis.n,
                width: Some(shape.basis.width),
                ..d.fit
            },
            ..d
        }
    }

    /// The demonstration fit settings (`T`, `N`, width, ridge, phase rule).
    pub fn fit_config(&self) -> crate::promp::FitConfig {
        self.fit.clone()
    }
}

#[cfg(test)]
mod tests;
