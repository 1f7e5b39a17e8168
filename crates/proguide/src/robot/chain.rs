//! The serial chain: joints, their fixed origins, limits and the inertia of
//! the body each one moves.

use super::MAX_DOF;
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Matrix3, Unit, Vector3};

/// The kind of a movable joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within `[lower, upper]`.
    Revolute,
    /// Rotation about the axis without limits (the limits are infinite).
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

impl JointKind {
    /// Whether the joint translates rather than rotates.
    pub fn is_prismatic(self) -> bool {
        matches!(self, JointKind::Prismatic)
    }
}

/// Joint limits as read from the URDF `<limit>` element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower position limit (rad or m); `-inf` for continuous joints.
    pub lower: f64,
    /// Upper position limit (rad or m); `+inf` for continuous joints.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s); `+inf` when the URDF gives none.
    pub velocity: f64,
    /// Effort limit (N·m or N); `+inf` when the URDF gives none.
    pub effort: f64,
}

impl Limits {
    /// No limits at all.
    pub const NONE: Limits = Limits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };

    /// Clamp a position into `[lower, upper]`.
    pub fn clamp(&self, q: f64) -> f64 {
        q.max(self.lower).min(self.upper)
    }

    /// The middle of the position range, or 0 when a side is unbounded.
    pub fn middle(&self) -> f64 {
        if self.lower.is_finite() && self.upper.is_finite() {
            0.5 * (self.lower + self.upper)
        } else {
            0.0
        }
    }
}

/// The inertia of a rigid body: mass, centre of mass and rotational inertia
/// about the centre of mass, all expressed in the body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body axes (kg·m²).
    pub inertia: Matrix3<f64>,
}

impl Inertia {
    /// A massless body.
    pub fn zero() -> Inertia {
        Inertia {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body expressed in another frame: `frame_from_body` maps body
    /// coordinates to the new frame's.
    pub fn transformed(&self, frame_from_body: &Isometry3<f64>) -> Inertia {
        let r = frame_from_body.rotation.to_rotation_matrix().into_inner();
        Inertia {
            mass: self.mass,
            com: frame_from_body.transform_point(&self.com.into()).coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Two bodies rigidly joined, both expressed in the same frame (parallel
    /// axis theorem about the combined centre of mass).
    pub fn combined(&self, other: &Inertia) -> Inertia {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            // Massless parts may still carry rotational inertia in a URDF;
            // without mass there is no centre to shift it to.
            return Inertia {
                mass: 0.0,
                com: Vector3::zeros(),
                inertia: self.inertia + other.inertia,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |b: &Inertia| {
            let d = b.com - com;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Inertia {
            mass: m,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    /// Every inertial parameter multiplied by `factor` (a uniformly denser body:
    /// mass and rotational inertia scale, the centre of mass stays).
    pub fn scaled(&self, factor: f64) -> Inertia {
        Inertia {
            mass: self.mass * factor,
            com: self.com,
            inertia: self.inertia * factor,
        }
    }
}

/// One movable joint of a [`Chain`] and the body it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint's (= its child body's) frame.
    pub axis: Unit<Vector3<f64>>,
    /// The joint frame at `q = 0` in the previous body's frame (the base's for
    /// the first joint), with any fixed joints in between folded in.
    pub origin: Isometry3<f64>,
    /// Position, velocity and effort limits.
    pub limits: Limits,
    /// The URDF child link (the body frame is this link's frame).
    pub link: String,
    /// Inertia of the body moved by this joint, in its frame, including every
    /// link attached to it by fixed joints along the chain.
    pub inertia: Inertia,
}

/// A link of the URDF that lies on the chain, and where its frame sits.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainLink {
    /// URDF link name.
    pub name: String,
    /// The body it is attached to: 0 for the fixed base, `i` for the body of
    /// joint `i` (1-based).
    pub body: usize,
    /// The link frame in that body's frame.
    pub offset: Isometry3<f64>,
}

/// Precomputed per-joint data used by the allocation-free algorithms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointData {
    /// Rotation of the joint frame at `q = 0` in the parent body frame.
    pub rot: Matrix3<f64>,
    /// Position of the joint origin in the parent body frame.
    pub pos: Vector3<f64>,
    /// Unit axis in the body frame.
    pub axis: Vector3<f64>,
    /// Prismatic (true) or rotational (false).
    pub prismatic: bool,
    /// Mass of the body.
    pub mass: f64,
    /// First moment `mass * com` in the body frame.
    pub h: Vector3<f64>,
    /// Rotational inertia about the body frame's origin.
    pub io: Matrix3<f64>,
}

impl JointData {
    pub(crate) const ZERO: JointData = JointData {
        rot: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        pos: Vector3::new(0.0, 0.0, 0.0),
        axis: Vector3::new(0.0, 0.0, 1.0),
        prismatic: false,
        mass: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        io: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    fn new(j: &Joint) -> JointData {
        let c = j.inertia.com;
        let m = j.inertia.mass;
        JointData {
            rot: j.origin.rotation.to_rotation_matrix().into_inner(),
            pos: j.origin.translation.vector,
            axis: j.axis.into_inner(),
            prismatic: j.kind.is_prismatic(),
            mass: m,
            h: c * m,
            io: j.inertia.inertia
                + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }
}

/// A serial kinematic chain from a fixed base link to a tip link, with the
/// inertia of every moving body (Featherstone's model of a fixed-base serial
/// manipulator).
///
/// Body `i` (1-based) is the frame of joint `i`'s child link; the pose of body
/// `i` in body `i - 1` is `origin_i * motion_i(q_i)`. Links joined by fixed
/// joints are folded into the body before them (their inertia added, their
/// frames kept as [`ChainLink`] offsets); the tip frame is `tip_offset` in
/// the last body.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    name: String,
    base: String,
    tip: String,
    joints: Vec<Joint>,
    tip_offset: Isometry3<f64>,
    links: Vec<ChainLink>,
    pub(crate) data: [JointData; MAX_DOF],
    /// Gravity in the base frame (default `(0, 0, -9.81)` m/s²).
    pub gravity: Vector3<f64>,
}

impl Chain {
    /// A chain from its joints (base to tip) and the tip frame in the last body.
    ///
    /// `links` lists the URDF links on the chain (for [`Chain::link_pose`]);
    /// the base, each joint's child link and the tip are added when missing.
    pub fn new(
        name: impl Into<String>,
        base: impl Into<String>,
        tip: impl Into<String>,
        joints: Vec<Joint>,
        tip_offset: Isometry3<f64>,
        mut links: Vec<ChainLink>,
    ) -> Result<Chain> {
        let (name, base, tip) = (name.into(), base.into(), tip.into());
        if joints.is_empty() {
            return Err(Error::invalid(
                "robot",
                format!("the chain from \"{base}\" to \"{tip}\" has no movable joint"),
            ));
        }
        if joints.len() > MAX_DOF {
            return Err(Error::invalid(
                "robot",
                format!(
                    "the chain from \"{base}\" to \"{tip}\" has {} movable joints; at most {MAX_DOF} are supported",
                    joints.len()
                ),
            ));
        }
        for j in &joints {
            let finite = j.origin.translation.vector.iter().all(|v| v.is_finite())
                && j.origin.rotation.coords.iter().all(|v| v.is_finite())
                && j.axis.iter().all(|v| v.is_finite())
                && j.inertia.mass.is_finite()
                && j.inertia.com.iter().all(|v| v.is_finite())
                && j.inertia.inertia.iter().all(|v| v.is_finite());
            if !finite {
                return Err(Error::invalid(
                    format!("joint \"{}\"", j.name),
                    "non-finite origin, axis or inertia",
                ));
            }
            if j.inertia.mass < 0.0 {
                return Err(Error::invalid(
                    format!("link \"{}\"", j.link),
                    "negative mass",
                ));
            }
            if !(j.limits.lower <= j.limits.upper) {
                return Err(Error::invalid(
                    format!("joint \"{}\"", j.name),
                    format!(
                        "lower limit {} is above upper limit {}",
                        j.limits.lower, j.limits.upper
                    ),
                ));
            }
        }
        let mut add = |n: &str, body: usize, offset: Isometry3<f64>| {
            if !links.iter().any(|l| l.name == n) {
                links.push(ChainLink {
                    name: n.to_string(),
                    body,
                    offset,
                });
            }
        };
        add(&base, 0, Isometry3::identity());
        for (i, j) in joints.iter().enumerate() {
            add(&j.link, i + 1, Isometry3::identity());
        }
        add(&tip, joints.len(), tip_offset);
        let mut data = [JointData::ZERO; MAX_DOF];
        for (d, j) in data.iter_mut().zip(&joints) {
            *d = JointData::new(j);
        }
        Ok(Chain {
            name,
            base,
            tip,
            joints,
            tip_offset,
            links,
            data,
            gravity: Vector3::new(0.0, 0.0, -9.81),
        })
    }

    /// The robot's name (URDF `<robot name>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The base (root) link.
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// The tip link.
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The movable joints, base to tip.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Joint names, base to tip.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Lower position limits.
    pub fn lower(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.lower).collect()
    }

    /// Upper position limits.
    pub fn upper(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.upper).collect()
    }

    /// The tip frame in the last body's frame.
    pub fn tip_offset(&self) -> &Isometry3<f64> {
        &self.tip_offset
    }

    /// The URDF links on the chain and where they sit.
    pub fn links(&self) -> &[ChainLink] {
        &self.links
    }

    /// Find a link of the chain by name.
    pub fn link(&self, name: &str) -> Result<&ChainLink> {
        self.links.iter().find(|l| l.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).collect();
            Error::invalid(
                "link",
                format!(
                    "\"{name}\" is not on the chain from \"{}\" to \"{}\"; links: {}",
                    self.base,
                    self.tip,
                    names.join(", ")
                ),
            )
        })
    }

    /// The same chain with every body's inertial parameters multiplied by
    /// `factor` (e.g. 1.1 for a plant 10 % heavier than the model).
    pub fn with_inertia_scale(&self, factor: f64) -> Chain {
        let mut c = self.clone();
        for (j, d) in c.joints.iter_mut().zip(c.data.iter_mut()) {
            j.inertia = j.inertia.scaled(factor);
            *d = JointData::new(j);
        }
        c
    }

    /// Check a joint vector given by a user: `dof` values, all finite.
    /// `field` names it in the error (e.g. `--q`).
    pub fn check_joint_vector(&self, field: &str, v: &[f64]) -> Result<()> {
        if v.len() != self.dof() {
            return Err(Error::invalid(
                field,
                format!(
                    "expected {} values (one per joint of {}), got {}",
                    self.dof(),
                    self.name,
                    v.len()
                ),
            ));
        }
        crate::error::check_finite(field, v)
    }

    /// Panic with a clear message when a joint slice has the wrong length
    /// (programmer error; user input goes through [`Chain::check_joint_vector`]).
    #[track_caller]
    pub(crate) fn assert_len(&self, what: &str, v: &[f64]) {
        assert_eq!(
            v.len(),
            self.dof(),
            "{what}: expected {} joint values, got {}",
            self.dof(),
            v.len()
        );
    }

    /// Clamp a configuration into the joint limits, in place.
    pub fn clamp_to_limits(&self, q: &mut [f64]) {
        for (qi, j) in q.iter_mut().zip(&self.joints) {
            *qi = j.limits.clamp(*qi);
        }
    }

    /// Whether every joint of `q` is within its limits (with slack `tol`).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.iter()
            .zip(&self.joints)
            .all(|(&qi, j)| qi >= j.limits.lower - tol && qi <= j.limits.upper + tol)
    }
}
