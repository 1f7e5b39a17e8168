//! A ProMP (`fit`, `condition`, `query`): mean and ±2σ of every DoF over
//! the phase, the path in space for 2-D and 3-D positions (and a 6-D
//! pose's positions), optionally its demonstrations and a few samples.

use super::{dof_panels, path_panels, phases, projections, Dist, Scene, Traces};
use crate::plot::{Panel, Rgb};
use proguide::ProMp;

/// One ProMP file to draw.
pub struct PrompFig<'a> {
    /// The file's name (for titles).
    pub name: String,
    /// The ProMP.
    pub promp: &'a ProMp,
    /// A 6-D pose ProMP (positions and rotation vectors).
    pub pose: bool,
    /// Demonstrations resampled to the ProMP's steps (`T x D` each), if
    /// given, and the name of their file.
    pub demos: Vec<Vec<f64>>,
    /// The demonstrations' file name.
    pub demos_name: String,
    /// Sampled trajectories (`T x D` each).
    pub samples: Vec<Vec<f64>>,
}

/// The panels of one ProMP: paths in space first, then one per DoF.
pub fn panels(f: &PrompFig<'_>) -> Vec<Panel> {
    let p = f.promp;
    let names = p.dof_names();
    let dist = Dist::of(p, "mean", Rgb::BLUE);
    let mut traces = Vec::new();
    if !f.demos.is_empty() {
        traces.push(Traces {
            label: format!("{} demonstrations, {}", f.demos.len(), f.demos_name),
            trajs: f.demos.clone(),
            color: Rgb::BLACK,
            alpha: 0.45,
        });
    }
    if !f.samples.is_empty() {
        traces.push(Traces {
            label: format!("{} samples", f.samples.len()),
            trajs: f.samples.clone(),
            color: Rgb::ORANGE,
            alpha: 0.6,
        });
    }
    let dists = [dist];
    let mut out = path_panels(
        names,
        p.dofs(),
        &projections(p.dofs(), f.pose),
        &dists,
        &traces,
        &Scene::default(),
        &f.name,
    );
    out.extend(dof_panels(
        names,
        p.dofs(),
        f.pose,
        &phases(p.steps()),
        "phase z",
        &dists,
        &traces,
        &f.name,
    ));
    out
}

/// The figure title for one or two ProMP files.
pub fn title(files: &[PrompFig<'_>]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    let f = &files[0];
    if files.len() > 1 {
        return format!(
            "{}: ProMPs, mean and ±2σ over phase",
            super::names_title(&names)
        );
    }
    let what = if f.pose {
        "pose ProMP (x, y, z, rotation vector relative to its reference orientation)".to_string()
    } else {
        format!("ProMP of {} DoFs", f.promp.dofs())
    };
    format!(
        "{}: {what}, {} basis functions, {} steps; mean and ±2σ over phase",
        f.name,
        f.promp.basis().n(),
        f.promp.steps(),
    )
}
