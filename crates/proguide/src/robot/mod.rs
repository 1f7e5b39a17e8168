//! Robot models for the arm experiments (paper §5.3): a serial chain read
//! from a URDF, forward kinematics and the geometric Jacobian, damped
//! least-squares inverse kinematics, Featherstone rigid-body dynamics, and a
//! computed-torque controller that executes joint paths on a simulated plant.
//!
//! ```
//! use proguide::robot::Chain;
//! let arm = Chain::iiwa14();
//! let q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.9, 0.0];
//! let tip = arm.tip_pose(&q);
//! let mut tau = [0.0; 7];
//! arm.rnea(&q, &[0.0; 7], &[0.0; 7], &mut tau); // gravity torques
//! assert!(tip.translation.vector.norm() > 0.3 && tau[1].abs() > 1.0);
//! ```
//!
//! The arm task's pipeline: a Cartesian `(x, y)` path at a fixed height with
//! the tool pointing down, solved by warm-started IK, timed into a [`Plan`],
//! executed by the [`Executor`] (computed torque on a mismatched plant), and
//! switched to a new plan mid-way:
//!
//! ```
//! use nalgebra::Vector3;
//! use proguide::robot::*;
//! let arm = Chain::iiwa14();
//! let ik = IkSolver::new(&arm, tool_offset(ARM_TOOL_LENGTH), IkConfig::default())?;
//! let home = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];
//! let path = |y_end: f64| -> Vec<[f64; 2]> {
//!     (0..100).map(|k| { let s = k as f64 / 99.0; [0.45 + 0.15 * s, -0.3 + (y_end + 0.3) * s] }).collect()
//! };
//! let start = ik.solve(&IkTarget::ToolDown(Vector3::new(0.45, -0.3, 0.25)), &home);
//! let first = ik.solve_tool_down_path(&path(0.3), 0.25, &start.q);
//! assert!(first.all_converged() && first.max_position_error() <= 1e-3);
//! // Link capsules: segments between consecutive joint origins.
//! let segments = arm.joint_origins(&first.q[50]).segments().count();
//! assert_eq!(segments, arm.dof() + 1);
//! let mut ex = Executor::new(&arm, Plan::new(&first.q, 3.0)?, ik.tool(), ExecutorConfig::default())?;
//! ex.run_for(1.0)?;
//! let second = ik.solve_tool_down_path(&path(0.2), 0.25, &start.q);
//! ex.switch_plan(Plan::new(&second.q, 3.0)?, 0.15)?;
//! let tracking = ex.run_to_end()?.tracking(&arm);
//! assert!(tracking.rms < 5e-3 && tracking.max < 15e-3);
//! # Ok::<(), proguide::Error>(())
//! ```
//!
//! # Why not the `k` crate
//!
//! The `k` crate (openrr, 0.32) was evaluated first for the kinematics. Its
//! chain is a graph of `Arc<Mutex<_>>` nodes: setting the joint positions and
//! reading the tip pose takes about 355 ns for the iiwa, FK plus its Jacobian
//! (`k::jacobian`, which returns a heap-allocated `DMatrix`) about 1.67 µs
//! (release build, median of 31 x 20 000 calls on the 2-core development
//! machine), above the 1 µs target for FK + Jacobian. It also has no
//! inertias or dynamics (RNEA, CRBA), which the controller needs, and it
//! depends on nalgebra 0.30, so its types would not mix with ours. The
//! chain here is written from the URDF directly: fixed-size arrays of at
//! most [`MAX_DOF`] joints, rotation matrices rather than quaternions inside
//! the loops, and no heap allocation in FK, the Jacobian, RNEA or CRBA.
//!
//! # Conventions
//!
//! - Joint vectors are `&[f64]` slices of length [`Chain::dof`], base to tip;
//!   a wrong length is a programmer error and panics. Values from users are
//!   checked with [`Chain::check_joint_vector`].
//! - Everything is expressed in the base frame (the URDF root link) unless
//!   said otherwise. Gravity is [`Chain::gravity`], `(0, 0, −9.81)` by default.
//! - A *tool* is a fixed frame given in the tip frame (e.g. 0.225 m along the
//!   flange's z axis: [`tool_offset`]).

// The algorithms walk several fixed-size per-joint arrays in step; indexed
// loops say that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

mod builtin;
mod chain;
mod controller;
mod dynamics;
mod ik;
mod kinematics;
mod urdf;

pub use builtin::{BuiltinRobot, IIWA14_URDF, PANDA_URDF};
pub use chain::{Chain, ChainLink, Inertia, Joint, JointKind, Limits};
pub use controller::{
    minimum_jerk, Executor, ExecutorConfig, Integrator, JointState, Plan, Trace, Tracking,
    DEFAULT_BLEND, DEFAULT_PLAN_DURATION,
};
pub use dynamics::{joint_vector, JointVector, MassMatrix};
pub use ik::{IkConfig, IkPath, IkReport, IkSolution, IkSolver, IkTarget};
pub use kinematics::{Frames, Jacobian, JointOrigins};
pub use urdf::{chain_from_robot, chain_from_urdf_file, chain_from_urdf_str};

use nalgebra::{Isometry3, Vector3};

/// The largest number of movable joints a [`Chain`] may have; every
/// per-call buffer is an array of this size.
pub const MAX_DOF: usize = 8;

/// A tool frame `length` metres along the tip frame's z axis (same orientation).
pub fn tool_offset(length: f64) -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, length)
}

/// The tool length used by the arm task: 0.225 m beyond the iiwa's link 7.
pub const ARM_TOOL_LENGTH: f64 = 0.225;

/// The base frame's downward direction, `(0, 0, −1)`, the tool axis of
/// [`IkTarget::ToolDown`].
pub fn down() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -1.0)
}
