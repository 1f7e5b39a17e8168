//! The `beam` task (paper §5.1, Fig. 6): move a beam from a start pose to an
//! end pose through a window in a wall.
//!
//! # Geometry (metres, radians; world frame `x, y, z`, `z` up)
//! * **Wall** ([`WallWithWindow::paper`]): the plane `x = 0.5`, 0.05 m thick
//!   (`x in [0.475, 0.525]`), spanning `y in [-1, 1]` and `z in [0, 1]`, with
//!   a **window** 0.12 m wide (along `y`) and 0.50 m tall (along `z`) centred
//!   at `(0.5, 0, 0.4)`. The wall is the four boxes around the window (left,
//!   right, below, above). A wall is described by the window's pose (centre
//!   and a rotation whose columns are the wall's normal, the window's width
//!   axis and its height axis), so the via points of the optimization are
//!   computed from that pose ([`WallWithWindow::via_points`]).
//! * **Beam**: a box 0.04 x 0.40 x 0.04 m whose long axis is its local `y`
//!   ([`BEAM_HALF_EXTENTS`]). A pose's position is the beam's centre, its
//!   orientation maps the beam's local axes to the world.
//! * **Start** `(0.2, -0.15, 0.4)` and **end** `(0.8, 0.15, 0.4)`, both lying
//!   along `y` (the identity orientation). Lying flat the beam is 0.40 m long
//!   across a window 0.12 m wide: it must turn **upright** (long axis along
//!   the window's height; [`BeamTask::upright`], a quarter turn about the
//!   wall's normal) to pass, and turn back.
//!
//! # Collision
//! [`BeamTask::collides`] tests the beam's oriented box against each wall box
//! with the separating-axis test ([`OrientedBox::intersects`]; touching
//! counts as a collision). Between two poses the beam is taken to move along
//! the straight line between the positions while its orientation turns at a
//! constant rate about one axis (linear interpolation and slerp; the same
//! rule for a recorded trajectory, a ProMP's steps and a simulation step).
//! [`BeamTask::collides_between`] checks that whole motion, not only its
//! ends, with a conservative swept bound (see its docs), so a fast pass
//! through the wall between two steps is caught.

use crate::geometry::OrientedBox;
use crate::pose::{self, angle_between, Pose, Quat};
use crate::teleop::{Goal, Plan, Scene, Waypoint};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

/// Half extents of the beam along its local `x, y, z` (`y` is the long axis):
/// the beam is 0.04 x 0.40 x 0.04 m.
pub const BEAM_HALF_EXTENTS: [f64; 3] = [0.02, 0.20, 0.02];

/// Start position of the beam's centre.
pub const BEAM_START: [f64; 3] = [0.2, -0.15, 0.4];

/// End position of the beam's centre.
pub const BEAM_END: [f64; 3] = [0.8, 0.15, 0.4];

/// Distance of the two window via points from the window's centre, along
/// the wall's normal (before and after the wall). An upright beam centred
/// there clears the wall's faces by 0.015 m.
pub const WINDOW_VIA_OFFSET: f64 = 0.06;

/// Motions shorter than this (the largest displacement of any point of the
/// beam, metres) are not subdivided further by [`BeamTask::collides_between`]:
/// a penetration shallower than this between two checked poses can be missed.
pub const SWEEP_RESOLUTION: f64 = 1e-5;

/// Distance of the simulated operator's key poses from the window's centre
/// along the wall's normal: it means to turn upright 0.10 m before the wall's
/// mid-plane and to turn back 0.10 m after it (0.055 m of clearance for an
/// upright beam).
pub const PLAN_CLEARANCE: f64 = 0.10;

/// Perception-error scale of the end pose for the simulated operator,
/// relative to the window's (the end is shown as a ghost beam the operator
/// aligns with, an easier judgement than threading a window at a distance).
pub const END_PERCEPTION_SCALE: f64 = 0.25;

/// Where the simulated operator looks from (its line of sight runs from
/// here to the window's centre): in front of the wall, to the left of the
/// start and above it, as a user looking at a monitor showing the scene from
/// an oblique camera. The line of sight `(0.9, 1.0, -0.5) / 1.44` has a large
/// component along the window's narrow width, so misjudged depth moves the
/// beam sideways in the window.
pub const OPERATOR_VIEWPOINT: [f64; 3] = [-0.4, -1.0, 0.9];

/// Position tolerance of the end pose for a completed trial, m.
pub const GOAL_POSITION_TOL: f64 = 0.025;

/// Angle tolerance of the end pose for a completed trial, rad (about 8.6
/// degrees).
pub const GOAL_ANGLE_TOL: f64 = 0.15;

/// Speed below which the beam counts as at rest at the end pose, m/s.
pub const GOAL_MAX_SPEED: f64 = 0.05;

/// A wall with a rectangular window, as boxes around the window.
#[derive(Debug, Clone, PartialEq)]
pub struct WallWithWindow {
    /// Centre of the window (in the wall's mid-plane).
    pub center: Vector3<f64>,
    /// Columns: the wall's normal, the window's width axis, its height axis.
    pub rotation: Matrix3<f64>,
    /// Thickness of the wall along its normal.
    pub thickness: f64,
    /// Width of the window (along the second column of `rotation`).
    pub width: f64,
    /// Height of the window (along the third column).
    pub height: f64,
    /// Extent of the wall along the width axis, relative to the window's
    /// centre: `(min, max)`.
    pub width_extent: (f64, f64),
    /// Extent of the wall along the height axis, relative to the window's
    /// centre: `(min, max)`.
    pub height_extent: (f64, f64),
}

impl WallWithWindow {
    /// The paper's §5.1 layout (module docs): the wall `x = 0.5`, 0.05 m
    /// thick, `y in [-1, 1]`, `z in [0, 1]`, the window 0.12 m wide and 0.50
    /// m tall centred at `(0.5, 0, 0.4)`.
    pub fn paper() -> WallWithWindow {
        WallWithWindow {
            center: Vector3::new(0.5, 0.0, 0.4),
            rotation: Matrix3::identity(),
            thickness: 0.05,
            width: 0.12,
            height: 0.50,
            width_extent: (-1.0, 1.0),
            height_extent: (-0.4, 0.6),
        }
    }

    /// Unit normal of the wall (pointing from the start side to the end side
    /// in the paper's layout).
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation.column(0).into_owned()
    }

    /// Unit width axis of the window.
    pub fn width_axis(&self) -> Vector3<f64> {
        self.rotation.column(1).into_owned()
    }

    /// Unit height axis of the window.
    pub fn height_axis(&self) -> Vector3<f64> {
        self.rotation.column(2).into_owned()
    }

    /// The wall's boxes: left and right of the window (full height), below
    /// and above it (the window's width). Boxes of zero size (a window
    /// reaching the wall's edge) are left out.
    pub fn boxes(&self) -> Vec<OrientedBox> {
        let (w0, w1) = self.width_extent;
        let (h0, h1) = self.height_extent;
        let (hw, hh) = (0.5 * self.width, 0.5 * self.height);
        // (width range, height range) in the window frame.
        let parts = [
            ((w0, -hw), (h0, h1)),
            ((hw, w1), (h0, h1)),
            ((-hw, hw), (h0, -hh)),
            ((-hw, hw), (hh, h1)),
        ];
        parts
            .iter()
            .filter(|((a, b), (c, d))| b > a && d > c)
            .map(|&((a, b), (c, d))| {
                let local = Vector3::new(0.0, 0.5 * (a + b), 0.5 * (c + d));
                OrientedBox {
                    center: self.center + self.rotation * local,
                    rotation: self.rotation,
                    half_extents: Vector3::new(0.5 * self.thickness, 0.5 * (b - a), 0.5 * (d - c)),
                }
            })
            .collect()
    }

    /// The two via points next to the window, computed from its pose: the
    /// window's centre moved `offset` back along the normal (before the
    /// wall) and `offset` forward (after it).
    pub fn via_points(&self, offset: f64) -> [Vector3<f64>; 2] {
        let n = self.normal();
        [self.center - n * offset, self.center + n * offset]
    }
}

/// The beam task: the wall, the beam's size, its start and end poses.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamTask {
    /// The wall with its window.
    pub wall: WallWithWindow,
    /// Half extents of the beam (local `y` is the long axis).
    pub beam_half_extents: Vector3<f64>,
    /// Start pose.
    pub start: Pose,
    /// End pose.
    pub end: Pose,
    boxes: Vec<OrientedBox>,
    /// Largest distance of a point of the beam from its centre.
    radius: f64,
}

impl Default for BeamTask {
    fn default() -> Self {
        BeamTask::paper()
    }
}

impl BeamTask {
    /// The paper's §5.1 task (module docs).
    pub fn paper() -> BeamTask {
        BeamTask::new(
            WallWithWindow::paper(),
            Vector3::from(BEAM_HALF_EXTENTS),
            Pose::new(BEAM_START, UnitQuaternion::identity()),
            Pose::new(BEAM_END, UnitQuaternion::identity()),
        )
    }

    /// A task with another wall, beam or start and end.
    pub fn new(
        wall: WallWithWindow,
        beam_half_extents: Vector3<f64>,
        start: Pose,
        end: Pose,
    ) -> Self {
        let boxes = wall.boxes();
        BeamTask {
            wall,
            beam_half_extents,
            start,
            end,
            boxes,
            radius: beam_half_extents.norm(),
        }
    }

    /// The wall's boxes.
    pub fn wall_boxes(&self) -> &[OrientedBox] {
        &self.boxes
    }

    /// The beam's box at a pose.
    pub fn beam_box(&self, pose: &Pose) -> OrientedBox {
        OrientedBox {
            center: pose.position,
            rotation: pose.orientation.to_rotation_matrix().into_inner(),
            half_extents: self.beam_half_extents,
        }
    }

    /// The start orientation turned upright: a quarter turn (+90 degrees)
    /// about the wall's normal, so the beam's long axis (lying along the
    /// window's width axis at the start) points along the window's height.
    pub fn upright(&self) -> Quat {
        UnitQuaternion::from_scaled_axis(self.wall.normal() * FRAC_PI_2) * self.start.orientation
    }

    /// The four via points of the optimization (paper §5.1): near the start
    /// (the start position), just before the window, just after it (both
    /// from the window's pose, [`WINDOW_VIA_OFFSET`]), near the end (the end
    /// position); with the orientation the beam needs at each: the start's,
    /// upright, upright, the end's.
    pub fn via_poses(&self) -> [Pose; 4] {
        let [before, after] = self.wall.via_points(WINDOW_VIA_OFFSET);
        let up = self.upright();
        [
            self.start,
            Pose {
                position: before,
                orientation: up,
            },
            Pose {
                position: after,
                orientation: up,
            },
            self.end,
        ]
    }

    /// Whether the beam at `pose` overlaps the wall (separating-axis test
    /// against each wall box; touching counts).
    pub fn collides(&self, pose: &Pose) -> bool {
        let b = self.beam_box(pose);
        self.boxes.iter().any(|w| w.intersects(&b))
    }

    /// Whether the beam at `pose`, grown by `margin` along each of its local
    /// axes, overlaps the wall. The grown box contains every point within
    /// `margin` of the beam.
    fn collides_grown(&self, pose: &Pose, margin: f64) -> bool {
        let mut b = self.beam_box(pose);
        b.half_extents.add_scalar_mut(margin);
        self.boxes.iter().any(|w| w.intersects(&b))
    }

    /// Whether the beam overlaps the wall anywhere on the motion from `a` to
    /// `b` (linear interpolation of the position, slerp of the orientation),
    /// ends included.
    ///
    /// Swept bound: on a sub-interval of that motion no point of the beam
    /// moves farther from where it is at the sub-interval's middle than
    /// `s = (|dp| + r dtheta) / 2` (`dp`, `dtheta`: the sub-interval's
    /// displacement and rotation angle, `r`: the beam's half diagonal), so
    /// the beam at the middle pose grown by `s` contains the whole swept
    /// volume. If that grown box is clear of the wall, the sub-interval is
    /// free; if the beam itself overlaps at the middle, it collides;
    /// otherwise the sub-interval is halved, down to
    /// `s <` [`SWEEP_RESOLUTION`] (then free). A collision is therefore never
    /// missed unless its penetration is shallower than that resolution.
    pub fn collides_between(&self, a: &Pose, b: &Pose) -> bool {
        if self.collides(a) || self.collides(b) {
            return true;
        }
        let dp = (b.position - a.position).norm();
        let dth = angle_between(&a.orientation, &b.orientation);
        self.sweep(a, b, 0.0, 1.0, dp, dth, 0)
    }

    #[allow(clippy::too_many_arguments)]
    fn sweep(&self, a: &Pose, b: &Pose, t0: f64, t1: f64, dp: f64, dth: f64, depth: u32) -> bool {
        let tm = 0.5 * (t0 + t1);
        let mid = interpolate(a, b, tm);
        let s = 0.5 * (t1 - t0) * (dp + self.radius * dth);
        if !self.collides_grown(&mid, s) {
            return false;
        }
        if self.collides(&mid) {
            return true;
        }
        if s < SWEEP_RESOLUTION || depth > 60 {
            return false;
        }
        self.sweep(a, b, t0, tm, dp, dth, depth + 1) || self.sweep(a, b, tm, t1, dp, dth, depth + 1)
    }

    /// The index of the first step `i` of a pose sequence at which the beam
    /// touches the wall (`i = 0`: at the first pose; `i > 0`: on the motion
    /// from pose `i - 1` to pose `i`), or `None` when the whole motion is
    /// free. See [`BeamTask::collides_between`].
    pub fn first_collision(&self, poses: &[Pose]) -> Option<usize> {
        let first = poses.first()?;
        if self.collides(first) {
            return Some(0);
        }
        (1..poses.len()).find(|&i| self.collides_between(&poses[i - 1], &poses[i]))
    }

    /// Whether any step of a pose sequence (or the motion between two
    /// steps) touches the wall.
    pub fn trajectory_collides(&self, poses: &[Pose]) -> bool {
        self.first_collision(poses).is_some()
    }
}

impl BeamTask {
    /// The simulated operator's plan (paper §5.1's task as a person would
    /// do it): from the start, **approach** a point [`PLAN_CLEARANCE`] before
    /// the window (still flat), **turn upright** there, **pass** to the
    /// same distance after the window, **turn back** flat, move to the
    /// **end**. Landmarks: 0 the start (known exactly), 1 the window (the
    /// four middle key poses, full perception errors), 2 the end
    /// ([`END_PERCEPTION_SCALE`]).
    pub fn operator_plan(&self) -> Plan {
        let n = self.wall.normal();
        let before = self.wall.center - n * PLAN_CLEARANCE;
        let after = self.wall.center + n * PLAN_CLEARANCE;
        let flat = self.start.orientation;
        let up = self.upright();
        let wp = |position: Vector3<f64>, orientation: Quat, landmark: usize| Waypoint {
            pose: Pose {
                position,
                orientation,
            },
            landmark,
        };
        Plan {
            start: self.start,
            waypoints: vec![
                wp(before, flat, 1),
                wp(before, up, 1),
                wp(after, up, 1),
                wp(after, self.end.orientation, 1),
                wp(self.end.position, self.end.orientation, 2),
            ],
            landmark_scales: vec![0.0, 1.0, END_PERCEPTION_SCALE],
        }
    }

    /// The simulated operator's line of sight (from [`OPERATOR_VIEWPOINT`]
    /// to the window's centre), a unit vector.
    pub fn view_dir(&self) -> Vector3<f64> {
        (self.wall.center - Vector3::from(OPERATOR_VIEWPOINT)).normalize()
    }

    /// The end pose with the completion tolerances ([`GOAL_POSITION_TOL`],
    /// [`GOAL_ANGLE_TOL`], [`GOAL_MAX_SPEED`]).
    pub fn goal(&self) -> Goal {
        Goal {
            pose: self.end,
            position_tol: GOAL_POSITION_TOL,
            angle_tol: GOAL_ANGLE_TOL,
            max_speed: GOAL_MAX_SPEED,
        }
    }
}

impl Scene for BeamTask {
    fn collides(&self, pose: &Pose) -> bool {
        BeamTask::collides(self, pose)
    }

    fn collides_between(&self, a: &Pose, b: &Pose) -> bool {
        BeamTask::collides_between(self, a, b)
    }
}

/// The pose a fraction `t` of the way from `a` to `b`: linear interpolation
/// of the position, slerp of the orientation (shortest arc).
pub fn interpolate(a: &Pose, b: &Pose, t: f64) -> Pose {
    let position = a.position + (b.position - a.position) * t;
    let rel = pose::log(&(a.orientation.inverse() * b.orientation));
    let orientation = a.orientation * pose::exp(&(rel * t));
    Pose {
        position,
        orientation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_boxes_leave_the_window_open() {
        let w = WallWithWindow::paper();
        let b = w.boxes();
        assert_eq!(b.len(), 4);
        // Left: y in [-1, -0.06], z in [0, 1].
        assert!((b[0].center - Vector3::new(0.5, -0.53, 0.5)).norm() < 1e-12);
        assert!((b[0].half_extents - Vector3::new(0.025, 0.47, 0.5)).norm() < 1e-12);
        // Below: y in [-0.06, 0.06], z in [0, 0.15].
        assert!((b[2].center - Vector3::new(0.5, 0.0, 0.075)).norm() < 1e-12);
        assert!((b[2].half_extents - Vector3::new(0.025, 0.06, 0.075)).norm() < 1e-12);
        // Above: z in [0.65, 1].
        assert!((b[3].center - Vector3::new(0.5, 0.0, 0.825)).norm() < 1e-12);
        let [p, q] = w.via_points(WINDOW_VIA_OFFSET);
        assert!((p - Vector3::new(0.44, 0.0, 0.4)).norm() < 1e-12);
        assert!((q - Vector3::new(0.56, 0.0, 0.4)).norm() < 1e-12);
    }

    #[test]
    fn upright_points_the_long_axis_up() {
        let t = BeamTask::paper();
        let long = t.upright() * Vector3::y();
        assert!((long - Vector3::z()).norm() < 1e-12, "{long}");
        assert!(!t.collides(&t.start) && !t.collides(&t.end));
        for v in t.via_poses() {
            assert!(!t.collides(&v), "{v:?}");
        }
    }
}
