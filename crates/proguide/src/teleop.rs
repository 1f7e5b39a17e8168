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

/// How the operator perceives the scene (module docs, item 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Perception {
    /// Line of sight in the world frame (normalized on use).
    pub view_dir: [f64; 3],
    /// Standard deviation of a landmark's perceived depth (along the line of sight), m.
    pub depth_sd: f64,
    /// Standard deviation of a landmark's perceived position across the line of sight, per direction, m.
    pub lateral_sd: f64,
    /// Standard deviation of a landmark's perceived orientation, per axis, rad.
    pub orientation_sd: f64,
    /// Standard deviation of the slowly varying noise on the seen position, per axis, m.
    pub noise_sd: f64,
    /// Standard deviation of the noise on the seen orientation, per axis, rad.
    pub noise_orientation_sd: f64,
    /// Time constant of that noise, s.
    pub noise_tau: f64,
}

impl Perception {
    /// Draw the perception error of one landmark with scale `s` (module
    /// docs, item 1): six normal draws, depth, two lateral offsets, three
    /// rotation components.
    pub fn landmark_error(&self, s: f64, rng: &mut Rng) -> LandmarkError {
        let view = Vector3::from(self.view_dir).normalize();
        let helper = if view.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u1 = view.cross(&helper).normalize();
        let u2 = view.cross(&u1);
        let mut z = [0.0; 6];
        fill_normal(rng, &mut z);
        let depth = s * self.depth_sd * z[0];
        let shift =
            view * depth + u1 * (s * self.lateral_sd * z[1]) + u2 * (s * self.lateral_sd * z[2]);
        let k = s * self.orientation_sd;
        LandmarkError {
            shift: shift.into(),
            depth,
            rotation: [k * z[3], k * z[4], k * z[5]],
        }
    }
}

impl Default for Perception {
    fn default() -> Self {
        Perception {
            view_dir: [1.0, 0.0, 0.0],
            depth_sd: 0.045,
            lateral_sd: 0.005,
            orientation_sd: 0.10,
            noise_sd: 0.002,
            noise_orientation_sd: 0.01,
            noise_tau: 0.5,
        }
    }
}

/// When and how fast the operator moves (module docs, item 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Timing {
    /// Mean visual reaction delay, s.
    pub reaction_delay: f64,
    /// Its standard deviation between trials, s.
    pub reaction_delay_sd: f64,
    /// Average speed of a translation submovement, m/s.
    pub speed: f64,
    /// Average angular speed of a rotation submovement, rad/s.
    pub turn_rate: f64,
    /// Shortest submovement, s.
    pub min_duration: f64,
    /// Standard deviation of the log of the per-trial pace factor.
    pub pace_sd: f64,
    /// Smallest overlap of consecutive submovements (fraction of the earlier one).
    pub overlap_min: f64,
    /// Largest overlap.
    pub overlap_max: f64,
    /// When the operator replans ([`Intent::replan`]), the movement under
    /// way is stopped: its velocity decays with this time constant, s.
    pub brake_tau: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            reaction_delay: 0.2,
            reaction_delay_sd: 0.03,
            speed: 0.25,
            turn_rate: 1.6,
            min_duration: 0.4,
            pace_sd: 0.15,
            overlap_min: 0.1,
            overlap_max: 0.4,
            brake_tau: 0.1,
        }
    }
}

/// The operator's arm: impedance, feed-forward, visual correction and
/// yielding (module docs, items 3 and 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Arm {
    /// Translational stiffness `K`, N/m.
    pub stiffness: f64,
    /// Translational damping `B`, N s/m.
    pub damping: f64,
    /// Rotational stiffness `K_r`, N m/rad.
    pub rot_stiffness: f64,
    /// Rotational damping `B_r`, N m s/rad.
    pub rot_damping: f64,
    /// Gain `g` of the visual correction, 1/s.
    pub correction_gain: f64,
    /// Leak time constant `tau_leak` of the visual correction, s.
    pub correction_leak: f64,
    /// Fraction `f` of the device's dynamics the operator feeds forward.
    pub feedforward: f64,
    /// Rate `y` (1/s) at which the operator yields to a force it feels
    /// from an assist: its intended path moves along the felt force by
    /// `y F / K` per second (`y tau / K_r` for a torque). 0: it never yields.
    pub yield_rate: f64,
    /// Time constant `tau_y` (s) with which that offset relaxes back to the
    /// operator's own plan (a steady force `F` moves the path by
    /// `y tau_y F / K`).
    pub yield_leak: f64,
}

impl Default for Arm {
    fn default() -> Self {
        Arm {
            stiffness: 200.0,
            damping: 20.0,
            rot_stiffness: 1.0,
            rot_damping: 0.05,
            correction_gain: 2.0,
            correction_leak: 1.0,
            feedforward: 1.0,
            yield_rate: 1.0,
            yield_leak: 1.0,
        }
    }
}

/// Motor noise and tremor (module docs, item 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MotorNoise {
    /// Standard deviation of the signal-dependent noise as a fraction of `|F|` (and `|tau|`).
    pub signal_dependent: f64,
    /// Standard deviation of the force noise floor, per axis, N.
    pub floor: f64,
    /// Standard deviation of the torque noise floor, per axis, N m.
    pub rot_floor: f64,
    /// Corner frequency of the noise, Hz.
    pub bandwidth: f64,
    /// Tremor amplitude, per axis, N.
    pub tremor: f64,
    /// Tremor amplitude, per axis, N m.
    pub rot_tremor: f64,
    /// Tremor frequency, Hz.
    pub tremor_hz: f64,
}

impl Default for MotorNoise {
    fn default() -> Self {
        MotorNoise {
            signal_dependent: 0.1,
            floor: 0.1,
            rot_floor: 0.002,
            bandwidth: 3.0,
            tremor: 0.05,
            rot_tremor: 0.001,
            tremor_hz: 9.0,
        }
    }
}

/// The simulated operator's parameters (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct OperatorModel {
    /// Perception errors.
    pub perception: Perception,
    /// Timing of the plan.
    pub timing: Timing,
    /// Arm impedance and visual correction.
    pub arm: Arm,
    /// Motor noise.
    pub motor: MotorNoise,
}

/// The teleoperated device: a mass-damper in translation and rotation
/// (module docs, item 6). The mass and inertia include the hand's share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Device {
    /// Translational mass `m`, kg.
    pub mass: f64,
    /// Translational damping `b`, N s/m.
    pub damping: f64,
    /// Rotational inertia `I` (isotropic), kg m^2.
    pub inertia: f64,
    /// Rotational damping `b_r`, N m s/rad.
    pub rot_damping: f64,
}

impl Default for Device {
    fn default() -> Self {
        Device {
            mass: 1.5,
            damping: 4.0,
            inertia: 0.004,
            rot_damping: 0.04,
        }
    }
}

/// A key pose of a [`Plan`], tied to the landmark it is perceived relative to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// The key pose (true world coordinates).
    pub pose: Pose,
    /// Index into [`Plan::landmark_scales`].
    pub landmark: usize,
}

/// What the operator means to do: from `start` through the waypoints, in
/// order. Waypoints sharing a landmark share its perception error.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Where the object rests at the start (known exactly).
    pub start: Pose,
    /// The key poses.
    pub waypoints: Vec<Waypoint>,
    /// Perception-error scale of each landmark (0: known exactly; 1: the
    /// full [`Perception`] errors).
    pub landmark_scales: Vec<f64>,
}

/// When a trial is completed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// The goal pose.
    pub pose: Pose,
    /// Largest distance of the position from the goal's, m.
    pub position_tol: f64,
    /// Largest angle to the goal's orientation, rad.
    pub angle_tol: f64,
    /// Largest speed, m/s (the object has come to rest).
    pub max_speed: f64,
}

impl Goal {
    /// Whether a pose moving at `speed` satisfies the goal.
    pub fn reached(&self, pose: &Pose, speed: f64) -> bool {
        (pose.position - self.pose.position).norm() <= self.position_tol
            && pose::angle_between(&pose.orientation, &self.pose.orientation) <= self.angle_tol
            && speed <= self.max_speed
    }
}

/// Simulation settings of one trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialConfig {
    /// Integration and control step, s.
    pub dt: f64,
    /// Time limit, s.
    pub time_limit: f64,
    /// Record every this many steps.
    pub record_every: usize,
    /// The goal.
    pub goal: Goal,
    /// End the trial when the goal is reached (otherwise run to the time limit).
    pub stop_at_goal: bool,
}

/// The moved object's world: a collision test.
pub trait Scene {
    /// Whether the object at `pose` touches an obstacle.
    fn collides(&self, pose: &Pose) -> bool;
    /// Whether it touches an obstacle anywhere on the motion from `a` to `b`
    /// (including the ends).
    fn collides_between(&self, a: &Pose, b: &Pose) -> bool;
}

/// A scene without obstacles.
#[derive(Debug, Clone, Copy, Default)]
pub struct FreeSpace;

impl Scene for FreeSpace {
    fn collides(&self, _: &Pose) -> bool {
        false
    }
    fn collides_between(&self, _: &Pose, _: &Pose) -> bool {
        false
    }
}

/// The device's state as an [`Assist`] reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceState {
    /// Time since the start of the trial, s.
    pub time: f64,
    /// Pose.
    pub pose: Pose,
    /// Linear velocity (world frame), m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity (world frame), rad/s.
    pub angular_velocity: Vector3<f64>,
}

/// A force and a torque (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque, N m.
    pub torque: Vector3<f64>,
}

/// Something that pushes on the device besides the operator (a virtual guide).
pub trait Assist {
    /// Forget any state from an earlier trial.
    fn reset(&mut self);
    /// The wrench on the device in this state.
    fn wrench(&mut self, state: &DeviceState) -> Result<Wrench>;
}

/// A virtual guide ([`Guide`]) as an [`Assist`]: it is evaluated with the
/// device's pose, velocity and angular velocity and the phase it found at
/// the previous step.
#[derive(Debug, Clone)]
pub struct GuideAssist<'a> {
    guide: &'a Guide,
    prev_phase: Option<f64>,
    /// Guide evaluations so far.
    pub calls: u64,
}

impl<'a> GuideAssist<'a> {
    /// An assist around a guide.
    pub fn new(guide: &'a Guide) -> Self {
        GuideAssist {
            guide,
            prev_phase: None,
            calls: 0,
        }
    }
}

impl Assist for GuideAssist<'_> {
    fn reset(&mut self) {
        self.prev_phase = None;
    }

    fn wrench(&mut self, s: &DeviceState) -> Result<Wrench> {
        let q = s.pose.orientation.quaternion();
        let input = GuideInput {
            position: s.pose.position.into(),
            orientation: Some([q.w, q.i, q.j, q.k]),
            velocity: Some(s.velocity.into()),
            angular_velocity: Some(s.angular_velocity.into()),
            prev_phase: self.prev_phase,
        };
        let out = self.guide.eval(&input)?;
        self.prev_phase = Some(out.phase);
        self.calls += 1;
        Ok(Wrench {
            force: Vector3::from(out.force),
            torque: Vector3::from(out.torque),
        })
    }
}

/// A landmark's perception error in one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandmarkError {
    /// Shift of the perceived position (world frame), m.
    pub shift: [f64; 3],
    /// Depth component of the shift (along the line of sight), m.
    pub depth: f64,
    /// Rotation vector of the perceived orientation error (world frame), rad.
    pub rotation: [f64; 3],
}

/// One minimum-jerk submovement of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Submovement {
    /// Start time, s.
    pub t0: f64,
    /// Duration, s.
    pub duration: f64,
    /// Displacement.
    pub dp: Vector3<f64>,
    /// Change of the rotation vector (relative to the start orientation).
    pub dr: Vector3<f64>,
    /// The submovement was stopped at this time (a replan): its progress
    /// stays where it was then (`f64::INFINITY`: never stopped).
    pub cut: f64,
}

/// The decay of the velocity a stopped movement had (see [`Intent::replan`]):
/// it adds `v0 tau (1 - exp(-(t - t0) / tau))` to the intended position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brake {
    /// When the movement was stopped, s.
    pub t0: f64,
    /// Its velocity then.
    pub v0: Vector3<f64>,
    /// Time constant, s.
    pub tau: f64,
    /// Stopped in turn by a later replan at this time (`f64::INFINITY`: never).
    pub cut: f64,
}

impl Brake {
    /// Position offset, velocity and acceleration it adds at `t`.
    fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        if t <= self.t0 {
            return (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        }
        let held = t > self.cut;
        let e = (-(t.min(self.cut) - self.t0) / self.tau).exp();
        let p = self.v0 * (self.tau * (1.0 - e));
        if held {
            (p, Vector3::zeros(), Vector3::zeros())
        } else {
            (p, self.v0 * e, -self.v0 * (e / self.tau))
        }
    }
}

/// The operator's per-trial draws: its misperceived key poses and its plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Intent {
    /// Perception error of each landmark.
    pub landmarks: Vec<LandmarkError>,
    /// The intended key poses (where the targets seem to be).
    pub waypoints: Vec<Pose>,
    /// The submovements joining them.
    pub submovements: Vec<Submovement>,
    /// Pace factor `P` (durations are multiplied by it).
    pub pace: f64,
    /// Reaction delay, s.
    pub delay: f64,
    /// Velocity decays of stopped movements (replans).
    pub brakes: Vec<Brake>,
    start: Pose,
}

/// A seen state and the yield offsets at that step: position, orientation,
/// position offset, orientation offset.
type Seen = (Vector3<f64>, Quat, Vector3<f64>, Vector3<f64>);

/// Minimum-jerk progress `s(u)` and its first two derivatives (per unit `u`).
fn min_jerk(u: f64) -> (f64, f64, f64) {
    if u <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if u >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let u2 = u * u;
    let u3 = u2 * u;
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )
}

/// The intended motion at one time.
#[derive(Debug, Clone, Copy)]
struct PlanPoint {
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
    q: Quat,
    w: Vector3<f64>,
    alpha: Vector3<f64>,
}

impl Intent {
    /// When the last submovement ends, s.
    pub fn end_time(&self) -> f64 {
        self.submovements
            .iter()
            .map(|s| s.t0 + s.duration)
            .fold(0.0, f64::max)
    }

    /// Change the plan at time `t` (an obstacle or the target moved and
    /// the operator has noticed): the submovements that have not started by
    /// `t` are dropped; those under way are stopped (their progress is held
    /// where it is and the velocity they had decays with the time constant
    /// [`Timing::brake_tau`], a [`Brake`]: position and velocity stay
    /// continuous); new submovements go from where that motion comes to
    /// rest through `waypoints`, the first starting at `t` and each next one
    /// overlapping its predecessor as in the original plan (one overlap
    /// drawn from `rng` per transition), with the trial's pace. Stopping
    /// rather than superposing (as Flash and Henis 1991 found for a target
    /// that jumps) is the choice for an obstacle moved into the way: going
    /// on towards the old aim could run into it. Errors: no waypoints, a
    /// non-finite pose or time, a non-positive `brake_tau`.
    pub fn replan(
        &mut self,
        t: f64,
        waypoints: &[Pose],
        timing: &Timing,
        rng: &mut Rng,
    ) -> Result<()> {
        if waypoints.is_empty() {
            return Err(Error::invalid("replan.waypoints", "no waypoints"));
        }
        positive("timing.brake_tau", timing.brake_tau)?;
        if !t.is_finite()
            || waypoints
                .iter()
                .any(|w| !w.position.iter().all(|v| v.is_finite()))
        {
            return Err(Error::invalid(
                "replan",
                "the time and the waypoints must be finite",
            ));
        }
        let started = self.submovements.iter().take_while(|s| s.t0 <= t).count();
        self.submovements.truncate(started);
        self.waypoints.truncate(started);
        // Stop what is under way; its velocity goes into one new brake.
        let mut v0 = Vector3::zeros();
        for s in &mut self.submovements {
            if t < s.t0 + s.duration && t < s.cut {
                let (_, dx, _) = min_jerk((t - s.t0) / s.duration);
                v0 += s.dp * (dx / s.duration);
                s.cut = t;
            }
        }
        for b in &mut self.brakes {
            if t < b.cut {
                v0 += b.at(t).1;
                b.cut = t;
            }
        }
        self.brakes.push(Brake {
            t0: t,
            v0,
            tau: timing.brake_tau,
            cut: f64::INFINITY,
        });
        let mut prev_p = self.rest_position();
        let mut prev_r = self.submovements.iter().fold(Vector3::zeros(), |r, s| {
            r + s.dr * min_jerk((s.cut.min(s.t0 + s.duration) - s.t0) / s.duration).0
        });
        let mut t0 = t;
        for (k, w) in waypoints.iter().enumerate() {
            let r = pose::rotvec_near(&(self.start.orientation.inverse() * w.orientation), &prev_r);
            let dp = w.position - prev_p;
            let dr = r - prev_r;
            let duration = self.pace
                * timing
                    .min_duration
                    .max(dp.norm() / timing.speed)
                    .max(dr.norm() / timing.turn_rate);
            if k > 0 {
                let prev: &Submovement = self.submovements.last().expect("a previous submovement");
                let o = if timing.overlap_max > timing.overlap_min {
                    rng.random_range(timing.overlap_min..timing.overlap_max)
                } else {
                    timing.overlap_min
                };
                t0 = prev.t0 + prev.duration * (1.0 - o);
            }
            self.submovements.push(Submovement {
                t0,
                duration: duration.max(1e-3),
                dp,
                dr,
                cut: f64::INFINITY,
            });
            self.waypoints.push(*w);
            prev_p = w.position;
            prev_r = r;
        }
        Ok(())
    }

    /// Where the intended motion comes to rest: the start plus every
    /// submovement's (held or full) displacement plus every brake's.
    pub fn rest_position(&self) -> Vector3<f64> {
        let mut p = self.start.position;
        for s in &self.submovements {
            let end = s.cut.min(s.t0 + s.duration);
            p += s.dp * min_jerk((end - s.t0) / s.duration).0;
        }
        for b in &self.brakes {
            let e = if b.cut.is_finite() {
                (-(b.cut - b.t0) / b.tau).exp()
            } else {
                0.0
            };
            p += b.v0 * (b.tau * (1.0 - e));
        }
        p
    }

    /// The intended pose at time `t`.
    pub fn pose_at(&self, t: f64) -> Pose {
        let pp = self.at(t);
        Pose {
            position: pp.p,
            orientation: pp.q,
        }
    }

    fn at(&self, t: f64) -> PlanPoint {
        let mut p = self.start.position;
        let mut v = Vector3::zeros();
        let mut a = Vector3::zeros();
        let mut r = Vector3::zeros();
        let mut dr = Vector3::zeros();
        let mut ddr = Vector3::zeros();
        for s in &self.submovements {
            let (x, dx, ddx) = if t > s.cut {
                (min_jerk((s.cut - s.t0) / s.duration).0, 0.0, 0.0)
            } else {
                min_jerk((t - s.t0) / s.duration)
            };
            p += s.dp * x;
            v += s.dp * (dx / s.duration);
            a += s.dp * (ddx / (s.duration * s.duration));
            r += s.dr * x;
            dr += s.dr * (dx / s.duration);
            ddr += s.dr * (ddx / (s.duration * s.duration));
        }
        for b in &self.brakes {
            let (bp, bv, ba) = b.at(t);
            p += bp;
            v += bv;
            a += ba;
        }
        let q = self.start.orientation * pose::exp(&r);
        let rot = q.to_rotation_matrix();
        let j = pose::right_jacobian(&r);
        PlanPoint {
            p,
            v,
            a,
            q,
            w: rot * (j * dr),
            alpha: rot * (j * ddr),
        }
    }
}

/// The result of one simulated trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Recorded times, s (every [`TrialConfig::record_every`] steps, and the last step).
    pub times: Vec<f64>,
    /// Recorded poses.
    pub poses: Vec<Pose>,
    /// Whether the object touched an obstacle.
    pub collided: bool,
    /// Time of the first contact, s.
    pub first_collision: Option<f64>,
    /// Time spent in contact, s.
    pub contact_time: f64,
    /// Whether the goal was reached within the time limit.
    pub completed: bool,
    /// When the goal was reached, s.
    pub completion_time: Option<f64>,
    /// Length of the trial, s (the completion time, or the time limit).
    pub duration: f64,
    /// `integral |F_op| dt`, N s.
    pub effort: f64,
    /// `integral |tau_op| dt`, N m s.
    pub torque_effort: f64,
    /// `integral |F_assist| dt`, N s (0 without an assist).
    pub assist_effort: f64,
    /// Largest assist force, N.
    pub max_assist_force: f64,
    /// The operator's per-trial draws.
    pub intent: Intent,
}

impl Trial {
    /// The recorded poses as rows `x, y, z, qw, qx, qy, qz` (the 7-value
    /// pose demonstration format of [`crate::pose::pose_demos`]).
    pub fn pose_rows(&self) -> Vec<Vec<f64>> {
        self.poses.iter().map(|p| p.to_row().to_vec()).collect()
    }
}

fn positive(name: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::invalid(
            name,
            format!("must be a positive number, got {v}"),
        ));
    }
    Ok(())
}

fn non_negative(name: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(Error::invalid(
            name,
            format!("must be a number >= 0, got {v}"),
        ));
    }
    Ok(())
}

impl OperatorModel {
    /// Check every parameter; errors name it.
    pub fn validate(&self) -> Result<()> {
        let p = &self.perception;
        let v = Vector3::from(p.view_dir);
        if !(v.iter().all(|x| x.is_finite()) && v.norm() > 1e-9) {
            return Err(Error::invalid(
                "perception.view_dir",
                "must be a non-zero finite direction",
            ));
        }
        for (n, x) in [
            ("perception.depth_sd", p.depth_sd),
            ("perception.lateral_sd", p.lateral_sd),
            ("perception.orientation_sd", p.orientation_sd),
            ("perception.noise_sd", p.noise_sd),
            ("perception.noise_orientation_sd", p.noise_orientation_sd),
            ("timing.reaction_delay", self.timing.reaction_delay),
            ("timing.reaction_delay_sd", self.timing.reaction_delay_sd),
            ("timing.min_duration", self.timing.min_duration),
            ("timing.pace_sd", self.timing.pace_sd),
            ("arm.stiffness", self.arm.stiffness),
            ("arm.damping", self.arm.damping),
            ("arm.rot_stiffness", self.arm.rot_stiffness),
            ("arm.rot_damping", self.arm.rot_damping),
            ("arm.correction_gain", self.arm.correction_gain),
            ("arm.feedforward", self.arm.feedforward),
            ("arm.yield_rate", self.arm.yield_rate),
            ("motor.signal_dependent", self.motor.signal_dependent),
            ("motor.floor", self.motor.floor),
            ("motor.rot_floor", self.motor.rot_floor),
            ("motor.tremor", self.motor.tremor),
            ("motor.rot_tremor", self.motor.rot_tremor),
        ] {
            non_negative(n, x)?;
        }
        for (n, x) in [
            ("perception.noise_tau", p.noise_tau),
            ("timing.speed", self.timing.speed),
            ("timing.turn_rate", self.timing.turn_rate),
            ("timing.brake_tau", self.timing.brake_tau),
            ("arm.correction_leak", self.arm.correction_leak),
            ("arm.yield_leak", self.arm.yield_leak),
            ("motor.bandwidth", self.motor.bandwidth),
            ("motor.tremor_hz", self.motor.tremor_hz),
        ] {
            positive(n, x)?;
        }
        let t = &self.timing;
        if !(0.0..1.0).contains(&t.overlap_min) || !(t.overlap_min..1.0).contains(&t.overlap_max) {
            return Err(Error::invalid(
                "timing.overlap_min",
                format!(
                    "need 0 <= overlap_min <= overlap_max < 1, got {} and {}",
                    t.overlap_min, t.overlap_max
                ),
            ));
        }
        Ok(())
    }

    /// Draw the operator's per-trial intent for a plan (module docs, items 1
    /// and 2): landmark errors (landmark by landmark: depth, two lateral
    /// offsets, three rotation components), the pace, the reaction delay,
    /// then one overlap per transition between submovements.
    pub fn intent(&self, plan: &Plan, rng: &mut Rng) -> Result<Intent> {
        self.validate()?;
        if plan.waypoints.is_empty() {
            return Err(Error::invalid(
                "plan.waypoints",
                "the plan has no waypoints",
            ));
        }
        if let Some(w) = plan
            .waypoints
            .iter()
            .find(|w| w.landmark >= plan.landmark_scales.len())
        {
            return Err(Error::invalid(
                "plan.waypoints",
                format!(
                    "landmark {} out of range ({} landmarks)",
                    w.landmark,
                    plan.landmark_scales.len()
                ),
            ));
        }
        for (i, &s) in plan.landmark_scales.iter().enumerate() {
            non_negative(&format!("plan.landmark_scales[{i}]"), s)?;
        }
        let landmarks: Vec<LandmarkError> = plan
            .landmark_scales
            .iter()
            .map(|&s| self.perception.landmark_error(s, rng))
            .collect();
        let mut z2 = [0.0; 2];
        fill_normal(rng, &mut z2);
        let t = &self.timing;
        let pace = (t.pace_sd * z2[0]).exp();
        let delay = (t.reaction_delay + t.reaction_delay_sd * z2[1]).max(0.05);
        let start = plan.start;
        let waypoints: Vec<Pose> = plan
            .waypoints
            .iter()
            .map(|w| {
                let e = &landmarks[w.landmark];
                Pose {
                    position: w.pose.position + Vector3::from(e.shift),
                    orientation: pose::exp(&Vector3::from(e.rotation)) * w.pose.orientation,
                }
            })
            .collect();
        let mut subs = Vec::with_capacity(waypoints.len());
        let mut prev_p = start.position;
        let mut prev_r = Vector3::zeros();
        let mut t0 = delay;
        for (k, w) in waypoints.iter().enumerate() {
            let r = pose::rotvec_near(&(start.orientation.inverse() * w.orientation), &prev_r);
            let dp = w.position - prev_p;
            let dr = r - prev_r;
            let duration = pace
                * t.min_duration
                    .max(dp.norm() / t.speed)
                    .max(dr.norm() / t.turn_rate);
            if k > 0 {
                let prev: &Submovement = subs.last().expect("a previous submovement");
                let o = if t.overlap_max > t.overlap_min {
                    rng.random_range(t.overlap_min..t.overlap_max)
                } else {
                    t.overlap_min
                };
                t0 = prev.t0 + prev.duration * (1.0 - o);
            }
            subs.push(Submovement {
                t0,
                duration: duration.max(1e-3),
                dp,
                dr,
                cut: f64::INFINITY,
            });
            prev_p = w.position;
            prev_r = r;
        }
        Ok(Intent {
            landmarks,
            waypoints,
            submovements: subs,
            pace,
            delay,
            brakes: Vec::new(),
            start,
        })
    }

    /// Simulate one trial (module docs). `assist`, if any, is reset first.
    /// Errors: invalid parameters, a plan with no waypoints, an assist that
    /// fails.
    pub fn simulate(
        &self,
        plan: &Plan,
        device: &Device,
        scene: &dyn Scene,
        mut assist: Option<&mut dyn Assist>,
        cfg: &TrialConfig,
        rng: &mut Rng,
    ) -> Result<Trial> {
        positive("time_limit", cfg.time_limit)?;
        if cfg.record_every == 0 {
            return Err(Error::invalid("record_every", "must be at least 1"));
        }
        let mut session = self.session(plan, device, cfg.dt, rng)?;
        let dt = cfg.dt;
        if let Some(a) = assist.as_deref_mut() {
            a.reset();
        }
        let steps = (cfg.time_limit / dt).ceil() as usize;
        let mut times = vec![0.0];
        let mut poses = vec![plan.start];
        let mut collided = false;
        let mut first_collision = None;
        let mut contact_time = 0.0;
        let mut completion_time = None;
        let mut duration = cfg.time_limit;
        if scene.collides(&plan.start) {
            collided = true;
            first_collision = Some(0.0);
        }
        let mut prev = plan.start;
        for k in 0..steps {
            session.step(None, assist.as_deref_mut(), rng)?;
            let now = session.pose();
            let t_new = (k + 1) as f64 * dt;
            if scene.collides_between(&prev, &now) {
                if !collided {
                    collided = true;
                    first_collision = Some(t_new);
                }
                contact_time += dt;
            }
            prev = now;
            let done = completion_time.is_none() && cfg.goal.reached(&now, session.v.norm());
            if done {
                completion_time = Some(t_new);
            }
            let last = k + 1 == steps || (done && cfg.stop_at_goal);
            if (k + 1) % cfg.record_every == 0 || last {
                times.push(t_new);
                poses.push(now);
            }
            if done && cfg.stop_at_goal {
                duration = t_new;
                break;
            }
        }
        let e = session.efforts();
        Ok(Trial {
            times,
            poses,
            collided,
            first_collision,
            contact_time,
            completed: completion_time.is_some(),
            completion_time,
            duration,
            effort: e.effort,
            torque_effort: e.torque_effort,
            assist_effort: e.assist_effort,
            max_assist_force: e.max_assist_force,
            intent: session.intent,
        })
    }

    /// Start a trial that the caller steps ([`Session::step`]): for tasks
    /// that co-simulate something with the operator (a teleoperated robot,
    /// a scene that changes and a plan that follows it,
    /// [`Session::replan`]). Draws, in this order, the plan's intent
    /// ([`OperatorModel::intent`]), the tremor phases and the initial noise
    /// states; each step then draws 18 normal numbers.
    /// [`OperatorModel::simulate`] is this loop with a scene test and a goal.
    pub fn session(&self, plan: &Plan, device: &Device, dt: f64, rng: &mut Rng) -> Result<Session> {
        for (n, x) in [
            ("device.mass", device.mass),
            ("device.inertia", device.inertia),
            ("dt", dt),
        ] {
            positive(n, x)?;
        }
        non_negative("device.damping", device.damping)?;
        non_negative("device.rot_damping", device.rot_damping)?;
        let intent = self.intent(plan, rng)?;
        let pc = &self.perception;
        let mn = &self.motor;
        let mut phases = [0.0; 6];
        for ph in &mut phases {
            *ph = rng.random_range(0.0..2.0 * PI);
        }
        let mut noise = [0.0f64; 18];
        fill_normal(rng, &mut noise);
        let a_perc = (-dt / pc.noise_tau).exp();
        let b_perc = (1.0 - a_perc * a_perc).sqrt();
        let tau_m = 1.0 / (2.0 * PI * mn.bandwidth);
        let a_mot = (-dt / tau_m).exp();
        let b_mot = (1.0 - a_mot * a_mot).sqrt();
        let delay_steps = (intent.delay / dt).round() as usize;
        let zero = Vector3::zeros();
        Ok(Session {
            model: *self,
            device: *device,
            dt,
            phases,
            noise,
            a_perc,
            b_perc,
            a_mot,
            b_mot,
            delay_steps,
            hist: vec![(plan.start.position, plan.start.orientation, zero, zero); delay_steps + 1],
            head: 0,
            k: 0,
            x: plan.start.position,
            q: plan.start.orientation,
            v: zero,
            w: zero,
            c: zero,
            cr: zero,
            yp: zero,
            yr: zero,
            felt: Wrench::default(),
            last_force: zero,
            efforts: Efforts::default(),
            intent,
        })
    }
}

/// Running totals of a [`Session`]: the operator's effort and the assist's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Efforts {
    /// `integral |F_op| dt`, N s.
    pub effort: f64,
    /// `integral |tau_op| dt`, N m s.
    pub torque_effort: f64,
    /// `integral |F_assist| dt`, N s.
    pub assist_effort: f64,
    /// Largest assist force, N.
    pub max_assist_force: f64,
}

/// One trial of the simulated operator, stepped by the caller (see
/// [`OperatorModel::session`]): the operator, its plan and the device, at
/// step `k` (time `k dt`).
#[derive(Debug, Clone)]
pub struct Session {
    model: OperatorModel,
    device: Device,
    dt: f64,
    phases: [f64; 6],
    noise: [f64; 18],
    a_perc: f64,
    b_perc: f64,
    a_mot: f64,
    b_mot: f64,
    delay_steps: usize,
    /// Ring buffer of seen states and yield offsets (module docs, item 3).
    hist: Vec<Seen>,
    head: usize,
    k: usize,
    x: Vector3<f64>,
    q: Quat,
    v: Vector3<f64>,
    w: Vector3<f64>,
    c: Vector3<f64>,
    cr: Vector3<f64>,
    yp: Vector3<f64>,
    yr: Vector3<f64>,
    felt: Wrench,
    last_force: Vector3<f64>,
    efforts: Efforts,
    intent: Intent,
}

impl Session {
    /// Time of the current state, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.k
    }

    /// The device's pose.
    pub fn pose(&self) -> Pose {
        Pose {
            position: self.x,
            orientation: self.q,
        }
    }

    /// The device's state (what an [`Assist`] reads).
    pub fn state(&self) -> DeviceState {
        DeviceState {
            time: self.time(),
            pose: self.pose(),
            velocity: self.v,
            angular_velocity: self.w,
        }
    }

    /// The operator's plan so far (with any replanned submovements).
    pub fn intent(&self) -> &Intent {
        &self.intent
    }

    /// The operator's force at the last step (after motor noise), N.
    pub fn operator_force(&self) -> Vector3<f64> {
        self.last_force
    }

    /// The wrench the assist applied at the last step.
    pub fn assist_wrench(&self) -> Wrench {
        self.felt
    }

    /// Efforts so far.
    pub fn efforts(&self) -> Efforts {
        self.efforts
    }

    /// The operator changes its plan now (module docs of [`Intent::replan`]):
    /// from where its started submovements lead, through `waypoints`.
    /// Draws one overlap per transition between the new submovements from `rng`.
    pub fn replan(&mut self, waypoints: &[Pose], rng: &mut Rng) -> Result<()> {
        let t = self.time();
        self.intent.replan(t, waypoints, &self.model.timing, rng)
    }

    /// Advance by one step `dt` (module docs, items 3 to 6). `seen` is the
    /// true pose of what the operator watches (its perception noise is added
    /// here); `None` = the device itself (the moved object follows it
    /// exactly). A teleoperated robot passes the pose of its tool, mapped
    /// into the device's coordinates. The assist reads the device's state
    /// before the step.
    pub fn step<'a>(
        &mut self,
        seen: Option<Pose>,
        assist: Option<&mut (dyn Assist + 'a)>,
        rng: &mut Rng,
    ) -> Result<()> {
        let arm = &self.model.arm;
        let mn = &self.model.motor;
        let pc = &self.model.perception;
        let device = &self.device;
        let dt = self.dt;
        let t = self.time();
        let noise = &mut self.noise;
        let (sp, sq) = match seen {
            Some(p) => (p.position, p.orientation),
            None => (self.x, self.q),
        };
        // Seen state now (true state plus perception noise) into the history.
        let seen_p = sp + Vector3::new(noise[0], noise[1], noise[2]) * pc.noise_sd;
        let seen_q =
            pose::exp(&(Vector3::new(noise[3], noise[4], noise[5]) * pc.noise_orientation_sd)) * sq;
        // Yielding to the felt assist moves the intended path.
        self.yp += (self.felt.force * (arm.yield_rate / arm.stiffness.max(1e-12))
            - self.yp / arm.yield_leak)
            * dt;
        self.yr += (self.felt.torque * (arm.yield_rate / arm.rot_stiffness.max(1e-12))
            - self.yr / arm.yield_leak)
            * dt;
        let hist_len = self.hist.len();
        self.hist[self.head] = (seen_p, seen_q, self.yp, self.yr);
        self.head = (self.head + 1) % hist_len;
        // The oldest entry is the state seen `delay_steps` steps ago.
        let (old_p, old_q, old_yp, old_yr) = self.hist[self.head];
        let t_old = (t - self.delay_steps as f64 * dt).max(0.0);
        let plan_old = self.intent.at(t_old);
        let plan_now = self.intent.at(t);
        // Visual correction (leaky integral of the delayed seen error
        // from the intended path).
        let e = plan_old.p + old_yp - old_p;
        let er = pose::log(&(pose::exp(&old_yr) * plan_old.q * old_q.inverse()));
        self.c += (e * arm.correction_gain - self.c / arm.correction_leak) * dt;
        self.cr += (er * arm.correction_gain - self.cr / arm.correction_leak) * dt;
        let x_eq = plan_now.p + self.yp + self.c;
        let q_eq = pose::exp(&(self.cr + self.yr)) * plan_now.q;
        let (x, q, v, w) = (self.x, self.q, self.v, self.w);
        // Arm impedance plus feed-forward.
        let mut f = (x_eq - x) * arm.stiffness
            + (plan_now.v - v) * arm.damping
            + (plan_now.a * device.mass + plan_now.v * device.damping) * arm.feedforward;
        let mut tau = pose::log(&(q_eq * q.inverse())) * arm.rot_stiffness
            + (plan_now.w - w) * arm.rot_damping
            + (plan_now.alpha * device.inertia + plan_now.w * device.rot_damping) * arm.feedforward;
        // Motor noise and tremor.
        let fm = f.norm();
        let tm = tau.norm();
        for i in 0..3 {
            let tr = (2.0 * PI * mn.tremor_hz * t + self.phases[i]).sin();
            let trr = (2.0 * PI * mn.tremor_hz * t + self.phases[3 + i]).sin();
            f[i] +=
                mn.signal_dependent * fm * noise[6 + i] + mn.floor * noise[9 + i] + mn.tremor * tr;
            tau[i] += mn.signal_dependent * tm * noise[12 + i]
                + mn.rot_floor * noise[15 + i]
                + mn.rot_tremor * trr;
        }
        // The assist reads the current device state.
        let state = DeviceState {
            time: t,
            pose: Pose {
                position: x,
                orientation: q,
            },
            velocity: v,
            angular_velocity: w,
        };
        let wr = match assist {
            Some(a) => a.wrench(&state)?,
            None => Wrench::default(),
        };
        self.felt = wr;
        self.last_force = f;
        // Device dynamics (semi-implicit Euler).
        self.v += (f + wr.force - v * device.damping) * (dt / device.mass);
        self.x += self.v * dt;
        self.w += (tau + wr.torque - w * device.rot_damping) * (dt / device.inertia);
        self.q = pose::exp(&(self.w * dt)) * q;
        let ef = &mut self.efforts;
        ef.effort += f.norm() * dt;
        ef.torque_effort += tau.norm() * dt;
        let fa = wr.force.norm();
        ef.assist_effort += fa * dt;
        ef.max_assist_force = ef.max_assist_force.max(fa);
        // Noise processes.
        let mut z = [0.0f64; 18];
        fill_normal(rng, &mut z);
        for i in 0..6 {
            noise[i] = self.a_perc * noise[i] + self.b_perc * z[i];
        }
        for i in 6..18 {
            noise[i] = self.a_mot * noise[i] + self.b_mot * z[i];
        }
        if !(self.x.iter().all(|u| u.is_finite()) && self.w.iter().all(|u| u.is_finite())) {
            return Err(Error::Numerical(format!(
                "the simulated device state became non-finite at t = {t} s"
            )));
        }
        self.k += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn quiet() -> OperatorModel {
        let mut m = OperatorModel::default();
        let p = &mut m.perception;
        p.depth_sd = 0.0;
        p.lateral_sd = 0.0;
        p.orientation_sd = 0.0;
        p.noise_sd = 0.0;
        p.noise_orientation_sd = 0.0;
        let n = &mut m.motor;
        n.signal_dependent = 0.0;
        n.floor = 0.0;
        n.rot_floor = 0.0;
        n.tremor = 0.0;
        n.rot_tremor = 0.0;
        m
    }

    fn hold_plan() -> Plan {
        let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
        Plan {
            start,
            waypoints: vec![Waypoint {
                pose: start,
                landmark: 0,
            }],
            landmark_scales: vec![0.0],
        }
    }

    fn config(goal: Pose, time_limit: f64) -> TrialConfig {
        TrialConfig {
            dt: 0.001,
            time_limit,
            record_every: 10,
            goal: Goal {
                pose: goal,
                position_tol: 0.01,
                angle_tol: 0.1,
                max_speed: 0.05,
            },
            stop_at_goal: false,
        }
    }

    #[test]
    fn min_jerk_profile() {
        assert_eq!(min_jerk(-0.5), (0.0, 0.0, 0.0));
        assert_eq!(min_jerk(1.5), (1.0, 0.0, 0.0));
        let (s, ds, _) = min_jerk(0.5);
        assert!((s - 0.5).abs() < 1e-15 && (ds - 1.875).abs() < 1e-12);
        for i in 1..100 {
            let u = i as f64 / 100.0;
            let h = 1e-6;
            let (a, da, dda) = min_jerk(u);
            let (b, db, _) = min_jerk(u + h);
            assert!(((b - a) / h - da).abs() < 1e-4);
            assert!(((db - da) / h - dda).abs() < 1e-3);
        }
    }

    #[test]
    fn intent_applies_landmark_errors_and_overlaps() {
        let m = OperatorModel::default();
        let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
        let wp = |x: f64, l: usize| Waypoint {
            pose: Pose::new([x, 0.0, 0.0], UnitQuaternion::identity()),
            landmark: l,
        };
        let plan = Plan {
            start,
            waypoints: vec![wp(0.2, 1), wp(0.4, 1), wp(0.6, 0)],
            landmark_scales: vec![0.0, 1.0],
        };
        let mut rng = crate::rng::stream(1, "teleop-test", 0);
        let it = m.intent(&plan, &mut rng).unwrap();
        // Landmark 0 has scale 0: no error; landmark 1 moves both its waypoints alike.
        assert_eq!(it.landmarks[0].shift, [0.0; 3]);
        assert!((it.waypoints[2].position - plan.waypoints[2].pose.position).norm() == 0.0);
        let d0 = it.waypoints[0].position - plan.waypoints[0].pose.position;
        let d1 = it.waypoints[1].position - plan.waypoints[1].pose.position;
        assert!((d0 - d1).norm() < 1e-15 && d0.norm() > 0.0);
        // Depth is the component along the line of sight (x by default).
        assert!((d0.x - it.landmarks[1].depth).abs() < 1e-15);
        // Submovements start after the delay and overlap within the range.
        let s = &it.submovements;
        assert!((s[0].t0 - it.delay).abs() < 1e-15);
        for k in 1..s.len() {
            let done = (s[k].t0 - s[k - 1].t0) / s[k - 1].duration;
            assert!((1.0 - m.timing.overlap_max..=1.0 - m.timing.overlap_min).contains(&done));
        }
        // The intended path ends at the last intended waypoint.
        let end = it.pose_at(it.end_time() + 1.0);
        assert!((end.position - it.waypoints[2].position).norm() < 1e-12);
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let plan = hold_plan();
        let mut rng = crate::rng::stream(0, "teleop-test", 1);
        let mut m = OperatorModel::default();
        m.arm.stiffness = -1.0;
        assert!(m.intent(&plan, &mut rng).is_err());
        let mut m = OperatorModel::default();
        m.timing.overlap_max = 1.0;
        assert!(m.intent(&plan, &mut rng).is_err());
        let mut m = OperatorModel::default();
        m.perception.view_dir = [0.0; 3];
        assert!(m.intent(&plan, &mut rng).is_err());
        let m = OperatorModel::default();
        let mut bad = hold_plan();
        bad.waypoints[0].landmark = 3;
        assert!(m.intent(&bad, &mut rng).is_err());
        bad.waypoints.clear();
        assert!(m.intent(&bad, &mut rng).is_err());
        let cfg = TrialConfig {
            dt: 0.0,
            ..config(plan.start, 1.0)
        };
        assert!(m
            .simulate(&plan, &Device::default(), &FreeSpace, None, &cfg, &mut rng)
            .is_err());
    }

    /// A constant force along y.
    struct Push(f64);
    impl Assist for Push {
        fn reset(&mut self) {}
        fn wrench(&mut self, _: &DeviceState) -> Result<Wrench> {
            Ok(Wrench {
                force: Vector3::new(0.0, self.0, 0.0),
                torque: Vector3::zeros(),
            })
        }
    }

    #[test]
    fn a_steady_push_moves_the_device_by_the_static_compliance() {
        // Holding still against 2 N: the operator resists with K (1 + g tau)
        // (module docs, items 3 and 4); yielding adds rate tau_y F / K.
        let plan = hold_plan();
        for (rate, want) in [(0.0, 2.0 / 600.0), (1.0, 2.0 / 200.0 * (1.0 / 3.0 + 1.0))] {
            let mut m = quiet();
            m.arm.yield_rate = rate;
            let mut rng = crate::rng::stream(0, "teleop-test", 2);
            let mut push = Push(2.0);
            let t = m
                .simulate(
                    &plan,
                    &Device::default(),
                    &FreeSpace,
                    Some(&mut push),
                    &config(plan.start, 12.0),
                    &mut rng,
                )
                .unwrap();
            let y = t.poses.last().unwrap().position.y;
            assert!((y - want).abs() < 0.02 * want, "rate {rate}: {y} vs {want}");
            assert!((t.assist_effort - 2.0 * 12.0).abs() < 1e-6);
        }
    }

    #[test]
    fn a_reach_in_free_space_completes() {
        let m = OperatorModel::default();
        let start = Pose::new([0.0, 0.0, 0.0], UnitQuaternion::identity());
        let goal = Pose::new([0.3, 0.1, 0.0], UnitQuaternion::identity());
        let plan = Plan {
            start,
            waypoints: vec![Waypoint {
                pose: goal,
                landmark: 0,
            }],
            landmark_scales: vec![0.0],
        };
        let mut rng = crate::rng::stream(3, "teleop-test", 3);
        let cfg = TrialConfig {
            stop_at_goal: true,
            ..config(goal, 5.0)
        };
        let t = m
            .simulate(&plan, &Device::default(), &FreeSpace, None, &cfg, &mut rng)
            .unwrap();
        assert!(t.completed && !t.collided);
        let done = t.completion_time.unwrap();
        assert!(done > 1.0 && done < 3.0, "{done}");
        assert_eq!(t.duration, done);
        assert_eq!(*t.times.last().unwrap(), done);
    }
}
