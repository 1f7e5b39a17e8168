//! Poses and orientations for 6-D trajectory distributions (docs/README.md `pose`;
//! the beam of paper §5.1 and the arm's end effector of §5.4 move in position
//! *and* orientation).
//!
//! A ProMP, PRO, conditioning and the GP mapping all work on vectors, so an
//! orientation is represented by a **rotation vector relative to a reference
//! orientation** `q_ref`, and a pose trajectory becomes a 6-DoF trajectory
//! `(x, y, z, rx, ry, rz)` that every part of the library handles unchanged.
//!
//! # Convention
//! * Quaternions are `(w, x, y, z)` (scalar first), unit norm, Hamilton
//!   product, and an orientation `q` maps body-frame vectors into the world
//!   frame (`v_world = q v_body q^-1`).
//! * The rotation vector of `q` is the **body-frame relative rotation** from
//!   the reference: `r = log(q_ref^-1 q)`, and back `q = q_ref exp(r)`. So `r`
//!   is the axis-angle (axis times angle, radians) of the rotation that takes
//!   the reference frame to `q`, expressed in the reference's own axes.
//! * `log` is the shortest rotation: `|r| <= pi`. `q` and `-q` are the same
//!   orientation (the double cover) and give the same `r`.
//!
//! # Reference orientation
//! [`PoseFrame::from_pose_demos`] uses the demonstrations' **mean start
//! orientation**: the chordal (Frobenius) mean of their first samples'
//! rotations, computed as the dominant eigenvector of `sum_i q_i q_i^T`
//! (Markley et al. 2007): the orientation minimizing the sum of squared
//! chordal distances. For clustered orientations it agrees closely with the
//! normalized sum of sign-aligned quaternions, but needs no choice of
//! hemisphere: sign-flipped inputs do not change it.
//!
//! # Continuity and what happens past pi
//! The shortest `log` jumps where a movement crosses a rotation of `pi` away
//! from the reference (`r` flips from about `pi u` to about `-pi u`). A
//! demonstration is therefore converted sample by sample with
//! [`rotvec_near`]: every rotation vector of the same orientation is
//! `(theta + 2 pi k) u` for an integer `k` (with `theta in [0, pi]`, `u` the
//! shortest rotation's axis), and the one nearest the previous sample's is
//! taken. This is the same as picking `q` or `-q` to stay near the previous
//! sample before taking the log, extended past a full turn. The first sample
//! uses the shortest rotation (`|r| <= pi`; the reference is the mean start,
//! so starts sit well inside that ball unless they differ among themselves by
//! about `pi`). A demonstration that turns by more than `pi` from the
//! reference keeps a continuous curve whose length `|r|` simply grows past
//! `pi` (a turn of 270 degrees about `z` reads `r = (0, 0, 3 pi / 2)`);
//! `exp` maps any `r` back, so fitting, sampling and conditioning work there
//! too. Two limits remain, as for any vector parameterization of rotations:
//! far from the reference, equal steps in `r` are no longer equal rotation
//! steps, and averaging demonstrations that turn in *opposite* directions to
//! the same orientation (`+pi` and `-pi`) averages two different curves.

use crate::error::{check_finite, Error, Result};
use crate::promp::{Demo, FitConfig, ProMp};
use nalgebra::{Matrix3, Matrix4, Quaternion, SymmetricEigen, UnitQuaternion, Vector3, Vector4};
use std::f64::consts::PI;

/// A unit quaternion `(w, x, y, z)`.
pub type Quat = UnitQuaternion<f64>;

/// DoF names of a 6-D pose ProMP: position, then the rotation vector.
pub const POSE_DOF_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Smallest quaternion norm accepted before normalizing (a zero quaternion is
/// not an orientation).
pub const MIN_QUAT_NORM: f64 = 1e-9;

/// A position and an orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position `(x, y, z)`.
    pub position: Vector3<f64>,
    /// Orientation (body to world).
    pub orientation: Quat,
}

impl Pose {
    /// A pose from a position and an orientation.
    pub fn new(position: [f64; 3], orientation: Quat) -> Pose {
        Pose {
            position: Vector3::from(position),
            orientation,
        }
    }

    /// A pose from a row `x, y, z, qw, qx, qy, qz` (the 7-value demonstration
    /// format). The quaternion is normalized; a non-finite value or a
    /// quaternion of norm below [`MIN_QUAT_NORM`] is an error.
    pub fn from_row(row: &[f64]) -> Result<Pose> {
        if row.len() != 7 {
            return Err(Error::invalid(
                "pose",
                format!(
                    "expected 7 values (x, y, z, qw, qx, qy, qz), got {}",
                    row.len()
                ),
            ));
        }
        check_finite("pose", row)?;
        let q = quat_from_wxyz([row[3], row[4], row[5], row[6]])?;
        Ok(Pose::new([row[0], row[1], row[2]], q))
    }

    /// The row `x, y, z, qw, qx, qy, qz` (the quaternion as stored).
    pub fn to_row(&self) -> [f64; 7] {
        let q = self.orientation.quaternion();
        [
            self.position.x,
            self.position.y,
            self.position.z,
            q.w,
            q.i,
            q.j,
            q.k,
        ]
    }
}

/// A unit quaternion from `(w, x, y, z)`, normalized. Errors when a value is
/// not finite or the norm is below [`MIN_QUAT_NORM`].
pub fn quat_from_wxyz(q: [f64; 4]) -> Result<Quat> {
    check_finite("quaternion", &q)?;
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n >= MIN_QUAT_NORM) {
        return Err(Error::invalid(
            "quaternion",
            format!("norm {n} is too small to be an orientation"),
        ));
    }
    Ok(UnitQuaternion::new_unchecked(Quaternion::new(
        q[0] / n,
        q[1] / n,
        q[2] / n,
        q[3] / n,
    )))
}

/// The rotation vector (axis times angle) of the **shortest** rotation `q`
/// represents: `|r| <= pi`, the same for `q` and `-q`.
///
/// Uses `theta = 2 atan2(|v|, |w|)`, accurate to rounding for every angle
/// (unlike `acos(w)` near the identity).
pub fn log(q: &Quat) -> Vector3<f64> {
    let qq = q.quaternion();
    let (w, v) = if qq.w < 0.0 {
        (-qq.w, -qq.imag())
    } else {
        (qq.w, qq.imag())
    };
    let s = v.norm();
    if s < 1e-8 {
        // theta / s = 2 atan2(s, w) / s = (2 / w) (1 - s^2 / (3 w^2) + ...)
        v * (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
    } else {
        v * (2.0 * s.atan2(w) / s)
    }
}

/// The unit quaternion `exp(r)` of a rotation vector `r` (any length):
/// `(cos(|r|/2), sin(|r|/2) r / |r|)`.
pub fn exp(r: &Vector3<f64>) -> Quat {
    let t = r.norm();
    let (c, k) = if t < 1e-6 {
        // sin(t/2)/t = 1/2 - t^2/48 + t^4/3840
        let t2 = t * t;
        (1.0 - t2 / 8.0 + t2 * t2 / 384.0, 0.5 - t2 / 48.0)
    } else {
        ((0.5 * t).cos(), (0.5 * t).sin() / t)
    };
    UnitQuaternion::new_normalize(Quaternion::new(c, r.x * k, r.y * k, r.z * k))
}

/// The body-frame rotation vector of `q` relative to `q_ref`:
/// `r = log(q_ref^-1 q)`, the shortest one (`|r| <= pi`).
pub fn log_rel(q_ref: &Quat, q: &Quat) -> Vector3<f64> {
    log(&(q_ref.inverse() * q))
}

/// The orientation `q_ref exp(r)` of a body-frame rotation vector `r`
/// relative to `q_ref` (inverse of [`log_rel`]).
pub fn exp_rel(q_ref: &Quat, r: &Vector3<f64>) -> Quat {
    q_ref * exp(r)
}

/// The rotation vector of `q` that is nearest to `prev` among all rotation
/// vectors of the same orientation, `(theta + 2 pi k) u` for integer `k`
/// (`theta u` = [`log`]`(q)`). Used to keep consecutive samples continuous
/// across `|r| = pi` and beyond (module docs). When `q` is (numerically) the
/// identity its axis is undefined; then `u` is taken along `prev`.
pub fn rotvec_near(q: &Quat, prev: &Vector3<f64>) -> Vector3<f64> {
    let r0 = log(q);
    let theta = r0.norm();
    let u = if theta > 1e-12 {
        r0 / theta
    } else {
        let pn = prev.norm();
        if pn < PI {
            return r0;
        }
        prev / pn
    };
    // minimize |(theta + 2 pi k) u - prev| over k: along u this is a 1-D
    // nearest multiple.
    let k = ((prev.dot(&u) - theta) / (2.0 * PI)).round();
    u * (theta + 2.0 * PI * k)
}

/// The angle (radians, in `[0, pi]`) of the rotation between two
/// orientations; sign-flipped quaternions are at angle 0.
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    log(&(a.inverse() * b)).norm()
}

/// The chordal mean orientation: the dominant eigenvector of
/// `sum_i q_i q_i^T` (Markley et al. 2007), close to the normalized sum of
/// sign-aligned quaternions for clustered inputs and independent of their
/// signs. Returned with `w >= 0`. Errors when `qs` is empty.
pub fn mean_orientation(qs: &[Quat]) -> Result<Quat> {
    if qs.is_empty() {
        return Err(Error::invalid("orientations", "no orientations to average"));
    }
    let mut m = Matrix4::<f64>::zeros();
    for q in qs {
        let c = q.quaternion().coords; // (x, y, z, w)
        m += c * c.transpose();
    }
    let eig = SymmetricEigen::new(m);
    let imax = eig.eigenvalues.imax();
    let v: Vector4<f64> = eig.eigenvectors.column(imax).into_owned();
    let sign = if v[3] < 0.0 { -1.0 } else { 1.0 };
    Ok(UnitQuaternion::new_normalize(Quaternion::new(
        sign * v[3],
        sign * v[0],
        sign * v[1],
        sign * v[2],
    )))
}

/// The right Jacobian of the SO(3) exponential: `exp(r + d) ~ exp(r) exp(J_r(r) d)`
/// for a small `d`. Maps a perturbation of the rotation vector to the
/// body-frame rotation it causes; the guide uses it to express the
/// orientation covariance in the body frame of the mean orientation.
pub fn right_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let t = r.norm();
    let k = r.cross_matrix();
    let (a, b) = if t < 1e-5 {
        let t2 = t * t;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t2 = t * t;
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    Matrix3::identity() - k * a + k * k * b
}

/// The reference orientation of a 6-D pose trajectory representation, with
/// the conversions between poses and `(x, y, z, rx, ry, rz)` rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    /// Reference orientation `q_ref`: rotation vectors are `log(q_ref^-1 q)`.
    pub q_ref: Quat,
}

impl Default for PoseFrame {
    /// The identity reference (rotation vectors in the world frame's axes).
    fn default() -> Self {
        PoseFrame {
            q_ref: UnitQuaternion::identity(),
        }
    }
}

impl PoseFrame {
    /// A frame with the given reference orientation.
    pub fn new(q_ref: Quat) -> PoseFrame {
        PoseFrame { q_ref }
    }

    /// The frame whose reference is the mean start orientation of 7-value
    /// demonstrations (rows `x, y, z, qw, qx, qy, qz`; see the module docs).
    pub fn from_pose_demos(demos: &[Demo]) -> Result<PoseFrame> {
        if demos.is_empty() {
            return Err(Error::invalid("demos", "no demonstrations"));
        }
        let starts = demos
            .iter()
            .enumerate()
            .map(|(i, d)| {
                check_pose_demo(d, i)?;
                Pose::from_row(&d.points[..7])
                    .map(|p| p.orientation)
                    .map_err(|e| sample_err(e, i, 0))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(PoseFrame::new(mean_orientation(&starts)?))
    }

    /// The shortest rotation vector of `q` relative to the reference.
    pub fn rotvec(&self, q: &Quat) -> Vector3<f64> {
        log_rel(&self.q_ref, q)
    }

    /// The rotation vector of `q` relative to the reference that is nearest
    /// `prev` (see [`rotvec_near`]).
    pub fn rotvec_near(&self, q: &Quat, prev: &Vector3<f64>) -> Vector3<f64> {
        rotvec_near(&(self.q_ref.inverse() * q), prev)
    }

    /// The orientation `q_ref exp(r)`.
    pub fn orientation(&self, r: &Vector3<f64>) -> Quat {
        exp_rel(&self.q_ref, r)
    }

    /// A pose from a 6-D row `x, y, z, rx, ry, rz`.
    #[track_caller]
    pub fn pose(&self, row: &[f64]) -> Pose {
        assert!(row.len() >= 6, "a pose row needs 6 values");
        Pose::new(
            [row[0], row[1], row[2]],
            self.orientation(&Vector3::new(row[3], row[4], row[5])),
        )
    }

    /// A 6-DoF demonstration `(x, y, z, rx, ry, rz)` from a 7-value one
    /// (`x, y, z, qw, qx, qy, qz` per sample), with continuous rotation
    /// vectors (module docs). Quaternions are normalized; a non-finite value
    /// or a zero quaternion is an error naming the sample.
    pub fn demo_to_6d(&self, demo: &Demo) -> Result<Demo> {
        check_pose_demo(demo, 0).map_err(|e| match e {
            Error::Invalid { message, .. } => Error::invalid("demo", message),
            other => other,
        })?;
        let n = demo.len();
        let mut points = Vec::with_capacity(n * 6);
        let mut prev: Option<Vector3<f64>> = None;
        for i in 0..n {
            let p = Pose::from_row(&demo.points[i * 7..(i + 1) * 7]).map_err(|e| match e {
                Error::Invalid { field, message } => {
                    Error::invalid(format!("demo: sample {i}: {field}"), message)
                }
                other => other,
            })?;
            let r = match prev {
                None => self.rotvec(&p.orientation),
                Some(pr) => self.rotvec_near(&p.orientation, &pr),
            };
            prev = Some(r);
            points.extend_from_slice(&[p.position.x, p.position.y, p.position.z, r.x, r.y, r.z]);
        }
        Ok(Demo {
            dofs: 6,
            points,
            times: demo.times.clone(),
        })
    }

    /// [`PoseFrame::demo_to_6d`] for several demonstrations; errors name the
    /// demonstration (`demo 3: sample 12: ...`).
    pub fn demos_to_6d(&self, demos: &[Demo]) -> Result<Vec<Demo>> {
        demos
            .iter()
            .enumerate()
            .map(|(i, d)| {
                self.demo_to_6d(d).map_err(|e| match e {
                    Error::Invalid { field, message } => {
                        Error::invalid(field.replacen("demo", &format!("demo {i}"), 1), message)
                    }
                    other => other,
                })
            })
            .collect()
    }

    /// Poses from a 6-D trajectory (row-major `T x 6`, e.g. a ProMP's mean
    /// or a sample).
    pub fn poses(&self, trajectory: &[f64]) -> Result<Vec<Pose>> {
        if !trajectory.len().is_multiple_of(6) {
            return Err(Error::invalid(
                "trajectory",
                format!(
                    "a pose trajectory has 6 values per step, got {} values",
                    trajectory.len()
                ),
            ));
        }
        check_finite("trajectory", trajectory)?;
        Ok(trajectory.chunks(6).map(|r| self.pose(r)).collect())
    }

    /// Rows `x, y, z, qw, qx, qy, qz` from a 6-D trajectory (row-major `T x 6`).
    pub fn pose_rows(&self, trajectory: &[f64]) -> Result<Vec<[f64; 7]>> {
        Ok(self.poses(trajectory)?.iter().map(Pose::to_row).collect())
    }
}

fn check_pose_demo(d: &Demo, i: usize) -> Result<()> {
    if d.dofs != 7 {
        return Err(Error::invalid(
            format!("demo {i}"),
            format!(
                "a pose demonstration has 7 values per sample (x, y, z, qw, qx, qy, qz), got {}",
                d.dofs
            ),
        ));
    }
    if d.is_empty() {
        return Err(Error::invalid(format!("demo {i}"), "has no samples"));
    }
    Ok(())
}

fn sample_err(e: Error, demo: usize, sample: usize) -> Error {
    match e {
        Error::Invalid { field, message } => {
            Error::invalid(format!("demo {demo}: sample {sample}: {field}"), message)
        }
        other => other,
    }
}

/// Convert 7-value pose demonstrations (`x, y, z, qw, qx, qy, qz` per sample)
/// into 6-DoF ones, with the mean start orientation as the reference. The
/// entry point for the 7-value demonstration file readers.
pub fn pose_demos(demos: &[Demo]) -> Result<(PoseFrame, Vec<Demo>)> {
    let frame = PoseFrame::from_pose_demos(demos)?;
    let out = frame.demos_to_6d(demos)?;
    Ok((frame, out))
}

/// Fit a 6-D pose ProMP (DoFs [`POSE_DOF_NAMES`]) to 7-value pose
/// demonstrations: [`pose_demos`] then [`ProMp::fit`] (docs/math.md).
pub fn fit_pose_promp(demos: &[Demo], config: &FitConfig) -> Result<(PoseFrame, ProMp)> {
    let (frame, d6) = pose_demos(demos)?;
    let names = POSE_DOF_NAMES.iter().map(|s| s.to_string()).collect();
    let p = ProMp::fit(&d6, Some(names), config)?;
    Ok((frame, p))
}
