//! The particle task's figures (like the paper's Figs. 7 and 8): the world
//! with its wall, held-out inferences, demonstrations, learning curves.

use super::trajectories::{distribution_into, points_xy};
use super::{BandShape, HeldOutDraw, LegendPos, Marker, Panel, Rect, RefLine, Rgb, Series, Style};
use crate::common::output::g;
use anyhow::Result;
use proguide::selfimprove::Task;
use proguide::tasks::particle::{ParticleEnv, WORLD};
use proguide::trainer::particle::ParticleOutput;

use std::path::Path;

/// A particle-world panel: walls, hole, start, goal.
pub fn world_panel(env: &ParticleEnv, title: &str) -> Panel {
    let mut p = Panel {
        title: title.into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: Some((0.0, WORLD)),
        y_range: Some((0.0, WORLD)),
        equal_aspect: true,
        legend: Some(LegendPos::LowerLeft),
        ..Panel::default()
    };
    for b in env.wall_boxes() {
        p.rects
            .push(Rect::new(b[0], b[1], b[2], b[3], Rgb::DARK_GRAY));
    }
    p.markers.push(Marker::cross(
        env.start[0],
        env.start[1],
        "start",
        Rgb::GREEN,
    ));
    p.markers
        .push(Marker::cross(env.xg, env.yg, "goal", Rgb::RED));
    p
}

/// Widen a world panel's ranges to the world and every finite point of its
/// series and bands (plus a small margin), so user data that leaves the
/// world `[0, 10]^2` is not cut off at its border.
pub fn fit_to_data(p: &mut Panel) {
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, WORLD, 0.0f64, WORLD);
    let mut take = |xs: &[f64], ys: &[f64]| {
        for (&x, &y) in xs.iter().zip(ys) {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    };
    for s in &p.series {
        take(&s.xs, &s.ys);
    }
    for b in &p.bands {
        match &b.shape {
            BandShape::Curve { xs, lo, hi } => {
                take(xs, lo);
                take(xs, hi);
            }
            BandShape::Strip { upper, lower } => {
                for &(x, y) in upper.iter().chain(lower) {
                    take(&[x], &[y]);
                }
            }
            BandShape::Polygon { xs, ys } => take(xs, ys),
        }
    }
    for m in &p.markers {
        take(&[m.x], &[m.y]);
    }
    let pad = |lo: f64, hi: f64| -> (f64, f64) {
        if lo == 0.0 && hi == WORLD {
            (lo, hi)
        } else {
            let m = 0.03 * (hi - lo);
            (lo - m, hi + m)
        }
    };
    p.x_range = Some(pad(x0, x1));
    p.y_range = Some(pad(y0, y1));
}

/// The labels of a self-improvement loop's learning-curve figure.
pub struct CurveLabels<'a> {
    /// Figure title (the data description is appended).
    pub title: &'a str,
    /// x axis label of every panel.
    pub x_label: &'a str,
    /// (panel title, y label) of the start error, end error and clearance panels.
    pub panels: [(&'a str, &'a str); 3],
    /// Label of the zero line of the clearance panel.
    pub zero_line: &'a str,
}

/// Fig. 8-like learning curves: per inference, the pre-optimization metrics
/// of both methods (`series`: GPR+PRO start/end/clearance, then GPR-only) with
/// their running means.
pub fn learning_curves(
    path: &Path,
    data: &str,
    series: &[(&str, Vec<f64>)],
    means: &[Vec<f64>],
) -> Result<()> {
    loop_learning_curves(
        path,
        &CurveLabels {
            title: "GPR + PRO vs GPR based only on demonstrations (pre-optimization metrics, like Fig. 8)",
            x_label: "inference (environment of the loop)",
            panels: [
                ("start error |tau(0) - s|", "start error"),
                ("end error |tau(T) - g|", "end error"),
                ("clearance min_t sd(tau(t))", "clearance"),
            ],
            zero_line: "collision below",
        },
        data,
        series,
        means,
    )
}

/// Learning curves of a self-improvement loop, both methods, one panel per
/// metric (`series`: GPR+PRO start/end/clearance, then GPR-only, with their
/// running means in `means`).
pub fn loop_learning_curves(
    path: &Path,
    labels: &CurveLabels,
    data: &str,
    series: &[(&str, Vec<f64>)],
    means: &[Vec<f64>],
) -> Result<()> {
    let n = series.first().map_or(0, |s| s.1.len());
    let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut panels = Vec::new();
    for (k, (title, y_label)) in labels.panels.iter().enumerate() {
        let mut p = Panel {
            title: title.to_string(),
            x_label: labels.x_label.into(),
            y_label: y_label.to_string(),
            legend: Some(if k == 2 {
                LegendPos::LowerRight
            } else {
                LegendPos::UpperRight
            }),
            ..Panel::default()
        };
        for (m, (label, color)) in [("GPR + PRO", Rgb::BLUE), ("GPR only", Rgb::ORANGE)]
            .iter()
            .enumerate()
        {
            let idx = m * 3 + k;
            p.series
                .push(Series::points("", &xs, &series[idx].1, *color, 1).with_alpha(0.25));
            p.series.push(Series::line(
                &format!("{label} (running mean, 50)"),
                &xs,
                &means[idx],
                *color,
                3,
            ));
        }
        if k == 2 {
            p.ref_lines
                .push(RefLine::horizontal(0.0, labels.zero_line, Rgb::GRAY));
        }
        panels.push(p);
    }
    super::render_png(
        path,
        &format!("{}; data: {data}", labels.title),
        &panels,
        3,
        (560, 420),
    )
}

/// Inferred distributions of both mappings on the first held-out environments (like Fig. 7).
pub fn held_out(path: &Path, out: &ParticleOutput, drawn: &[Vec<HeldOutDraw>]) -> Result<()> {
    let r = &out.result;
    let k = r.held_out_envs.len().min(4);
    let mut panels = Vec::new();
    for (m, (name, metrics, color)) in [
        ("GPR + PRO", &r.held_out_gpr_pro, Rgb::BLUE),
        ("GPR only", &r.held_out_gpr_only, Rgb::ORANGE),
    ]
    .into_iter()
    .enumerate()
    {
        for (i, (e, mi)) in r
            .held_out_envs
            .iter()
            .zip(metrics.iter())
            .take(k)
            .enumerate()
        {
            let env = out.task.env(e)?;
            let HeldOutDraw { promp: p, samples } = &drawn[m][i];
            let ok = out.task.solved(mi);
            let mut panel = world_panel(
                &env,
                &format!(
                    "{name}, held-out {}: {} (clearance {})",
                    i + 1,
                    if ok { "success" } else { "failure" },
                    g(mi.clearance)
                ),
            );
            distribution_into(&mut panel, p, samples, color, "mean");
            fit_to_data(&mut panel);
            panels.push(panel);
        }
    }
    super::render_png(
        path,
        &format!(
            "Inferred distributions on held-out environments (mean, ±2σ, 5 samples; like Fig. 7); data: {}",
            out.summary.data.describe()
        ),
        &panels,
        k.max(1),
        (430, 430),
    )
}

/// The first environments of the demonstration set with their demonstrations.
pub fn demonstrations(path: &Path, out: &ParticleOutput) -> Result<()> {
    if out.demos.is_empty() {
        return Ok(());
    }
    let mut panels = Vec::new();
    for (env, ds) in out.demos.iter().take(8) {
        let clipped = ds
            .iter()
            .filter(|d| proguide::tasks::particle::min_signed_distance_points(env, d) < 0.0)
            .count();
        let mut p = world_panel(
            env,
            &format!("{} of {} demonstrations clip the wall", clipped, ds.len()),
        );
        let curves: Vec<(Vec<f64>, Vec<f64>)> = ds.iter().map(|d| points_xy(d)).collect();
        p.series.push(Series::many(
            "demonstrations",
            &curves,
            Rgb::BLUE,
            Style::Line { width: 2 },
        ));
        fit_to_data(&mut p);
        panels.push(p);
    }
    let d = &out.summary.data;
    super::render_png(
        path,
        &format!(
            "Demonstrations ({}; the first {} of {} environments, {} demonstrations in all)",
            d.source,
            out.demos.len().min(8),
            d.environments,
            d.demonstrations
        ),
        &panels,
        4,
        (400, 400),
    )
}
