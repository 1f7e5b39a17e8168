//! `plan`'s CSV: joint positions, velocities and accelerations over time,
//! with the robot's position and velocity limits.

use crate::plot::{Panel, Rgb, Series};

/// A joint's (lower, upper, velocity) limits.
pub type JointLimits = (f64, f64, f64);

/// One plan file to draw.
pub struct PlanFig {
    /// The file's name (for titles).
    pub name: String,
    /// Time stamps (s).
    pub t: Vec<f64>,
    /// Per joint: positions (rad).
    pub q: Vec<Vec<f64>>,
    /// Per joint: velocities (rad/s).
    pub qd: Vec<Vec<f64>>,
    /// Per joint: accelerations (rad/s²).
    pub qdd: Vec<Vec<f64>>,
    /// The robot whose limits are drawn, with per joint (lower, upper,
    /// velocity) limits; `None`: no limits drawn.
    pub limits: Option<(String, Vec<JointLimits>)>,
}

/// The three panels of one plan.
pub fn panels(f: &PlanFig) -> Vec<Panel> {
    let (t0, t1) = (
        f.t.first().copied().unwrap_or(0.0),
        f.t.last().copied().unwrap_or(1.0),
    );
    let lim = |k: usize| f.limits.as_ref().and_then(|(_, l)| l.get(k)).copied();
    let mut out = Vec::new();
    for (which, data, unit) in [
        ("positions", &f.q, "q (rad)"),
        ("velocities", &f.qd, "qd (rad/s)"),
        ("accelerations", &f.qdd, "qdd (rad/s²)"),
    ] {
        let mut p = Panel {
            title: format!("{}: {which}", f.name),
            x_label: "t (s)".into(),
            y_label: unit.into(),
            ..Panel::default()
        };
        let robot = f.limits.as_ref().map(|(r, _)| r.as_str()).unwrap_or("");
        let bounds: Vec<Vec<f64>> = (0..data.len())
            .map(|j| match (which, lim(j)) {
                ("positions", Some((lo, hi, _))) => vec![lo, hi],
                ("velocities", Some((_, _, v))) => vec![-v, v],
                _ => Vec::new(),
            })
            .collect();
        let peak =
            data.iter().flatten().fold(
                0.0f64,
                |m, v| if v.is_finite() { m.max(v.abs()) } else { m },
            );
        let limits: Vec<f64> = bounds.iter().flatten().map(|b| b.abs()).collect();
        let (lo, hi) = limits
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
        let far = which == "velocities" && !limits.is_empty() && peak < 0.25 * lo;
        if f.limits.is_some() && which == "accelerations" {
            p.title
                .push_str(&format!(" (the {robot} URDF gives no limits)"));
        } else if far {
            let r = |v: f64| (v * 1000.0).round() / 1000.0;
            let span = if r(lo) == r(hi) {
                format!("{}", r(lo))
            } else {
                format!("{}..{}", r(lo), r(hi))
            };
            p.title
                .push_str(&format!(" (limits ±{span} rad/s, off the axis)"));
        } else if !limits.is_empty() {
            // The limits first, so that their legend entry comes first.
            let which1 = if which == "positions" {
                "position"
            } else {
                "velocity"
            };
            let mut label = format!("{robot} {which1} limits (dashed)");
            for (j, bs) in bounds.iter().enumerate() {
                for b in bs.iter().filter(|b| b.is_finite()) {
                    p.series.push(
                        Series::dashed(&label, &[t0, t1], &[*b, *b], Rgb::palette(j), 1)
                            .with_alpha(0.8),
                    );
                    label.clear();
                }
            }
        }
        for (j, ys) in data.iter().enumerate() {
            // The joints' colors are named once, in the positions panel.
            let name = if which == "positions" {
                format!("joint {}", j + 1)
            } else {
                String::new()
            };
            p.series
                .push(Series::line(&name, &f.t, ys, Rgb::palette(j), 2));
        }
        out.push(p);
    }
    out
}

/// The figure title for one or two plans.
pub fn title(files: &[PlanFig]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    let f = &files[0];
    format!(
        "{}: joint trajectory, {} joints, {} samples over {} s",
        super::names_title(&names),
        f.q.len(),
        f.t.len(),
        f.t.last().copied().unwrap_or(0.0) - f.t.first().copied().unwrap_or(0.0),
    )
}
