//! Trajectories in the demonstration CSV format (`sample`'s output, or
//! demonstrations): every trajectory per DoF over its `t` column, and the
//! paths in space for 2-D and 3-D positions (and the positions of poses
//! with quaternions).

use super::{column, dof_panels, path_panels, Scene, Traces};
use crate::plot::{Panel, Rgb, Series, Style};

/// One trajectory file to draw.
pub struct SamplesFig {
    /// The file's name (for titles).
    pub name: String,
    /// DoF names (the CSV header after `demo,t`).
    pub dof_names: Vec<String>,
    /// Per trajectory: its `t` column and its points (`n x D` row-major).
    pub trajs: Vec<(Vec<f64>, Vec<f64>)>,
}

impl SamplesFig {
    /// Positions `x, y, z` followed by a quaternion `qw, qx, qy, qz`.
    fn pose(&self) -> bool {
        self.dof_names == proguide::io::POSE_QUAT_NAMES
    }
}

/// The panels of one trajectory file.
pub fn panels(f: &SamplesFig) -> Vec<Panel> {
    let d = f.dof_names.len();
    let pairs = match d {
        2 => vec![(0, 1)],
        3 => vec![(0, 1), (0, 2)],
        7 if f.pose() => vec![(0, 1), (0, 2)],
        _ => Vec::new(),
    };
    let color = Rgb::ORANGE;
    let traces = [Traces {
        label: format!("{} trajectories", f.trajs.len()),
        trajs: f.trajs.iter().map(|(_, p)| p.clone()).collect(),
        color,
        alpha: 0.6,
    }];
    let mut out = path_panels(
        &f.dof_names,
        d,
        &pairs,
        &[],
        &traces,
        &Scene::default(),
        &f.name,
    );
    // Per DoF over each trajectory's own `t` column.
    let mut per_dof = dof_panels(&f.dof_names, d, false, &[], "t", &[], &[], &f.name);
    for (k, p) in per_dof.iter_mut().enumerate() {
        let curves: Vec<(Vec<f64>, Vec<f64>)> = f
            .trajs
            .iter()
            .map(|(t, pts)| (t.clone(), column(pts, d, k)))
            .collect();
        p.series.push(
            Series::many(&traces[0].label, &curves, color, Style::Line { width: 1 })
                .with_alpha(0.6),
        );
        if f.pose() && k >= 3 {
            p.y_label = format!("{} (unit quaternion)", f.dof_names[k]);
        }
    }
    out.extend(per_dof);
    out
}

/// The figure title for one or two trajectory files.
pub fn title(files: &[SamplesFig]) -> String {
    let d = files[0].dof_names.len();
    if let [f] = files {
        return format!("{}: {} trajectories of {d} DoFs", f.name, f.trajs.len());
    }
    let names: Vec<String> = files
        .iter()
        .map(|f| format!("{} ({})", f.name, f.trajs.len()))
        .collect();
    format!("{}: trajectories of {d} DoFs", super::names_title(&names))
}
