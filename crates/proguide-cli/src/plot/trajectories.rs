//! Trajectories and trajectory distributions in a panel (shared by the figures).

use super::{Band, Panel, Rgb, Series, Style};
use proguide::ProMp;

/// Split a row-major `T x 2` trajectory into x and y.
pub fn xy(traj: &[f64]) -> (Vec<f64>, Vec<f64>) {
    (
        traj.iter().step_by(2).copied().collect(),
        traj.iter().skip(1).step_by(2).copied().collect(),
    )
}

/// Split 2-D points into x and y.
pub fn points_xy(points: &[[f64; 2]]) -> (Vec<f64>, Vec<f64>) {
    (
        points.iter().map(|p| p[0]).collect(),
        points.iter().map(|p| p[1]).collect(),
    )
}

/// Samples, mean and a ±2σ tube of a 2-D ProMP in a panel.
pub fn distribution_into(
    p: &mut Panel,
    promp: &ProMp,
    samples: &[Vec<f64>],
    color: Rgb,
    label: &str,
) {
    let curves: Vec<(Vec<f64>, Vec<f64>)> = samples.iter().map(|s| xy(s)).collect();
    let (mx, my) = xy(&promp.mean_trajectory());
    let (sx, sy) = xy(&promp.std_trajectory());
    p.bands
        .push(Band::tube("±2σ", &mx, &my, &sx, &sy, 2.0, color));
    p.series
        .push(Series::many("samples", &curves, color, Style::Line { width: 1 }).with_alpha(0.35));
    p.series.push(Series::line(label, &mx, &my, Rgb::BLACK, 3));
}
