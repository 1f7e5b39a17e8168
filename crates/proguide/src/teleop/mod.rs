//! A seeded **simulated operator** teleoperating a haptic device, for
//! assisted-teleoperation studies (paper §1, §5.1, §5.4) without a human in
//! the loop.
//!
//! The model is generic over the task: a task gives a [`Plan`] (the start
//! pose and the key poses the operator means to reach, each tied to a
//! perceived landmark), a [`Scene`] (the collision test of the moved object),
//! a [`Goal`] and, optionally, an [`Assist`] (e.g. a virtual guide,
//! [`GuideAssist`]) whose force and torque the device adds to the
//! operator's. [`OperatorModel::simulate`] runs one trial and returns a
//! [`Trial`]: the recorded poses, collisions, completion and effort.
//!
//! # The model (all parameters in [`OperatorModel`] and [`Device`], SI units)
//! 1. **Perception errors** ([`Perception`]). The operator sees the scene
//!    from a fixed viewpoint and misjudges where the landmarks (a window,
//!    a target) are: per trial, each landmark `L` with scale `s_L` (from the
//!    plan; 0 = known exactly, e.g. the start where the object rests) is
//!    perceived shifted by `d_L v + l_1 u_1 + l_2 u_2` (`v` = line of
//!    sight, `u_1, u_2` perpendicular to it; `d_L ~ N(0, (s_L depth_sd)^2)`,
//!    `l_i ~ N(0, (s_L lateral_sd)^2)`: depth is judged far worse than the
//!    directions across the line of sight) and rotated by a rotation vector
//!    `e_L ~ N(0, (s_L orientation_sd)^2 I)` (world frame). Every waypoint
//!    tied to `L` is moved and rotated the same way: the operator's
//!    *intended* key poses are where the targets seem to be. On top, the
//!    seen position and orientation of the object carry a slowly varying
//!    noise (Ornstein-Uhlenbeck, standard deviation `noise_sd`,
//!    `noise_orientation_sd`, time constant `noise_tau`).
//! 2. **Plan** ([`Timing`]). The intended key poses are joined by
//!    **overlapping minimum-jerk submovements** (Flash and Henis 1991): the
//!    intended position is `p(t) = p_0 + sum_k (p_k - p_{k-1}) s((t - t_k) / T_k)`
//!    with `s(u) = 10 u^3 - 15 u^4 + 6 u^5` (clamped to `[0, 1]`), and the
//!    intended orientation `q(t) = q_0 exp(r(t))` with the rotation vectors
//!    `r_k` (relative to the start, each taken nearest the previous one)
//!    superposed the same way. Submovement `k` lasts
//!    `T_k = P max(min_duration, |p_k - p_{k-1}| / speed, |r_k - r_{k-1}| / turn_rate)`
//!    (`P = exp(pace_sd N(0, 1))` per trial: a fast or slow operator) and
//!    starts when the previous one is a fraction `1 - o_k` done, `o_k` uniform in
//!    `[overlap_min, overlap_max]` per transition (humans start the next
//!    movement before the last one ends; a large overlap is "rushing"). The
//!    first starts after the reaction delay.
//! 3. **Arm** ([`Arm`]): the hand is an impedance (the arm's intrinsic
//!    stiffness and damping, which act without delay) pulling the device
//!    towards an equilibrium pose, plus a feed-forward of the device's
//!    dynamics (the operator's internal model, fraction `feedforward`):
//!    `F = K (x_eq - x) + B (v_plan - v) + f (m a_plan + b v_plan)` and
//!    `tau = K_r log(q_eq q^-1) + B_r (w_plan - w) + f (I alpha_plan + b_r w_plan)`
//!    (the angular feed-forward ignores the derivative of the SO(3)
//!    Jacobian). The equilibrium is the plan plus a **visual correction**
//!    `c`: with the **reaction delay** `d` (per trial
//!    `N(reaction_delay, reaction_delay_sd^2)`, at least 0.05 s), the operator
//!    compares its intended path at `t - d` with where it *saw* the object at `t - d`
//!    and integrates the error with a leak:
//!    `dc/dt = g (p_int(t - d) - x_seen(t - d)) - c / tau_leak` (the same
//!    for the orientation, as a world-frame rotation vector). The correction
//!    removes tracking errors the operator can see, not its own
//!    misperception: the plan itself is where the targets *seem* to be.
//! 4. **Yielding to an assist** ([`Arm::yield_rate`], [`Arm::yield_leak`]).
//!    The operator feels the assist's force and gives way to it: its
//!    intended path `p_int = p_plan + y` moves along the felt force,
//!    `dy/dt = rate F_assist / K - y / tau_y` (torques likewise with `K_r`),
//!    and relaxes back to its own plan when the force goes away. A steady
//!    force `F` moves the intended path by `rate tau_y F / K`. With
//!    `rate = 0` the operator never yields and resists every push with the
//!    static stiffness `K (1 + g tau_leak)`. The equilibrium pose is
//!    `x_eq = p_int + c`, `q_eq = exp(c_r + y_r) q_plan`.
//! 5. **Motor noise** ([`MotorNoise`]): signal-dependent noise (Harris and
//!    Wolpert 1998; standard deviation `signal_dependent |F|` per axis), a
//!    noise floor, both low-pass filtered (Ornstein-Uhlenbeck with corner
//!    frequency `bandwidth`), and physiological tremor (sinusoids at
//!    `tremor_hz` with a random phase per axis).
//! 6. **Device** ([`Device`]): a mass-damper in translation and rotation,
//!    `m dv/dt = F_op + F_assist - b v`, `I dw/dt = tau_op + tau_assist - b_r w`,
//!    integrated with semi-implicit Euler at `dt` (1 kHz by default; the
//!    orientation is updated by `q <- exp(w dt) q`). The assist (a guide)
//!    reads the device's current pose and velocity.
//!
//! # Outcomes ([`Trial`])
//! The scene is checked on the motion between consecutive steps
//! ([`Scene::collides_between`]); contacts are detected and counted, not
//! rendered (the object passes through the obstacle, as a ghost), so a trial
//! goes on after a collision and its completion is measured separately.
//! A trial is **completed** when the object is within
//! [`Goal::position_tol`] and [`Goal::angle_tol`] of the goal pose and slower
//! than [`Goal::max_speed`], before [`TrialConfig::time_limit`]. **Effort** is
//! `integral |F_op| dt` (N s), the torque effort `integral |tau_op| dt`
//! (N m s), both up to the end of the trial.
//!
//! # Using it for another task
//! A task supplies the plan, a scene and a goal; an assist is optional.
//! Here a point-like tool reaches past a vertical cylinder (a sketch of the
//! teleoperated arm's end effector):
//!
//! ```
//! use proguide::geometry::Cylinder;
//! use proguide::pose::Pose;
//! use proguide::teleop::*;
//! use nalgebra::UnitQuaternion;
//!
//! struct Obstacle(Cylinder);
//! impl Scene for Obstacle {
//!     fn collides(&self, p: &Pose) -> bool {
//!         self.0.distance(&p.position) < 0.02 // a tool tip of radius 2 cm
//!     }
//!     fn collides_between(&self, a: &Pose, b: &Pose) -> bool {
//!         self.0.segment_distance(&a.position, &b.position) < 0.02
//!     }
//! }
//!
//! let id = UnitQuaternion::identity();
//! let start = Pose::new([0.3, -0.3, 0.1], id);
//! let goal = Pose::new([0.3, 0.3, 0.1], id);
//! let plan = Plan {
//!     start,
//!     // Around the cylinder's side (landmark 1, perceived with errors),
//!     // then to the goal (landmark 2, seen more precisely).
//!     waypoints: vec![
//!         Waypoint { pose: Pose::new([0.45, 0.0, 0.1], id), landmark: 1 },
//!         Waypoint { pose: goal, landmark: 2 },
//!     ],
//!     landmark_scales: vec![0.0, 1.0, 0.25],
//! };
//! let scene = Obstacle(Cylinder { axis: [0.3, 0.0], base: 0.0, height: 0.3, radius: 0.05 });
//! let cfg = TrialConfig {
//!     dt: 0.001,
//!     time_limit: 10.0,
//!     record_every: 10,
//!     goal: Goal { pose: goal, position_tol: 0.03, angle_tol: 0.3, max_speed: 0.05 },
//!     stop_at_goal: true,
//! };
//! let mut rng = proguide::rng::stream(0, "example", 0);
//! let trial = OperatorModel::default()
//!     .simulate(&plan, &Device::default(), &scene, None, &cfg, &mut rng)?;
//! assert!(trial.completed);
//! println!("collided: {}, effort {:.1} N s", trial.collided, trial.effort);
//! # Ok::<(), proguide::Error>(())
//! ```
//!
//! An assist is anything implementing [`Assist`]; [`GuideAssist`] wraps a
//! [`Guide`] (2-D, 3-D or 6-D). A position-only guide returns no torque.
//!
//! # Determinism
//! A trial's random draws come from the generator passed in, in a fixed
//! order (the per-trial draws of [`OperatorModel::intent`], the tremor phases,
//! the initial noise states, then 18 normal draws per step), so the same
//! seed gives the same trial, and two conditions simulated from the same
//! seed (unguided and guided) share the operator's misperceptions, timing
//! and noise: a paired comparison.

use crate::error::{Error, Result};
use crate::guide::{Guide, GuideInput};
use crate::pose::{self, Pose, Quat};
use crate::rng::{fill_normal, Rng};
use nalgebra::Vector3;
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

mod assist;
mod device;
mod intent;
mod operator;
mod session;
mod simulate;
pub use assist::*;
pub use device::*;
pub use intent::*;
pub use operator::*;
pub use session::*;
pub use simulate::*;

#[cfg(test)]
mod tests;
