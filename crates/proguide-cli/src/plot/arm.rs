//! The arm task's figures (like the paper's Figs. 9 and 10): learning curves,
//! top views of held-out tables, an executed plan's joints and torques, arm
//! poses in 3-D, and a switching trial.

use super::trajectories::{points_xy, xy};
use super::{Band, HeldOutDraw, LegendPos, Marker, MarkerShape, Panel, Rgb, Series};
use crate::common::output::g;
use anyhow::Result;
use proguide::selfimprove::Task;
use proguide::tasks::arm::{ArmEnv, CYLINDER_HEIGHT, CYLINDER_RADIUS, START, TABLE};
use proguide::trainer::arm::{ArmOutput, SwitchTrial};
use std::path::Path;

fn circle(c: [f64; 2], r: f64) -> (Vec<f64>, Vec<f64>) {
    (0..=48)
        .map(|i| {
            let a = i as f64 / 48.0 * std::f64::consts::TAU;
            (c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .unzip()
}

/// The axis ranges of a table panel (m): the table region and a margin.
const PANEL_X: (f64, f64) = (0.30, 0.80);
const PANEL_Y: (f64, f64) = (-0.45, 0.45);

/// The corner of a table panel farthest from the start, the target and the
/// cylinder, for the legend (the paths run between them), and that distance.
fn legend_corner(env: &ArmEnv) -> (LegendPos, f64) {
    let keep = [START, env.goal, env.obstacle];
    let clear = |c: [f64; 2]| {
        keep.iter()
            .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let ((x0, x1), (y0, y1)) = (PANEL_X, PANEL_Y);
    [
        (LegendPos::UpperLeft, [x0, y1]),
        (LegendPos::UpperRight, [x1, y1]),
        (LegendPos::LowerRight, [x1, y0]),
        (LegendPos::LowerLeft, [x0, y0]),
    ]
    .into_iter()
    .map(|(pos, c)| (pos, clear(c)))
    .max_by(|a, b| a.1.total_cmp(&b.1))
    .unwrap_or((LegendPos::UpperLeft, 0.0))
}

/// A top view of the table: its region, the start, the cylinder (and a
/// dashed 0.10 m ring), the target.
pub fn table_panel(env: &ArmEnv, title: &str) -> Panel {
    let mut p = Panel {
        title: title.into(),
        x_label: "x (m)".into(),
        y_label: "y (m)".into(),
        x_range: Some(PANEL_X),
        y_range: Some(PANEL_Y),
        equal_aspect: true,
        legend: Some(legend_corner(env).0),
        ..Panel::default()
    };
    let [[x0, x1], [y0, y1]] = TABLE;
    p.series.push(Series::dashed(
        "",
        &[x0, x1, x1, x0, x0],
        &[y0, y0, y1, y1, y0],
        Rgb::GRAY,
        1,
    ));
    let (cx, cy) = circle(env.obstacle, CYLINDER_RADIUS);
    p.bands
        .push(Band::polygon("cylinder", &cx, &cy, Rgb::DARK_GRAY).with_alpha(0.8));
    let (rx, ry) = circle(env.obstacle, 0.10);
    p.series.push(Series::dashed(
        "0.10 m from the axis",
        &rx,
        &ry,
        Rgb::DARK_GRAY,
        1,
    ));
    p.markers
        .push(Marker::cross(START[0], START[1], "start", Rgb::GREEN));
    p.markers.push(Marker::circle(
        env.goal[0],
        env.goal[1],
        "target",
        Rgb::PURPLE,
    ));
    p
}

/// Fig. 10-like learning curves of both methods (pre-optimization metrics,
/// running means over 50).
pub fn learning_curves(
    path: &Path,
    data: &str,
    series: &[(&str, Vec<f64>)],
    means: &[Vec<f64>],
) -> Result<()> {
    super::particle::loop_learning_curves(
        path,
        &super::particle::CurveLabels {
            title: "GPR + PRO vs GPR based only on demonstrations, 7-DoF arm (pre-optimization metrics, like Fig. 10)",
            x_label: "inference (stored environment, seeded order)",
            panels: [
                ("start error |tau(0) - s|", "start error (m)"),
                ("end error |tau(T) - g|", "end error (m)"),
                ("tool clearance min_t |tau(t) - p| - 0.06", "clearance (m)"),
            ],
            zero_line: "tool touches the cylinder",
        },
        data,
        series,
        means,
    )
}

/// Top views of the first held-out tables with both methods' mean and ±2σ.
pub fn held_out(path: &Path, out: &ArmOutput, drawn: &[Vec<HeldOutDraw>]) -> Result<()> {
    let r = &out.result;
    let k = r.held_out_envs.len().min(8);
    let mut panels = Vec::new();
    let mut corner_clearance = Vec::new();
    for (i, e) in r.held_out_envs.iter().take(k).enumerate() {
        let env = ArmEnv::from_slice(e)?;
        corner_clearance.push(legend_corner(&env).1);
        let ok = |m| if out.task.solved(m) { "ok" } else { "fails" };
        let mut p = table_panel(
            &env,
            &format!(
                "#{}: GPR+PRO {}, GPR {}",
                i + 1,
                ok(&out.held_out_gpr_pro[i]),
                ok(&out.held_out_gpr_only[i])
            ),
        );
        for (m, (name, color)) in [("GPR + PRO", Rgb::BLUE), ("GPR only", Rgb::ORANGE)]
            .into_iter()
            .enumerate()
        {
            let promp = &drawn[m][i].promp;
            let (mx, my) = xy(&promp.mean_trajectory());
            let (sx, sy) = xy(&promp.std_trajectory());
            p.bands.push(Band::tube("", &mx, &my, &sx, &sy, 2.0, color));
            p.series.push(Series::line(name, &mx, &my, color, 2));
        }
        panels.push(p);
    }
    // One legend, in the panel with the emptiest corner (the narrow tables
    // leave no room for it next to the paths in most of them).
    let best = corner_clearance
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    for (i, p) in panels.iter_mut().enumerate() {
        if i != best {
            p.legend = None;
        }
    }
    super::render_png(
        path,
        "Held-out tables, top view: inferred mean and ±2σ of both mappings (no optimization)",
        &panels,
        4,
        (380, 560),
    )
}

/// Joint positions and commanded torques of the executed plan.
pub fn execution(path: &Path, out: &ArmOutput) -> Result<()> {
    let tr = &out.execution.trace;
    let n = tr.dof;
    let mut pos = Panel {
        title: "joint positions: measured (solid), reference (dashed)".into(),
        x_label: "t (s)".into(),
        y_label: "q (rad)".into(),
        legend: Some(LegendPos::UpperRight),
        ..Panel::default()
    };
    let mut tau = Panel {
        title: "commanded torques".into(),
        x_label: "t (s)".into(),
        y_label: "tau (N m)".into(),
        legend: Some(LegendPos::UpperRight),
        ..Panel::default()
    };
    let mut err = Panel {
        title: "tool-tip tracking error".into(),
        x_label: "t (s)".into(),
        y_label: "error (mm)".into(),
        ..Panel::default()
    };
    for j in 0..n {
        let c = Rgb::palette(j);
        let q: Vec<f64> = (0..tr.len()).map(|k| tr.q_at(k)[j]).collect();
        let qr: Vec<f64> = (0..tr.len()).map(|k| tr.q_ref_at(k)[j]).collect();
        let t: Vec<f64> = (0..tr.len()).map(|k| tr.tau_at(k)[j]).collect();
        pos.series
            .push(Series::line(&format!("q{}", j + 1), &tr.t, &q, c, 2));
        pos.series.push(Series::dashed("", &tr.t, &qr, c, 1));
        tau.series
            .push(Series::line(&format!("tau{}", j + 1), &tr.t, &t, c, 2));
    }
    let e: Vec<f64> = (0..tr.len()).map(|k| 1e3 * tr.tool_error(k)).collect();
    err.series.push(Series::line("", &tr.t, &e, Rgb::BLUE, 2));
    let env = out.execution.env;
    let tk = tr.tracking(out.task.robot.chain());
    super::render_png(
        path,
        &format!(
            "Executed plan (computed torque at 1 kHz, plant +10 % masses, 0.5 N m s/rad friction): cylinder ({}, {}), target ({}, {}); tool RMS {} mm, max {} mm",
            g(env.obstacle[0]),
            g(env.obstacle[1]),
            g(env.goal[0]),
            g(env.goal[1]),
            g(tk.rms * 1e3),
            g(tk.max * 1e3)
        ),
        &[pos, tau, err],
        3,
        (560, 420),
    )
}

/// An oblique projection of a 3-D point (x forward, y left, z up) onto the page.
fn project(p: &nalgebra::Vector3<f64>) -> (f64, f64) {
    let (az, el) = (35f64.to_radians(), 25f64.to_radians());
    // Camera looking at the origin from azimuth az (around z) and elevation el.
    let u = -p.x * az.sin() + p.y * az.cos();
    let v = -(p.x * az.cos() + p.y * az.sin()) * el.sin() + p.z * el.cos();
    (u, v)
}

/// A few arm poses along the executed plan, drawn in 3-D (oblique
/// projection), with the table region, the cylinder and the tool-tip path.
pub fn poses(path: &Path, out: &ArmOutput) -> Result<()> {
    let chain = out.task.robot.chain();
    let tool = out.task.robot.ik().tool();
    let env = out.execution.env;
    let wps = &out.execution.waypoints;
    let mut p = Panel {
        title: "poses every 20th step: joint origins and tool".into(),
        x_label: "projected (m)".into(),
        y_label: "projected (m)".into(),
        equal_aspect: true,
        legend: Some(LegendPos::UpperLeft),
        ..Panel::default()
    };
    let [[x0, x1], [y0, y1]] = TABLE;
    let table: Vec<(f64, f64)> = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]
        .iter()
        .map(|c| project(&nalgebra::Vector3::new(c[0], c[1], 0.0)))
        .collect();
    let (tx, ty): (Vec<f64>, Vec<f64>) = table.into_iter().unzip();
    p.series
        .push(Series::dashed("table region", &tx, &ty, Rgb::GRAY, 1));
    // The cylinder: bottom and top circles and two silhouette lines.
    let mut cyl = Vec::new();
    for z in [0.0, CYLINDER_HEIGHT] {
        let (cx, cy) = circle(env.obstacle, CYLINDER_RADIUS);
        let pts: (Vec<f64>, Vec<f64>) = cx
            .iter()
            .zip(&cy)
            .map(|(&x, &y)| project(&nalgebra::Vector3::new(x, y, z)))
            .unzip();
        cyl.push(pts);
    }
    let (ox, oy) = (env.obstacle[0], env.obstacle[1]);
    for a in [0.0f64, std::f64::consts::PI] {
        let s = 35f64.to_radians() + a;
        let (x, y) = (
            ox + CYLINDER_RADIUS * s.cos(),
            oy + CYLINDER_RADIUS * s.sin(),
        );
        let (a0, b0) = project(&nalgebra::Vector3::new(x, y, 0.0));
        let (a1, b1) = project(&nalgebra::Vector3::new(x, y, CYLINDER_HEIGHT));
        cyl.push((vec![a0, a1], vec![b0, b1]));
    }
    p.series.push(Series::many(
        "cylinder",
        &cyl,
        Rgb::DARK_GRAY,
        super::Style::Line { width: 2 },
    ));
    let tip: (Vec<f64>, Vec<f64>) = wps
        .iter()
        .map(|q| project(&chain.tool_pose(q, &tool).translation.vector))
        .unzip();
    p.series
        .push(Series::line("tool tip", &tip.0, &tip.1, Rgb::PURPLE, 2));
    let k = wps.len();
    let picks: Vec<usize> = (0..k).step_by(20).chain(std::iter::once(k - 1)).collect();
    for (i, &s) in picks.iter().enumerate() {
        let q = &wps[s];
        let mut pts: Vec<(f64, f64)> = chain
            .joint_origins(q)
            .as_slice()
            .iter()
            .map(project)
            .collect();
        pts.push(project(&chain.tool_pose(q, &tool).translation.vector));
        let (ax, ay): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
        let c = Rgb::palette(i);
        p.series
            .push(Series::line(&format!("step {s}"), &ax, &ay, c, 3).with_alpha(0.9));
        p.series.push(Series::points("", &ax, &ay, c, 3));
    }
    let (sx, sy) = project(&proguide::tasks::arm::tip_point(START));
    p.markers.push(Marker::cross(sx, sy, "start", Rgb::GREEN));
    let (gx, gy) = project(&proguide::tasks::arm::tip_point(env.goal));
    p.markers
        .push(Marker::circle(gx, gy, "target", Rgb::PURPLE));
    super::render_png(
        path,
        "iiwa 14 along a plan (oblique view)",
        &[p],
        1,
        (900, 700),
    )
}

fn switch_panel(s: &SwitchTrial, title: &str) -> Panel {
    let mut p = table_panel(&s.after, title);
    // A small legend (the plans only) that fits a free corner of these
    // narrow panels; the cylinders are labelled where they stand.
    for b in &mut p.bands {
        b.label.clear();
    }
    for l in &mut p.series {
        l.label.clear();
    }
    // A label just beyond the disk's upper right edge (a marker too small to see).
    let tag = |c: [f64; 2], text: &str, color: Rgb| Marker {
        size: 1,
        shape: MarkerShape::Ring,
        ..Marker::cross(c[0] + 0.03, c[1] + 0.03, text, color)
    };
    p.markers
        .push(tag(s.after.obstacle, "cylinder", Rgb::DARK_GRAY));
    if !s.target_moved {
        let o = s.before.obstacle;
        let (cx, cy) = circle(o, CYLINDER_RADIUS);
        p.bands
            .push(Band::polygon("", &cx, &cy, Rgb::GRAY).with_alpha(0.3));
        p.markers.push(tag(o, "old cylinder", Rgb::GRAY));
    } else {
        p.markers.push(Marker::cross(
            s.before.goal[0],
            s.before.goal[1],
            "old target",
            Rgb::GRAY,
        ));
    }
    let (ox, oy) = points_xy(&s.old_path);
    p.series
        .push(Series::dashed("old plan", &ox, &oy, Rgb::ORANGE, 2));
    let (nx, ny) = points_xy(&s.new_path);
    p.series
        .push(Series::dashed("new plan", &nx, &ny, Rgb::BLUE, 2));
    let (ex, ey) = points_xy(&s.executed);
    p.series
        .push(Series::line("executed", &ex, &ey, Rgb::BLACK, 2));
    p.legend = Some(p.emptiest_legend_corner(0.45, 0.22));
    p
}

/// Closest approach of a path to the cylinder's axis, m.
fn axis_approach(path: &[[f64; 2]], c: [f64; 2]) -> f64 {
    path.iter()
        .map(|q| (q[0] - c[0]).hypot(q[1] - c[1]))
        .fold(f64::INFINITY, f64::min)
}

/// Switching trials: for the target moving and for the cylinder moving, the
/// first successful trial whose new plan goes round the cylinder (within
/// 0.2 m of its axis; else the first successful one), and the first failed
/// trial, with the old plan, the new plan and the executed tool-tip path.
pub fn switching(path: &Path, out: &ArmOutput) -> Result<()> {
    let mut panels = Vec::new();
    let near = |s: &SwitchTrial| axis_approach(&s.new_path, s.after.obstacle) < 0.2;
    let mut picks: Vec<usize> = Vec::new();
    for moved_target in [true, false] {
        let ok = |s: &SwitchTrial| s.target_moved == moved_target && s.error.is_none() && s.success;
        let all = &out.switches;
        picks.extend(
            all.iter()
                .position(|s| ok(s) && near(s))
                .or_else(|| all.iter().position(ok)),
        );
    }
    picks.extend(
        out.switches
            .iter()
            .position(|s| s.error.is_none() && !s.success),
    );
    for i in picks {
        let s = &out.switches[i];
        panels.push(switch_panel(
            s,
            &format!(
                "#{i}: {} moves at {:.2}: {}",
                if s.target_moved { "target" } else { "cylinder" },
                s.phase,
                if s.success { "ok" } else { "fails" },
            ),
        ));
    }
    if panels.is_empty() {
        return Ok(());
    }
    super::render_png(
        path,
        "Online switching (best mode re-chosen from the current state, 150 ms blend)",
        &panels,
        panels.len(),
        (600, 800),
    )
}
