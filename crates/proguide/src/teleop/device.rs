//! The haptic device, plans, goals, trial settings and scenes.

use super::*;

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
