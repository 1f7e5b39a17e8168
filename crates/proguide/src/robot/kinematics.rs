//! Forward kinematics, the geometric Jacobian and joint origins, without heap
//! allocation (every buffer is a fixed-size array of [`MAX_DOF`] entries).

use super::chain::{Chain, JointData};
use super::MAX_DOF;
use crate::error::Result;
use nalgebra::{Isometry3, Matrix3, Rotation3, SMatrix, Translation3, UnitQuaternion, Vector3};

/// A rigid transform as a rotation matrix and a translation: composing and
/// applying these is cheaper than with quaternions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rt {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Rt {
    pub(crate) const IDENTITY: Rt = Rt {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub(crate) fn mul(&self, o: &Rt) -> Rt {
        Rt {
            r: self.r * o.r,
            p: self.r * o.p + self.p,
        }
    }

    pub(crate) fn from_iso(t: &Isometry3<f64>) -> Rt {
        Rt {
            r: t.rotation.to_rotation_matrix().into_inner(),
            p: t.translation.vector,
        }
    }

    pub(crate) fn to_iso(self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.p),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r)),
        )
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues' formula).
#[inline]
pub(crate) fn rotation_about(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// The pose of body `i` in body `i - 1` at joint position `q`.
#[inline]
pub(crate) fn local_transform(d: &JointData, q: f64) -> Rt {
    if d.prismatic {
        Rt {
            r: d.rot,
            p: d.pos + d.rot * (d.axis * q),
        }
    } else {
        Rt {
            r: d.rot * rotation_about(&d.axis, q),
            p: d.pos,
        }
    }
}

/// The geometric Jacobian: 6 rows (linear velocity first, then angular
/// velocity, both in the base frame) by [`MAX_DOF`] columns, of which the
/// first [`Chain::dof`] are the joints' and the rest are zero.
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;

/// Every body frame of the chain in the base frame at one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    n: usize,
    body: [Rt; MAX_DOF],
    tip: Rt,
}

impl Frames {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Pose of the body moved by joint `i` (0-based), i.e. of joint `i`'s
    /// child link frame, in the base frame.
    #[track_caller]
    pub fn body_pose(&self, i: usize) -> Isometry3<f64> {
        assert!(i < self.n, "joint index {i} out of range (dof {})", self.n);
        self.body[i].to_iso()
    }

    /// Origin of joint `i` (0-based) in the base frame.
    #[track_caller]
    pub fn joint_origin(&self, i: usize) -> Vector3<f64> {
        assert!(i < self.n, "joint index {i} out of range (dof {})", self.n);
        self.body[i].p
    }

    /// Axis of joint `i` (0-based) in the base frame.
    #[track_caller]
    pub fn joint_axis(&self, i: usize, chain: &Chain) -> Vector3<f64> {
        assert!(i < self.n, "joint index {i} out of range (dof {})", self.n);
        self.body[i].r * chain.data[i].axis
    }

    pub(crate) fn body_rt(&self, i: usize) -> Rt {
        self.body[i]
    }

    pub(crate) fn tip_rt(&self) -> Rt {
        self.tip
    }

    /// Pose of the tip link in the base frame.
    pub fn tip_pose(&self) -> Isometry3<f64> {
        self.tip.to_iso()
    }

    /// Position of the tip link's origin in the base frame.
    pub fn tip_position(&self) -> Vector3<f64> {
        self.tip.p
    }

    /// Pose of a tool frame given in the tip frame, in the base frame.
    pub fn tool_pose(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        self.tip_rt().mul(&Rt::from_iso(tool)).to_iso()
    }
}

/// Points along the chain in the base frame: the base origin, every joint
/// origin (base to tip), then the tip origin. Consecutive points bound the
/// link segments (e.g. for capsule collision models); some may coincide
/// where joint axes intersect.
#[derive(Clone, Copy, Debug)]
pub struct JointOrigins {
    len: usize,
    points: [Vector3<f64>; MAX_DOF + 2],
}

impl JointOrigins {
    /// The points: `dof + 2` of them.
    pub fn as_slice(&self) -> &[Vector3<f64>] {
        &self.points[..self.len]
    }

    /// The segments between consecutive points, `(start, end)`.
    pub fn segments(&self) -> impl Iterator<Item = (Vector3<f64>, Vector3<f64>)> + '_ {
        self.as_slice().windows(2).map(|w| (w[0], w[1]))
    }
}

impl Chain {
    /// Every body frame at configuration `q` (length [`Chain::dof`]; panics otherwise).
    #[track_caller]
    pub fn frames(&self, q: &[f64]) -> Frames {
        self.assert_len("q", q);
        let mut body = [Rt::IDENTITY; MAX_DOF];
        let mut t = Rt::IDENTITY;
        for i in 0..q.len() {
            t = t.mul(&local_transform(&self.data[i], q[i]));
            body[i] = t;
        }
        Frames {
            n: q.len(),
            body,
            tip: t.mul(&Rt::from_iso(self.tip_offset())),
        }
    }

    /// Pose of the tip link in the base frame.
    #[track_caller]
    pub fn tip_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.frames(q).tip_pose()
    }

    /// Pose of a tool frame (given in the tip frame) in the base frame.
    #[track_caller]
    pub fn tool_pose(&self, q: &[f64], tool: &Isometry3<f64>) -> Isometry3<f64> {
        self.frames(q).tool_pose(tool)
    }

    /// Pose of any link of the chain (including links folded in by fixed joints).
    #[track_caller]
    pub fn link_pose(&self, q: &[f64], link: &str) -> Result<Isometry3<f64>> {
        let l = self.link(link)?;
        let f = self.frames(q);
        let body = if l.body == 0 {
            Rt::IDENTITY
        } else {
            f.body[l.body - 1]
        };
        Ok(body.mul(&Rt::from_iso(&l.offset)).to_iso())
    }

    /// The base origin, each joint origin and the tip origin (see [`JointOrigins`]).
    #[track_caller]
    pub fn joint_origins(&self, q: &[f64]) -> JointOrigins {
        let f = self.frames(q);
        let mut points = [Vector3::zeros(); MAX_DOF + 2];
        for i in 0..f.n {
            points[i + 1] = f.body[i].p;
        }
        points[f.n + 1] = f.tip.p;
        JointOrigins {
            len: f.n + 2,
            points,
        }
    }

    /// The geometric Jacobian at the tip frame's origin (see [`Jacobian`]).
    #[track_caller]
    pub fn jacobian(&self, q: &[f64]) -> Jacobian {
        let f = self.frames(q);
        self.jacobian_from_frames(&f, &f.tip.p)
    }

    /// The geometric Jacobian at a point given in the tip frame (e.g. a tool tip).
    #[track_caller]
    pub fn jacobian_at(&self, q: &[f64], point_in_tip: &Vector3<f64>) -> Jacobian {
        let f = self.frames(q);
        let p = f.tip.r * point_in_tip + f.tip.p;
        self.jacobian_from_frames(&f, &p)
    }

    /// The tool frame's pose and the Jacobian at its origin, from one pass.
    #[track_caller]
    pub fn tool_pose_and_jacobian(
        &self,
        q: &[f64],
        tool: &Isometry3<f64>,
    ) -> (Isometry3<f64>, Jacobian) {
        let (t, j) = self.tool_rt_and_jacobian(q, &Rt::from_iso(tool));
        (t.to_iso(), j)
    }

    #[inline]
    pub(crate) fn tool_rt_and_jacobian(&self, q: &[f64], tool: &Rt) -> (Rt, Jacobian) {
        let f = self.frames(q);
        let t = f.tip.mul(tool);
        (t, self.jacobian_from_frames(&f, &t.p))
    }

    /// Jacobian columns at the base-frame point `p`.
    #[inline]
    pub(crate) fn jacobian_from_frames(&self, f: &Frames, p: &Vector3<f64>) -> Jacobian {
        let mut j = Jacobian::zeros();
        for i in 0..f.n {
            let z = f.body[i].r * self.data[i].axis;
            if self.data[i].prismatic {
                j.fixed_view_mut::<3, 1>(0, i).copy_from(&z);
            } else {
                let v = z.cross(&(p - f.body[i].p));
                j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
                j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
            }
        }
        j
    }
}
