//! The teleoperated arm in a changing scene (paper §5.4, Fig. 11): a
//! simulated operator drives the tool tip of a simulated 7-DoF arm through a
//! haptic device around a cylinder to a target, while a scripted second
//! person moves the cylinder or the target; with the guide, the device
//! feels a virtual guide re-inferred from the arm task's GP mapping on every
//! change.
//!
//! # One trial
//! 1. **Scene** (the arm task's numbers): the table region
//!    `x in [0.40, 0.70]`, `y in [-0.35, 0.35]` m, the tool tip starting at
//!    `s = (0.45, -0.30)` at the fixed height 0.25 m, a cylinder (radius
//!    0.04 m, height 0.30 m) at `p`, the target at `g`; the environment of the
//!    mapping is `e = (x_p, y_p, x_g, y_g)`. The first scene of a trial puts
//!    the target anywhere on the table at least [`ScriptSettings::min_reach`]
//!    from the start and the cylinder *in the way*: on the straight line
//!    from the start to the target (a uniform fraction in
//!    [`ScriptSettings::in_way`]) with a normal lateral offset (standard
//!    deviation [`ScriptSettings::lateral_sd`]), kept on the table and at
//!    least 0.1 m from the start and the target (the arm task's exclusions).
//! 2. **The second person** ([`Script`]) makes one to three changes
//!    (uniform), at times drawn uniformly in [`ScriptSettings::window`]
//!    (sorted, at least [`ScriptSettings::min_gap`] apart). Each change moves
//!    the cylinder (probability [`ScriptSettings::cylinder_prob`]) back into
//!    the way of the current target, drawn as in the first scene, or the
//!    target to a new uniform place on the table. The object is moved at
//!    once. A person does not drop a cylinder onto a robot: each change has
//!    a list of candidate positions, drawn in advance, and takes the first
//!    that keeps the cylinder [`ScriptSettings::place_clearance`] from the
//!    tool tip and clear of every link capsule by that much (a target at
//!    least 0.1 m from the cylinder); with none, the change is skipped. Only
//!    this choice depends on the trial's state.
//! 3. **The operator** ([`proguide::teleop`]'s seeded model: perception
//!    errors, reaction delay, minimum-jerk submovements, arm impedance,
//!    motor noise, a mass-damper device) plans from what it *perceives*:
//!    each object's position is misjudged (a landmark error, scale
//!    [`TeleopSettings::cylinder_scale`] for the cylinder and
//!    [`TeleopSettings::target_scale`] for the flat target; depth is judged
//!    worst, along the line of sight of an operator looking at the table
//!    from the front, `view_dir`). Its plan goes straight to the target, or,
//!    when that line passes the cylinder closer than
//!    [`TeleopSettings::intended_clearance`] (from the axis), through one via
//!    point that far from the cylinder's axis, square to the line, on the
//!    shorter side ([`operator_waypoints`]). After a change it takes a
//!    **notice delay** ([`TeleopSettings::notice_delay`], standard deviation
//!    [`TeleopSettings::notice_delay_sd`], at least 0.15 s) to see it, misjudges
//!    the moved object anew, and replans from the seen tool position
//!    ([`proguide::teleop::Intent::replan`]: the movement under way is
//!    stopped, its velocity decaying over about 0.1 s, and the new plan starts
//!    where it comes to rest). Its visual feedback watches
//!    the robot's tool tip, not the device.
//! 4. **Device to robot**: the device position is the commanded tool-tip
//!    position `(x, y)` (1:1, clamped to [`TeleopSettings::workspace`]); the
//!    height is fixed at 0.25 m and the tool points down. At every tick
//!    (1 kHz) the inverse kinematics ([`IkSolver`], tool down, warm-started
//!    from the previous tick) gives the joint reference, its finite
//!    difference the reference velocity, and the arm's computed-torque
//!    controller ([`Executor::step_toward`]) drives the simulated plant (link
//!    masses +10 %, viscous friction 0.5 N m s/rad: the model mismatch of the
//!    arm experiments).
//! 5. **The guide** (guided condition): at the start and after every change
//!    the environment goes to the mapping ([`GuideSource`]), the inferred
//!    ProMP becomes a new [`Guide`] (2-D, the default force law with
//!    re-acquisition, [`proguide::tasks::arm::GUIDE_REACQUIRE`]), and it
//!    replaces the old one [`TeleopSettings::reinfer_latency`] after the
//!    change (the modelled time of tracking the object and re-inferring; the
//!    measured latency is reported beside it, never used in the simulation,
//!    so results do not depend on the machine). With a multimodal mapping
//!    the mode the operator is in is tracked ([`TeleopSettings::track_modes`])
//!    and a mode takes over by the library's clear-ahead rule
//!    ([`proguide::guide::ModeTracker::join`], [`take_mode`]): conditioned on
//!    the tool and the target, refused when its mean ahead of the tool passes
//!    the cylinder's axis closer than [`MODE_CLEARANCE`]. The guide captures
//!    the tool near the end of its mean ([`proguide::tasks::arm::GUIDE_END_CAPTURE`]). In the bent
//!    variant ([`TeleopSettings::detour`], off by default) the guide is then
//!    mended where its mean leads into the cylinder, off the table or round
//!    the target ([`detour`]).
//!    After a swap the guide's
//!    phase is searched on the whole new mean. The guided operator sees the
//!    guide's tube (as in Fig. 11) and takes its side of the cylinder when it
//!    plans; its via point is still its own misjudged one.
//! 6. **Outcomes**: a *collision* is any tick at which the tool (capsule
//!    radius 0.02 m from the link-7 origin to the tip) or a link capsule
//!    (radius 0.07 m between consecutive joint origins) intersects the
//!    cylinder where it stands then ([`arm_cylinder_distance`]; the tool moves
//!    less than 1 mm per tick, far below the radii, so checking each tick
//!    misses nothing). Contacts are counted, not simulated: the trial goes
//!    on. *Completed*: the tool tip within [`TeleopSettings::goal_tolerance`]
//!    of the current target, slower than [`TeleopSettings::goal_speed`],
//!    before [`TeleopSettings::time_limit`]; *success*: completed without a
//!    collision. *Time*: the completion time.
//!
//! # Determinism
//! Trial `i` reads four seeded streams (`teleop-script`, `teleop-perception`,
//! `teleop-replan`, `teleop-operator`, index `i`), the same in both
//! conditions (a paired comparison: the same scenes, changes, misperceptions,
//! timing and motor noise). Trials run in parallel; the results do not depend
//! on the number of threads.

use crate::summary::TrialOutcome;
use nalgebra::{UnitQuaternion, Vector3};
use proguide::error::{Error, Result};
use proguide::gaussian::{Covariance, Gaussian};
use proguide::geometry::Cylinder;
use proguide::guide::{Guide, GuideConfig, GuideInput, GuideOutput};
use proguide::mapping::MappingModel;
use proguide::pose::Pose;
use proguide::promp::{default_dof_names, ProMp};
use proguide::rng::Rng;
use proguide::robot::{
    joint_vector, tool_offset, Chain, Executor, ExecutorConfig, IkConfig, IkSolver, IkTarget,
    JointState, Plan as JointPlan, ARM_TOOL_LENGTH,
};
use proguide::teleop::{
    Assist, Device, DeviceState, LandmarkError, OperatorModel, Plan, Waypoint, Wrench,
};
use rand::RngExt;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

use proguide::tasks::arm::{capsule_clearance, TABLE};
pub use proguide::tasks::arm::{
    CYLINDER_HEIGHT, CYLINDER_RADIUS, MIN_SEPARATION, START, TIP_HEIGHT as TOOL_HEIGHT,
};

/// Radius of the link capsules, m (the arm task's).
pub const LINK_RADIUS: f64 = 0.07;
/// Radius of the tool capsule, m (the arm task's).
pub const TOOL_RADIUS: f64 = 0.02;
pub(crate) const TABLE_X: [f64; 2] = TABLE[0];
pub(crate) const TABLE_Y: [f64; 2] = TABLE[1];

mod detour;
mod scene;
mod script;
mod settings;
mod slave;
mod stats;
mod study;
mod takeover;
mod trial;

pub use detour::*;
pub use scene::*;
pub use script::*;
pub use settings::*;
pub use slave::*;
pub use stats::*;
pub use study::*;
pub use takeover::*;
pub use trial::*;
