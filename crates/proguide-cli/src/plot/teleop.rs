//! The teleoperated arm's figure (like the paper's Fig. 11): top views of
//! the table with the guide's tube before and after each change of the
//! scene, the cylinder and target positions, and the executed paths.

use super::{Band, LegendPos, Marker, Panel, Rgb, Series};
use anyhow::Result;
use proguide_paper::teleop_arm::{GuideRecord, TeleopTrial, CYLINDER_RADIUS, START};
use std::path::Path;

fn circle(c: [f64; 2], r: f64) -> (Vec<f64>, Vec<f64>) {
    (0..48)
        .map(|k| {
            let a = k as f64 / 48.0 * std::f64::consts::TAU;
            (c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .unzip()
}

/// The path of a trial between two times, as `(x, y)` of the tool tip.
fn path(t: &TeleopTrial, from: f64, to: f64) -> (Vec<f64>, Vec<f64>) {
    t.samples
        .iter()
        .filter(|s| s.t >= from && s.t <= to)
        .map(|s| (s.tool[0], s.tool[1]))
        .unzip()
}

fn guide_panel(
    g: &GuideRecord,
    k: usize,
    next: f64,
    guided: &TeleopTrial,
    unguided: &TeleopTrial,
    prev: Option<&GuideRecord>,
) -> Panel {
    let title = if k == 0 {
        format!("trial {}: start", guided.index)
    } else {
        let c = guided
            .changes
            .iter()
            .filter(|c| !c.skipped)
            .nth(k - 1)
            .map(|c| {
                format!("{:?} moved at {:.2} s", c.moved, c.time)
                    .replace("Cylinder", "cylinder")
                    .replace("Target", "target")
            })
            .unwrap_or_default();
        c
    };
    let mut p = Panel {
        title,
        x_label: "x (m)".into(),
        y_label: "y (m)".into(),
        x_range: Some((0.28, 0.92)),
        y_range: Some((-0.40, 0.42)),
        equal_aspect: true,
        legend: if k == 0 {
            Some(LegendPos::UpperRight)
        } else {
            None
        },
        ..Panel::default()
    };
    let xs: Vec<f64> = g.mean.iter().map(|m| m[0]).collect();
    let ys: Vec<f64> = g.mean.iter().map(|m| m[1]).collect();
    let sx: Vec<f64> = g.sd.iter().map(|m| m[0]).collect();
    let sy: Vec<f64> = g.sd.iter().map(|m| m[1]).collect();
    if let Some(pg) = prev {
        let (px, py): (Vec<f64>, Vec<f64>) = pg.mean.iter().map(|m| (m[0], m[1])).unzip();
        p.series.push(Series::dashed("", &px, &py, Rgb::GRAY, 1));
        let (cx, cy) = circle(pg.scene.cylinder, CYLINDER_RADIUS);
        let mut b = Band::polygon("", &cx, &cy, Rgb::GRAY);
        b.alpha = 0.3;
        p.bands.push(b);
    }
    p.bands.push(Band::tube(
        if k == 0 { "guide ±2σ" } else { "" },
        &xs,
        &ys,
        &sx,
        &sy,
        2.0,
        Rgb::ORANGE,
    ));
    p.series.push(Series::line("", &xs, &ys, Rgb::ORANGE, 2));
    let (cx, cy) = circle(g.scene.cylinder, CYLINDER_RADIUS);
    let mut b = Band::polygon(if k == 0 { "cylinder" } else { "" }, &cx, &cy, Rgb::RED);
    b.alpha = 0.8;
    p.bands.push(b);
    let (ux, uy) = path(unguided, 0.0, f64::INFINITY);
    p.series.push(Series::dashed(
        if k == 0 { "unguided" } else { "" },
        &ux,
        &uy,
        Rgb::PURPLE,
        1,
    ));
    let (dx, dy) = path(guided, 0.0, g.from);
    p.series
        .push(Series::line("", &dx, &dy, Rgb::BLUE, 1).with_alpha(0.4));
    let (gx, gy) = path(guided, g.from, next);
    p.series.push(Series::line(
        if k == 0 { "guided" } else { "" },
        &gx,
        &gy,
        Rgb::BLUE,
        3,
    ));
    p.markers
        .push(Marker::circle(START[0], START[1], "start", Rgb::BLACK));
    p.markers.push(Marker::cross(
        g.scene.target[0],
        g.scene.target[1],
        "target",
        Rgb::GREEN,
    ));
    if let Some(pg) = prev {
        if pg.scene.target != g.scene.target {
            p.markers.push(Marker::cross(
                pg.scene.target[0],
                pg.scene.target[1],
                "old target",
                Rgb::GRAY,
            ));
        }
    }
    p
}

/// Fig. 11-like rows: for each chosen trial, one panel per guide (the start
/// and every change), with both conditions' paths, under `title`.
pub fn fig11(path_out: &Path, title: &str, pairs: &[(&TeleopTrial, &TeleopTrial)]) -> Result<()> {
    let cols = pairs
        .iter()
        .map(|(g, _)| g.guides.len())
        .max()
        .unwrap_or(1)
        .clamp(1, 4);
    let mut panels = Vec::new();
    for (guided, unguided) in pairs {
        for k in 0..cols {
            match guided.guides.get(k) {
                Some(g) => {
                    let next = guided.guides.get(k + 1).map_or(f64::INFINITY, |n| n.from);
                    let prev = if k > 0 {
                        guided.guides.get(k - 1)
                    } else {
                        None
                    };
                    panels.push(guide_panel(g, k, next, guided, unguided, prev));
                }
                None => panels.push(Panel::default()),
            }
        }
    }
    super::render_png(path_out, title, &panels, cols, (430, 560))
}
