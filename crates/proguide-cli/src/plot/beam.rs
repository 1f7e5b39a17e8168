//! The beam through a window (like the paper's Fig. 6) and the assisted
//! teleoperation study.
//!
//! The plotting layer is 2-D, so the 3-D scene is drawn in orthographic
//! projections ([`View`]): an oblique view, a top view and a view along the wall's normal. In the oblique
//! view everything beyond the wall's mid-plane is drawn before the wall
//! and everything in front of it after (a painter's order), so the beam
//! passing through the window looks right.

use super::{Band, BarGroup, Bars, LegendPos, Marker, Panel, Rect, Rgb, Series, Style};
use anyhow::Result;
use nalgebra::Vector3;
use proguide::geometry::OrientedBox;
use proguide::pose::{Pose, PoseFrame};
use proguide::tasks::beam::{interpolate, BeamTask, WallWithWindow};
use proguide::teleop::Trial;
use proguide::ProMp;
use proguide_paper::beam::BeamOutput;
use std::path::Path;

/// Sampled trajectories of the optimized ProMP drawn in the figures.
pub const PLOT_SAMPLES: usize = 20;

/// Beam poses drawn along the optimized mean.
const BEAM_POSES: usize = 9;

/// An orthographic projection: screen axes `right` and `up`, viewing
/// direction `dir` (from the eye into the scene).
#[derive(Debug, Clone, Copy)]
pub struct View {
    right: Vector3<f64>,
    up: Vector3<f64>,
    dir: Vector3<f64>,
}

impl View {
    /// Looking along `dir` with the world's `z` up on the screen.
    pub fn along(dir: Vector3<f64>) -> View {
        let dir = dir.normalize();
        let right = dir.cross(&Vector3::z()).normalize();
        let up = right.cross(&dir);
        View { right, up, dir }
    }

    /// An oblique view from the side of the start, in front of the wall
    /// and above: the motion runs across the picture and the window is
    /// seen at an angle.
    pub fn oblique() -> View {
        View::along(Vector3::new(0.45, 1.0, -0.55))
    }

    /// From above: `x` to the right, `y` up.
    pub fn top() -> View {
        View {
            right: Vector3::x(),
            up: Vector3::y(),
            dir: -Vector3::z(),
        }
    }

    /// Along the wall's normal from the end side: `y` to the right, `z` up.
    pub fn from_end() -> View {
        View {
            right: Vector3::y(),
            up: Vector3::z(),
            dir: -Vector3::x(),
        }
    }

    /// Screen coordinates of a point.
    pub fn project(&self, p: &Vector3<f64>) -> (f64, f64) {
        (p.dot(&self.right), p.dot(&self.up))
    }

    /// Screen coordinates of many points.
    fn curve(&self, ps: &[Vector3<f64>]) -> (Vec<f64>, Vec<f64>) {
        ps.iter().map(|p| self.project(p)).unzip()
    }
}

/// The faces of a box turned towards the viewer, as screen polygons.
fn visible_faces(b: &OrientedBox, view: &View) -> Vec<(Vec<f64>, Vec<f64>)> {
    let c = b.corners(); // corner i: bit 0 -> +x, bit 1 -> +y, bit 2 -> +z (local)
                         // (axis, sign, corner indices in cyclic order)
    let faces: [(usize, f64, [usize; 4]); 6] = [
        (0, -1.0, [0, 2, 6, 4]),
        (0, 1.0, [1, 3, 7, 5]),
        (1, -1.0, [0, 1, 5, 4]),
        (1, 1.0, [2, 3, 7, 6]),
        (2, -1.0, [0, 1, 3, 2]),
        (2, 1.0, [4, 5, 7, 6]),
    ];
    faces
        .iter()
        .filter(|(axis, sign, _)| {
            let n = b.rotation.column(*axis) * *sign;
            n.dot(&view.dir) < -1e-9
        })
        .map(|(_, _, idx)| idx.iter().map(|&i| view.project(&c[i])).unzip())
        .collect()
}

/// A box's visible faces as filled polygons and their outlines (`alpha`:
/// opacity of the faces; the outlines get twice that, at most 1).
fn box_into(p: &mut Panel, b: &OrientedBox, view: &View, fill: Rgb, alpha: f64, edge: Rgb) {
    let mut outline: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for (xs, ys) in visible_faces(b, view) {
        let mut band = Band::polygon("", &xs, &ys, fill);
        band.alpha = alpha;
        p.bands.push(band);
        let mut cx = xs.clone();
        let mut cy = ys.clone();
        cx.push(xs[0]);
        cy.push(ys[0]);
        outline.push((cx, cy));
    }
    p.series.push(
        Series::many("", &outline, edge, Style::Line { width: 1 })
            .with_alpha((2.0 * alpha).min(1.0)),
    );
}

/// The wall cut to the part around the scene (the full wall is 2 m x 1 m).
fn display_wall(task: &BeamTask) -> Vec<OrientedBox> {
    let w = &task.wall;
    WallWithWindow {
        width_extent: (w.width_extent.0.max(-0.45), w.width_extent.1.min(0.45)),
        height_extent: (w.height_extent.0.max(-0.3), w.height_extent.1.min(0.35)),
        ..w.clone()
    }
    .boxes()
}

fn positions(poses: &[Pose]) -> Vec<Vector3<f64>> {
    poses.iter().map(|p| p.position).collect()
}

/// A 3-D polyline.
type Polyline = Vec<Vector3<f64>>;

/// Split a path into the part in front of the wall's mid-plane (as seen by
/// `view`) and the part beyond it, each as polylines (a segment crossing
/// the plane is cut at it).
fn split_at_wall(
    ps: &[Vector3<f64>],
    task: &BeamTask,
    view: &View,
) -> (Vec<Polyline>, Vec<Polyline>) {
    let n = task.wall.normal();
    let c = task.wall.center;
    // Positive side = beyond the wall when the view looks along +n.
    let s = if n.dot(&view.dir) >= 0.0 { 1.0 } else { -1.0 };
    let side = |p: &Vector3<f64>| s * (p - c).dot(&n) > 0.0;
    let (mut near, mut far) = (Vec::new(), Vec::new());
    let mut cur: Vec<Vector3<f64>> = Vec::new();
    let mut cur_far = ps.first().map(side).unwrap_or(false);
    for w in ps
        .windows(2)
        .map(|w| (w[0], w[1]))
        .collect::<Vec<_>>()
        .iter()
    {
        let (a, b) = *w;
        if cur.is_empty() {
            cur.push(a);
        }
        if side(&b) == cur_far {
            cur.push(b);
        } else {
            let da = (a - c).dot(&n);
            let db = (b - c).dot(&n);
            let t = da / (da - db);
            let m = a + (b - a) * t;
            cur.push(m);
            let done = std::mem::replace(&mut cur, vec![m, b]);
            if cur_far {
                far.push(done);
            } else {
                near.push(done);
            }
            cur_far = !cur_far;
        }
    }
    if cur.len() >= 2 {
        if cur_far {
            far.push(cur);
        } else {
            near.push(cur);
        }
    }
    (near, far)
}

/// Where a pose path first crosses the wall's mid-plane (interpolated).
pub fn wall_crossing(poses: &[Pose], task: &BeamTask) -> Option<Pose> {
    let n = task.wall.normal();
    let c = task.wall.center;
    poses.windows(2).find_map(|w| {
        let da = (w[0].position - c).dot(&n);
        let db = (w[1].position - c).dot(&n);
        (da < 0.0 && db >= 0.0).then(|| interpolate(&w[0], &w[1], da / (da - db)))
    })
}

/// Tilt of the beam's long axis from the window's height axis, in the
/// wall's plane (radians; 0 = upright).
pub fn tilt_in_wall(p: &Pose, task: &BeamTask) -> f64 {
    let long = p.orientation * Vector3::y();
    let u = long.dot(&task.wall.width_axis());
    let v = long.dot(&task.wall.height_axis());
    // The beam is symmetric: an axis pointing down is upright too.
    let (u, v) = if v < 0.0 { (-u, -v) } else { (u, v) };
    u.atan2(v)
}

/// Layers of an oblique scene: drawn far, wall, near.
struct Scene3<'a> {
    task: &'a BeamTask,
    view: View,
    far: Panel,
    near: Panel,
}

impl<'a> Scene3<'a> {
    fn new(task: &'a BeamTask, view: View) -> Scene3<'a> {
        Scene3 {
            task,
            view,
            far: Panel::default(),
            near: Panel::default(),
        }
    }

    fn path(&mut self, ps: &[Vector3<f64>], label: &str, color: Rgb, width: u32, alpha: f64) {
        let view = self.view;
        let (near, far) = split_at_wall(ps, self.task, &view);
        let conv = |parts: Vec<Vec<Vector3<f64>>>| -> Vec<(Vec<f64>, Vec<f64>)> {
            parts.iter().map(|q| view.curve(q)).collect()
        };
        let style = Style::Line { width };
        self.far
            .series
            .push(Series::many("", &conv(far), color, style).with_alpha(alpha));
        self.near
            .series
            .push(Series::many(label, &conv(near), color, style).with_alpha(alpha));
    }

    fn beam(&mut self, pose: &Pose, fill: Rgb) {
        let (task, view) = (self.task, &self.view);
        let b = task.beam_box(pose);
        let beyond = (pose.position - task.wall.center).dot(&task.wall.normal())
            * task.wall.normal().dot(&view.dir)
            > 0.0;
        let layer = if beyond {
            &mut self.far
        } else {
            &mut self.near
        };
        box_into(layer, &b, view, fill, 0.55, Rgb::BLACK);
    }

    /// The finished panel. The plotting layer draws every filled region
    /// before every line, so only the filled regions keep the painter's
    /// order (far beams, the wall's faces, near beams); lines beyond the
    /// wall are drawn faded instead of hidden.
    fn finish(self, title: &str) -> Panel {
        let (task, view) = (self.task, &self.view);
        let mut p = Panel {
            title: title.into(),
            x_label: "screen x (m)".into(),
            y_label: "screen y (m)".into(),
            equal_aspect: true,
            legend: Some(LegendPos::LowerRight),
            ..Panel::default()
        };
        let Scene3 { far, near, .. } = self;
        p.bands.extend(far.bands);
        p.series.extend(far.series.into_iter().map(|s| {
            let a = s.alpha * 0.35;
            s.with_alpha(a)
        }));
        let mut wall = Panel::default();
        for b in display_wall(task) {
            box_into(
                &mut wall,
                &b,
                view,
                Rgb(150, 150, 150),
                0.45,
                Rgb::DARK_GRAY,
            );
        }
        p.bands.extend(wall.bands);
        p.series.extend(wall.series);
        p.bands.extend(near.bands);
        p.series.extend(near.series);
        for (pose, label, color) in [
            (&task.start, "start", Rgb::GREEN),
            (&task.end, "end", Rgb::RED),
        ] {
            let (x, y) = view.project(&pose.position);
            p.markers.push(Marker::cross(x, y, label, color));
        }
        p
    }
}

/// The wall cut at the window's height, seen from above: the boxes beside
/// the window (those above and below it do not reach that height).
fn top_walls(p: &mut Panel, task: &BeamTask) {
    let h = task.wall.height_axis();
    for b in display_wall(task) {
        if ((b.center - task.wall.center).dot(&h)).abs() >= b.half_extents.z {
            continue;
        }
        let c = b.corners();
        let fold = |f: fn(&Vector3<f64>) -> f64, init: f64, m: fn(f64, f64) -> f64| {
            c.iter().map(f).fold(init, m)
        };
        let (x0, x1) = (
            fold(|v| v.x, f64::INFINITY, f64::min),
            fold(|v| v.x, f64::NEG_INFINITY, f64::max),
        );
        let (y0, y1) = (
            fold(|v| v.y, f64::INFINITY, f64::min),
            fold(|v| v.y, f64::NEG_INFINITY, f64::max),
        );
        p.rects.push(Rect::new(x0, y0, x1, y1, Rgb::DARK_GRAY));
    }
}

fn top_panel(title: &str, task: &BeamTask) -> Panel {
    let mut p = Panel {
        title: title.into(),
        x_label: "x (m)".into(),
        y_label: "y (m)".into(),
        x_range: Some((0.0, 1.0)),
        y_range: Some((-0.4, 0.4)),
        equal_aspect: true,
        legend: Some(LegendPos::LowerRight),
        ..Panel::default()
    };
    top_walls(&mut p, task);
    p.markers.push(Marker::cross(
        task.start.position.x,
        task.start.position.y,
        "start",
        Rgb::GREEN,
    ));
    p.markers.push(Marker::cross(
        task.end.position.x,
        task.end.position.y,
        "end",
        Rgb::RED,
    ));
    p
}

/// Trials as top-view paths, collided ones in red.
fn trials_top(p: &mut Panel, trials: &[Trial], alpha: f64) {
    let view = View::top();
    for (hit, color, name) in [(false, Rgb::BLUE, "free"), (true, Rgb::RED, "collided")] {
        let curves: Vec<(Vec<f64>, Vec<f64>)> = trials
            .iter()
            .filter(|t| t.collided == hit)
            .map(|t| view.curve(&positions(&t.poses)))
            .collect();
        let label = format!("{name} ({})", curves.len());
        p.series
            .push(Series::many(&label, &curves, color, Style::Line { width: 1 }).with_alpha(alpha));
    }
}

/// `k` poses evenly spaced along a pose trajectory by its motion (path
/// length plus the beam's half length times the turned angle), so that
/// dwelling at the start or end does not stack poses there.
fn poses_along(poses: &[Pose], k: usize, half_length: f64) -> Vec<Pose> {
    let mut cum = vec![0.0];
    for w in poses.windows(2) {
        let d = (w[1].position - w[0].position).norm()
            + half_length * proguide::pose::angle_between(&w[0].orientation, &w[1].orientation);
        cum.push(cum.last().copied().unwrap_or(0.0) + d);
    }
    let total = cum.last().copied().unwrap_or(0.0);
    (0..k)
        .map(|i| {
            let target = total * i as f64 / (k - 1).max(1) as f64;
            let j = cum.partition_point(|&c| c < target).min(poses.len() - 1);
            poses[j]
        })
        .collect()
}

/// The window and the wall around it, seen along the normal.
fn window_panel(title: &str, task: &BeamTask) -> Panel {
    let w = &task.wall;
    let (hw, hh) = (0.5 * w.width, 0.5 * w.height);
    let (cy, cz) = (w.center.y, w.center.z);
    let mut p = Panel {
        title: title.into(),
        x_label: "y (m)".into(),
        y_label: "z (m)".into(),
        x_range: Some((cy - 0.3, cy + 0.3)),
        y_range: Some((cz - 0.35, cz + 0.35)),
        equal_aspect: true,
        legend: Some(LegendPos::LowerRight),
        ..Panel::default()
    };
    let gray = Rgb(190, 190, 190);
    p.rects
        .push(Rect::new(cy - 0.5, cz - 0.6, cy - hw, cz + 0.6, gray));
    p.rects
        .push(Rect::new(cy + hw, cz - 0.6, cy + 0.5, cz + 0.6, gray));
    p.rects
        .push(Rect::new(cy - hw, cz - 0.6, cy + hw, cz - hh, gray));
    p.rects
        .push(Rect::new(cy - hw, cz + hh, cy + hw, cz + 0.6, gray));
    p
}

/// Convex hull of points (Andrew's monotone chain), closed.
fn hull(mut pts: Vec<(f64, f64)>) -> (Vec<f64>, Vec<f64>) {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &q in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    if let Some(&f) = h.first() {
        h.push(f);
    }
    h.into_iter().unzip()
}

/// The outline of a beam seen along the wall's normal.
fn beam_outline(task: &BeamTask, pose: &Pose) -> (Vec<f64>, Vec<f64>) {
    let view = View::from_end();
    hull(
        task.beam_box(pose)
            .corners()
            .iter()
            .map(|c| view.project(c))
            .collect(),
    )
}

/// Fig. 6-like figure, per-DoF distributions, study and convergence plots.
pub fn beam_plots(dir: &Path, out: &BeamOutput) -> Result<()> {
    let task = &out.task;
    let frame = &out.frame;
    let view = View::oblique();
    let opt_poses = frame.poses(&out.optimization.promp.mean_trajectory())?;
    let trials_mean = frame.poses(&out.trials_promp.mean_trajectory())?;

    // A: the trials, oblique.
    let mut a = Scene3::new(task, view);
    for (hit, color, name) in [(false, Rgb::BLUE, "free"), (true, Rgb::RED, "collided")] {
        let sel: Vec<&Trial> = out
            .fit_trials
            .iter()
            .filter(|t| t.collided == hit)
            .collect();
        for (i, t) in sel.iter().enumerate() {
            let label = if i == 0 {
                format!("{name} ({})", sel.len())
            } else {
                String::new()
            };
            a.path(&positions(&t.poses), &label, color, 2, 0.8);
        }
    }
    let pa = a.finish("A: 10 unguided trials (oblique view)");

    // B: the optimized mean with the beam along it, and samples.
    let mut b = Scene3::new(task, view);
    for (i, s) in out.optimized_samples.iter().take(PLOT_SAMPLES).enumerate() {
        let ps = frame.poses(s)?;
        let label = if i == 0 { "samples" } else { "" };
        b.path(&positions(&ps), label, Rgb::ORANGE, 1, 0.5);
    }
    b.path(&positions(&opt_poses), "optimized mean", Rgb::BLACK, 2, 1.0);
    for pose in poses_along(&opt_poses, BEAM_POSES, task.beam_half_extents.y) {
        b.beam(&pose, Rgb::ORANGE);
    }
    let pb = b.finish("B: optimized ProMP, the beam along its mean");

    // C: top view.
    let mut pc = top_panel("C: top view (wall cut at the window's height)", task);
    trials_top(&mut pc, &out.fit_trials, 0.6);
    let (tx, ty) = View::top().curve(&positions(&trials_mean));
    pc.series.push(Series::dashed(
        "trials' ProMP mean",
        &tx,
        &ty,
        Rgb::PURPLE,
        2,
    ));
    let (ox, oy) = View::top().curve(&positions(&opt_poses));
    pc.series
        .push(Series::line("optimized mean", &ox, &oy, Rgb::BLACK, 2));
    for pose in poses_along(&opt_poses, BEAM_POSES, task.beam_half_extents.y) {
        box_into(
            &mut pc,
            &task.beam_box(&pose),
            &View::top(),
            Rgb::ORANGE,
            0.5,
            Rgb::BLACK,
        );
    }

    // D: the beam where it crosses the wall's mid-plane.
    let mut pd = window_panel(
        "D: the beam as it crosses the wall (seen from the end)",
        task,
    );
    for (hit, color, name) in [
        (false, Rgb::BLUE, "free trial"),
        (true, Rgb::RED, "collided trial"),
    ] {
        let curves: Vec<(Vec<f64>, Vec<f64>)> = out
            .fit_trials
            .iter()
            .filter(|t| t.collided == hit)
            .filter_map(|t| wall_crossing(&t.poses, task))
            .map(|p| beam_outline(task, &p))
            .collect();
        pd.series
            .push(Series::many(name, &curves, color, Style::Line { width: 2 }));
    }
    if let Some(p) = wall_crossing(&opt_poses, task) {
        let (xs, ys) = beam_outline(task, &p);
        pd.series
            .push(Series::line("optimized mean", &xs, &ys, Rgb::BLACK, 3));
    }
    super::render_png(
        &dir.join("beam_fig6.png"),
        "The beam through the window (cf. paper Fig. 6)",
        &[pa, pb, pc, pd],
        2,
        (620, 520),
    )?;

    dof_plots(dir, out, frame)?;
    study_plots(dir, out)?;
    convergence_plot(dir, out)
}

fn dof_plots(dir: &Path, out: &BeamOutput, frame: &PoseFrame) -> Result<()> {
    let names = [
        "x (m)", "y (m)", "z (m)", "rx (rad)", "ry (rad)", "rz (rad)",
    ];
    // The trials as 6-D rows over their own phase.
    let trials6: Vec<Vec<f64>> = out
        .fit_trials
        .iter()
        .map(|t| {
            let d = proguide::Demo::from_rows(&t.pose_rows())?;
            Ok(frame.demo_to_6d(&d)?.points)
        })
        .collect::<Result<Vec<_>>>()?;
    let mut panels = Vec::new();
    let stats = |p: &ProMp| (p.mean_trajectory(), p.std_trajectory());
    let (m0, s0) = stats(&out.trials_promp);
    let (m1, s1) = stats(&out.optimization.promp);
    let steps = out.optimization.promp.steps();
    let phases: Vec<f64> = (0..steps).map(|t| t as f64 / (steps - 1) as f64).collect();
    let vias = out.task.via_poses();
    for (d, name) in names.iter().enumerate() {
        let mut p = Panel {
            title: name.split(' ').next().unwrap_or(name).to_string(),
            x_label: "phase".into(),
            y_label: name.to_string(),
            x_range: Some((0.0, 1.0)),
            legend: (d == 0).then_some(LegendPos::UpperLeft),
            ..Panel::default()
        };
        let curves: Vec<(Vec<f64>, Vec<f64>)> = trials6
            .iter()
            .map(|pts| {
                let n = pts.len() / 6;
                (
                    (0..n).map(|i| i as f64 / (n - 1) as f64).collect(),
                    (0..n).map(|i| pts[i * 6 + d]).collect(),
                )
            })
            .collect();
        p.series.push(
            Series::many("trials", &curves, Rgb::GRAY, Style::Line { width: 1 }).with_alpha(0.6),
        );
        for (m, s, color, label) in [
            (&m0, &s0, Rgb::BLUE, "trials' ProMP"),
            (&m1, &s1, Rgb::ORANGE, "after PRO"),
        ] {
            let mean: Vec<f64> = (0..steps).map(|t| m[t * 6 + d]).collect();
            let lo: Vec<f64> = (0..steps)
                .map(|t| m[t * 6 + d] - 2.0 * s[t * 6 + d])
                .collect();
            let hi: Vec<f64> = (0..steps)
                .map(|t| m[t * 6 + d] + 2.0 * s[t * 6 + d])
                .collect();
            p.bands.push(Band::curve(
                &format!("{label} ±2σ"),
                &phases,
                &lo,
                &hi,
                color,
            ));
            p.series.push(Series::line(
                &format!("{label} mean"),
                &phases,
                &mean,
                color,
                2,
            ));
        }
        for (k, via) in vias.iter().enumerate() {
            let z = out.optimization.phases[k];
            let v = if d < 3 {
                via.position[d]
            } else {
                out.optimization.orientation_targets[k][d - 3]
            };
            p.markers.push(Marker::circle(z, v, "", Rgb::BLACK));
        }
        panels.push(p);
    }
    super::render_png(
        &dir.join("beam_dofs.png"),
        "Per-DoF distributions before and after PRO (±2σ; dots: via points and orientation targets)",
        &panels,
        3,
        (480, 360),
    )
}

fn study_plots(dir: &Path, out: &BeamOutput) -> Result<()> {
    let s = &out.summary;
    let task = &out.task;
    let mut conds = vec![
        ("unguided", &s.unguided, Rgb::GRAY),
        ("guided", &s.guided, Rgb::ORANGE),
    ];
    if let Some(ny) = &s.guided_no_yield {
        conds.push(("guided, never yields", ny, Rgb::PURPLE));
    }
    if let Some(sr) = &s.guided_strong_rotation {
        conds.push(("guided, stronger rotation", sr, Rgb::GREEN));
    }
    let bars = Panel {
        title: format!("A: {} trials per condition", s.trials),
        x_label: "".into(),
        y_label: "fraction of trials".into(),
        y_range: Some((0.0, 1.3)),
        bars: Some(Bars {
            categories: vec!["collision".into(), "completion".into(), "success".into()],
            groups: conds
                .iter()
                .map(|(name, c, color)| BarGroup {
                    label: name.to_string(),
                    values: vec![c.collision_rate, c.completion_rate, c.success_rate],
                    color: *color,
                })
                .collect(),
        }),
        legend: Some(LegendPos::UpperRight),
        ..Panel::default()
    };
    // B: where the trials cross the wall: lateral offset and tilt.
    let mut sc = Panel {
        title: "B: the beam at the wall (free inside the outline)".into(),
        x_label: "tilt in the wall plane (deg)".into(),
        y_label: "lateral offset in the window (m)".into(),
        x_range: Some((-30.0, 30.0)),
        y_range: Some((-0.1, 0.1)),
        legend: Some(LegendPos::UpperRight),
        ..Panel::default()
    };
    // Free region of a beam centred at the wall with tilt th and offset y:
    // |y| + h_long sin|th| + h_thin cos th <= width / 2.
    let (hw, hl, ht) = (
        0.5 * task.wall.width,
        task.beam_half_extents.y,
        task.beam_half_extents.x,
    );
    let mut fx = Vec::new();
    let mut fy = Vec::new();
    for i in 0..=60 {
        let th = (-30.0 + i as f64) * std::f64::consts::PI / 180.0;
        let m = hw - hl * th.abs().sin() - ht * th.cos();
        if m >= 0.0 {
            fx.push(th.to_degrees());
            fy.push(m);
        }
    }
    let mut ox = fx.clone();
    let mut oy = fy.clone();
    for i in (0..fx.len()).rev() {
        ox.push(fx[i]);
        oy.push(-fy[i]);
    }
    if let (Some(&x0), Some(&y0)) = (ox.first(), oy.first()) {
        ox.push(x0);
        oy.push(y0);
    }
    sc.series.push(Series::line("", &ox, &oy, Rgb::BLACK, 1));
    for (name, trials, color) in [
        ("unguided", &out.unguided, Rgb::GRAY),
        ("guided", &out.guided, Rgb::ORANGE),
    ] {
        let (xs, ys): (Vec<f64>, Vec<f64>) = trials
            .iter()
            .filter_map(|t| wall_crossing(&t.poses, task))
            .map(|p| {
                let off = (p.position - task.wall.center).dot(&task.wall.width_axis());
                (tilt_in_wall(&p, task).to_degrees(), off)
            })
            .unzip();
        sc.series.push(Series::points(name, &xs, &ys, color, 3));
    }
    let mut pu = top_panel("C: unguided trials (top view)", task);
    trials_top(&mut pu, &out.unguided, 0.35);
    let mut pg = top_panel("D: guided trials (top view)", task);
    trials_top(&mut pg, &out.guided, 0.35);
    let mean = out.frame.poses(&out.optimization.promp.mean_trajectory())?;
    let (mx, my) = View::top().curve(&positions(&mean));
    for p in [&mut pu, &mut pg] {
        p.series
            .push(Series::line("optimized mean", &mx, &my, Rgb::BLACK, 2));
    }
    super::render_png(
        &dir.join("beam_study.png"),
        "Assisted teleoperation study: the simulated operator without and with the guide",
        &[bars, sc, pu, pg],
        2,
        (620, 480),
    )
}

fn convergence_plot(dir: &Path, out: &BeamOutput) -> Result<()> {
    let mut panels = Vec::new();
    let names = ["start", "before the window", "after the window", "end"];
    for (title, unit, tr) in [
        (
            "positions: distance of the mean to each via point",
            "log10 distance (m)",
            &out.optimization.position_trace,
        ),
        (
            "orientations: error of the mean at each via-point phase",
            "log10 error (rad)",
            &out.optimization.orientation_trace,
        ),
    ] {
        let mut p = Panel {
            title: title.into(),
            x_label: "iteration".into(),
            y_label: unit.into(),
            legend: Some(LegendPos::UpperRight),
            ..Panel::default()
        };
        let xs: Vec<f64> = (1..=tr.len()).map(|i| i as f64).collect();
        for (k, name) in names.iter().enumerate() {
            let ys: Vec<f64> = tr.iter().map(|v| v[k].max(1e-12).log10()).collect();
            p.series
                .push(Series::line(name, &xs, &ys, Rgb::palette(k), 2));
        }
        panels.push(p);
    }
    super::render_png(
        &dir.join("beam_convergence.png"),
        "PRO on the beam ProMP (positions first, then orientations)",
        &panels,
        2,
        (560, 400),
    )
}
