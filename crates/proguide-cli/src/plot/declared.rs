//! Figures of a task declared in a file: learning curves per objective with
//! a success threshold, and held-out inferences in the plane of the first
//! two DoFs.

use super::trajectories::distribution_into;
use super::{HeldOutDraw, LegendPos, Marker, Panel, Rect, RefLine, Rgb, Series};
use anyhow::Result;
use proguide::objective::Kind;
use proguide::selfimprove::Task;
use proguide::trainer::declared::DeclaredOutput;
use std::path::Path;

/// One panel per objective that has a `success_max`: both methods'
/// pre-optimization values per inference (points) and their running means,
/// with the threshold as a reference line. `cols`/`means`: GPR+PRO's
/// objectives in order, then GPR-only's.
pub fn learning_curves(
    path: &Path,
    out: &DeclaredOutput,
    cols: &[Vec<f64>],
    means: &[Vec<f64>],
) -> Result<()> {
    let names = out.task.objective_names();
    let k_obj = names.len();
    let n = cols.first().map_or(0, |c| c.len());
    let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut panels = Vec::new();
    for (k, (name, max)) in names.iter().zip(out.task.success_max()).enumerate() {
        let Some(max) = max else { continue };
        let mut p = Panel {
            title: format!("{name} (solved at most {max})"),
            x_label: "inference (environment of the loop)".into(),
            y_label: name.clone(),
            legend: Some(LegendPos::UpperRight),
            ..Panel::default()
        };
        for (m, (label, color)) in [("GPR + PRO", Rgb::BLUE), ("GPR only", Rgb::ORANGE)]
            .iter()
            .enumerate()
        {
            let idx = m * k_obj + k;
            p.series
                .push(Series::points("", &xs, &cols[idx], *color, 1).with_alpha(0.25));
            p.series.push(Series::line(
                &format!("{label} (running mean, 50)"),
                &xs,
                &means[idx],
                *color,
                3,
            ));
        }
        p.ref_lines
            .push(RefLine::horizontal(max, "success_max", Rgb::GRAY));
        panels.push(p);
    }
    let cols_n = panels.len().clamp(1, 3);
    super::render_png(
        path,
        &format!(
            "Task {}: GPR + PRO vs GPR only (pre-optimization values of the inferred mean); data: {}",
            out.task.name,
            out.summary.data.describe()
        ),
        &panels,
        cols_n,
        (560, 420),
    )
}

/// The first four held-out environments: both methods' inferred
/// distributions in the plane of DoFs 0 and 1, with the objectives' points
/// and walls drawn.
pub fn held_out(path: &Path, out: &DeclaredOutput, drawn: &[Vec<HeldOutDraw>]) -> Result<()> {
    let r = &out.result;
    let k = r.held_out_envs.len().min(4);
    let dn = &out.task.dof_names;
    let mut panels = Vec::new();
    for (m, (name, metrics, color)) in [
        ("GPR + PRO", &r.held_out_gpr_pro, Rgb::BLUE),
        ("GPR only", &r.held_out_gpr_only, Rgb::ORANGE),
    ]
    .into_iter()
    .enumerate()
    {
        for (i, (e, mi)) in r.held_out_envs.iter().zip(metrics).take(k).enumerate() {
            let HeldOutDraw { promp: p, samples } = &drawn[m][i];
            let mut panel = Panel {
                title: format!(
                    "{name}, held-out {}: {}",
                    i + 1,
                    if out.task.solved(mi) {
                        "success"
                    } else {
                        "failure"
                    }
                ),
                x_label: dn.first().cloned().unwrap_or_default(),
                y_label: dn.get(1).cloned().unwrap_or_default(),
                equal_aspect: true,
                legend: Some(LegendPos::LowerLeft),
                ..Panel::default()
            };
            for o in out.task.objectives(e)? {
                match &o.kind {
                    Kind::Start { point } => {
                        panel
                            .markers
                            .push(Marker::cross(point[0], point[1], "start", Rgb::GREEN))
                    }
                    Kind::End { point } => {
                        panel
                            .markers
                            .push(Marker::cross(point[0], point[1], "end", Rgb::RED))
                    }
                    Kind::Via { point, dofs: None } | Kind::ViaAt { point, .. } => panel
                        .markers
                        .push(Marker::cross(point[0], point[1], "via", Rgb::PURPLE)),
                    Kind::Clearance { point, dofs, .. } if dofs[..] == [0, 1] => {
                        panel.markers.push(Marker::cross(
                            point[0],
                            point[1],
                            "obstacle",
                            Rgb::DARK_GRAY,
                        ))
                    }
                    Kind::Walls { wall } => {
                        for b in wall.boxes_within(-1e3, 1e3) {
                            panel
                                .rects
                                .push(Rect::new(b[0], b[1], b[2], b[3], Rgb::DARK_GRAY));
                        }
                    }
                    _ => {}
                }
            }
            distribution_into(&mut panel, p, samples, color, "mean");
            // The walls reach far: show the trajectories and markers only.
            let (mut x0, mut x1, mut y0, mut y1) = (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            );
            for s in &panel.series {
                for (&x, &y) in s.xs.iter().zip(&s.ys) {
                    if x.is_finite() && y.is_finite() {
                        x0 = x0.min(x);
                        x1 = x1.max(x);
                        y0 = y0.min(y);
                        y1 = y1.max(y);
                    }
                }
            }
            for mk in &panel.markers {
                x0 = x0.min(mk.x);
                x1 = x1.max(mk.x);
                y0 = y0.min(mk.y);
                y1 = y1.max(mk.y);
            }
            if x0.is_finite() && y0.is_finite() {
                let pad = 0.1 * (x1 - x0).max(y1 - y0).max(1e-9);
                panel.x_range = Some((x0 - pad, x1 + pad));
                panel.y_range = Some((y0 - pad, y1 + pad));
            }
            panels.push(panel);
        }
    }
    super::render_png(
        path,
        &format!(
            "Task {}: inferred distributions on held-out environments (mean, ±2σ, 5 samples); data: {}",
            out.task.name,
            out.summary.data.describe()
        ),
        &panels,
        k.max(1),
        (430, 430),
    )
}
