//! `optimize`'s result: the start and the optimized distribution together
//! (paths in space and every DoF over the phase), and the trace of every
//! objective per iteration.

use super::{dof_panels, path_panels, phases, projections, Dist, Scene, Traces};
use crate::plot::{Panel, Rgb, Series};
use proguide::ProMp;

/// One objective's trace.
pub struct Trace {
    /// Objective name.
    pub name: String,
    /// Mean of its sampled values per iteration.
    pub sampled: Vec<f64>,
    /// Its value on the mean trajectory after each iteration.
    pub on_mean: Vec<f64>,
}

/// One result file to draw.
pub struct OptimizeFig<'a> {
    /// The file's name (for titles).
    pub name: String,
    /// The distribution the optimizer started from (recorded in the result
    /// as `start`; older results lack it).
    pub start: Option<&'a ProMp>,
    /// The optimized distribution.
    pub result: &'a ProMp,
    /// A 6-D pose ProMP.
    pub pose: bool,
    /// `pro`, `rwr` or `rwpo`.
    pub algo: String,
    /// Iterations run.
    pub iterations: usize,
    /// `converged` or `max_iterations`.
    pub stopped: String,
    /// The objectives' traces.
    pub traces: Vec<Trace>,
    /// Samples of the optimized distribution (`T x D` each).
    pub samples: Vec<Vec<f64>>,
}

/// The panels of one result: paths, DoFs, then the trace.
pub fn panels(f: &OptimizeFig<'_>) -> Vec<Panel> {
    let p = f.result;
    let mut dists = Vec::new();
    if let Some(s) = f.start {
        let mut d = Dist::of(s, "start", Rgb::GRAY);
        d.dashed = true;
        d.width = 2;
        d.band_alpha = 0.18;
        d.band_label = "start ±2σ".into();
        dists.push(d);
    }
    let mut d = Dist::of(p, "optimized", Rgb::BLUE);
    d.band_label = "optimized ±2σ".into();
    dists.push(d);
    let traces: Vec<Traces> = if f.samples.is_empty() {
        Vec::new()
    } else {
        vec![Traces {
            label: format!("{} samples (optimized)", f.samples.len()),
            trajs: f.samples.clone(),
            color: Rgb::ORANGE,
            alpha: 0.6,
        }]
    };
    let mut out = path_panels(
        p.dof_names(),
        p.dofs(),
        &projections(p.dofs(), f.pose),
        &dists,
        &traces,
        &Scene::default(),
        &f.name,
    );
    out.extend(dof_panels(
        p.dof_names(),
        p.dofs(),
        f.pose,
        &phases(p.steps()),
        "phase z",
        &dists,
        &traces,
        &f.name,
    ));
    out.push(trace_panel(f));
    out
}

fn trace_panel(f: &OptimizeFig<'_>) -> Panel {
    let mut p = Panel {
        title: format!(
            "{}: objectives, {} iterations of {} ({})",
            f.name, f.iterations, f.algo, f.stopped
        ),
        x_label: "iteration".into(),
        y_label: "objective value (lower is better)".into(),
        ..Panel::default()
    };
    for (i, t) in f.traces.iter().enumerate() {
        let c = Rgb::palette(i);
        let xs: Vec<f64> = (1..=t.sampled.len()).map(|k| k as f64).collect();
        p.series.push(Series::line(
            &format!("{}: mean of samples", t.name),
            &xs,
            &t.sampled,
            c,
            2,
        ));
        p.series.push(Series::dashed(
            &format!("{}: on the mean", t.name),
            &xs,
            &t.on_mean,
            c,
            2,
        ));
    }
    p
}

/// The figure title for one or two results.
pub fn title(files: &[OptimizeFig<'_>]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    let start = if files.iter().all(|f| f.start.is_some()) {
        "start (gray) and optimized (blue)"
    } else {
        "optimized (the result records no start)"
    };
    format!(
        "{}: optimize, {start}, mean and ±2σ",
        super::names_title(&names)
    )
}
