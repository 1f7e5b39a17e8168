//! Fig. 4: the trajectory through a window (demonstrations, optimized distributions, relevance, convergence).

use super::trajectories::{distribution_into, points_xy};
use super::{BarGroup, Bars, LegendPos, Marker, Panel, Rect, RefLine, Rgb, Series, Style};
use anyhow::Result;
use proguide_paper::fig4::Fig4Output;
use std::path::Path;

/// The Fig. 4 wall (two boxes leaving the window open).
fn fig4_walls(p: &mut Panel) {
    p.rects
        .push(Rect::new(0.49, 0.0, 0.51, 0.45, Rgb::DARK_GRAY));
    p.rects
        .push(Rect::new(0.49, 0.55, 0.51, 1.0, Rgb::DARK_GRAY));
}

fn fig4_markers(p: &mut Panel) {
    use proguide::tasks::fig4::{FIG4_CENTER, FIG4_END, FIG4_START};
    p.markers.push(Marker::cross(
        FIG4_START[0],
        FIG4_START[1],
        "start",
        Rgb::GREEN,
    ));
    p.markers.push(Marker::circle(
        FIG4_CENTER[0],
        FIG4_CENTER[1],
        "window",
        Rgb::BLACK,
    ));
    p.markers
        .push(Marker::cross(FIG4_END[0], FIG4_END[1], "end", Rgb::RED));
}

fn unit_panel(title: &str) -> Panel {
    let mut p = Panel {
        title: title.into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: Some((0.0, 1.0)),
        y_range: Some((0.0, 1.0)),
        equal_aspect: true,
        legend: Some(LegendPos::UpperLeft),
        ..Panel::default()
    };
    fig4_walls(&mut p);
    p
}

/// All Fig. 4 plots: trajectories, relevance, convergence.
pub fn fig4_plots(dir: &Path, out: &Fig4Output, samples: usize, seed: u64) -> Result<()> {
    // A: demonstrations; B-D: optimized distributions.
    let mut panels = Vec::new();
    let mut a = unit_panel("A: five demonstrations");
    let curves: Vec<(Vec<f64>, Vec<f64>)> = out.demos.iter().map(|d| points_xy(d)).collect();
    a.series.push(Series::many(
        "demonstrations",
        &curves,
        Rgb::BLUE,
        Style::Line { width: 2 },
    ));
    fig4_markers(&mut a);
    panels.push(a);
    for (i, (name, p, r)) in out.results.iter().enumerate() {
        let mut rng = proguide::rng::stream(seed, "fig4-plot-samples", 0);
        let s = p.sample_trajectories(samples, &mut rng)?;
        let mut panel = unit_panel(&format!(
            "{}: {} iterations",
            ["B: PRO", "C: RWR", "D: RWPO", "E: PRO, full covariance"][i.min(3)],
            r.iterations
        ));
        distribution_into(
            &mut panel,
            p,
            &s,
            Rgb::palette(i + 1),
            &format!("{name} mean"),
        );
        fig4_markers(&mut panel);
        panels.push(panel);
    }
    crate::plot::render_png(
        &dir.join("fig4_trajectories.png"),
        "Fig. 4: through the window",
        &panels,
        2,
        (560, 520),
    )?;

    // Relevance per weight (x and y), PRO and RWPO.
    let n = out.initial.basis().n();
    let cats: Vec<String> = (1..=n).map(|i| i.to_string()).collect();
    let mut rel_panels = Vec::new();
    for (method, rel) in [
        ("PRO (Pearson, initial mean)", &out.pro_relevance),
        ("RWPO (learned)", &out.rwpo_relevance),
    ] {
        for (d, dof) in ["x", "y"].iter().enumerate() {
            let groups = ["start", "via", "end"]
                .iter()
                .enumerate()
                .filter(|(k, _)| *k < rel.len())
                .map(|(k, name)| BarGroup {
                    label: name.to_string(),
                    values: rel[k][d * n..(d + 1) * n].to_vec(),
                    color: Rgb::palette(k + 2),
                })
                .collect();
            rel_panels.push(Panel {
                title: format!("{method}: weights of {dof}"),
                x_label: "weight index".into(),
                y_label: "relevance".into(),
                // Headroom so the legend does not cover bars.
                y_range: Some((0.0, 1.45)),
                bars: Some(Bars {
                    categories: cats.clone(),
                    groups,
                }),
                legend: Some(LegendPos::UpperRight),
                ..Panel::default()
            });
        }
    }
    crate::plot::render_png(
        &dir.join("fig4_relevance.png"),
        "Relevance of each weight to each objective",
        &rel_panels,
        2,
        (560, 400),
    )?;

    // Convergence: each objective on the mean trajectory per iteration.
    let mut conv = Vec::new();
    let initial = proguide_paper::fig4::errors(&out.initial.mean_trajectory());
    for (k, obj) in ["start", "via", "end"].iter().enumerate() {
        let mut p = Panel {
            title: format!("{obj} distance of the mean trajectory"),
            x_label: "iteration".into(),
            y_label: "log10 distance".into(),
            legend: Some(LegendPos::UpperRight),
            ..Panel::default()
        };
        for (i, (name, _, r)) in out.results.iter().enumerate() {
            // Iteration 0 is the fitted (initial) distribution.
            let xs: Vec<f64> = std::iter::once(0.0)
                .chain(r.trace.iter().map(|t| t.iteration as f64 + 1.0))
                .collect();
            let ys: Vec<f64> = std::iter::once(initial[k])
                .chain(r.trace.iter().map(|t| t.mean_trajectory_objectives[k].1))
                .map(|v| v.max(1e-12).log10())
                .collect();
            p.series
                .push(Series::line(name, &xs, &ys, Rgb::palette(i + 1), 2));
        }
        p.ref_lines
            .push(RefLine::horizontal(-2.0, "0.01", Rgb::GRAY));
        conv.push(p);
    }
    crate::plot::render_png(
        &dir.join("fig4_convergence.png"),
        "Convergence",
        &conv,
        3,
        (460, 380),
    )
}
