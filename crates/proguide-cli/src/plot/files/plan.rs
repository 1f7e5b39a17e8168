//! `plan`'s CSV: joint positions, velocities and accelerations over time,
//! with the robot's position and velocity limits.

use crate::plot::{Panel, Rgb, Series};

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
    pub limits: Option<(String, Vec<(f64, f64, f64)>)>,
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
            title: format!("{}: joint {which}", f.name),
            x_label: "t (s)".into(),
            y_label: unit.into(),
            ..Panel::default()
        };
        let mut limit_label = match (which, &f.limits) {
            ("positions", Some((robot, _))) => format!("{robot} position limits (dashed)"),
            ("velocities", Some((robot, _))) => format!("{robot} velocity limits (dashed)"),
            ("accelerations", Some((robot, _))) => {
                p.title
                    .push_str(&format!(" (the {robot} URDF gives no limits)"));
                String::new()
            }
            _ => String::new(),
        };
        for (j, ys) in data.iter().enumerate() {
            let c = Rgb::palette(j);
            // The joints' colors are named once, in the positions panel.
            let name = if which == "positions" {
                format!("joint {}", j + 1)
            } else {
                String::new()
            };
            p.series.push(Series::line(&name, &f.t, ys, c, 2));
            let bounds = match (which, lim(j)) {
                ("positions", Some((lo, hi, _))) => vec![lo, hi],
                ("velocities", Some((_, _, v))) => vec![-v, v],
                _ => Vec::new(),
            };
            for b in bounds.into_iter().filter(|b| b.is_finite()) {
                p.series
                    .push(Series::dashed(&limit_label, &[t0, t1], &[b, b], c, 1).with_alpha(0.8));
                limit_label.clear();
            }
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
        "joint trajectory: {} joints, {} samples over {} s -- {}",
        f.q.len(),
        f.t.len(),
        crate::output::g(f.t.last().copied().unwrap_or(0.0) - f.t.first().copied().unwrap_or(0.0)),
        super::names_title(&names)
    )
}
