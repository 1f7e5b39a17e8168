//! Fig. 3: samples of the two-weight problem before and after optimization.

use super::trajectories::xy;
use super::{LegendPos, Panel, RefLine, Rgb, Series};
use anyhow::Result;
use std::path::Path;

/// Fig. 3: scatter of samples before (gray) and after (color) for each line and variant.
pub fn fig3_scatter(path: &Path, data: &[(&str, &str, Vec<f64>, Vec<f64>)]) -> Result<()> {
    let mut panels = Vec::new();
    for (line, variant, before, after) in data {
        let (bx, by) = xy(before);
        let (ax, ay) = xy(after);
        let mut p = Panel {
            title: format!("{line} line: {variant}"),
            x_label: "w1".into(),
            y_label: "w2".into(),
            x_range: Some((-3.5, 3.5)),
            y_range: Some((-3.5, 3.5)),
            equal_aspect: true,
            legend: Some(LegendPos::LowerLeft),
            ..Panel::default()
        };
        p.series
            .push(Series::points("before", &bx, &by, Rgb::GRAY, 2).with_alpha(0.5));
        p.series
            .push(Series::points("after 50 iterations", &ax, &ay, Rgb::RED, 3).with_alpha(0.8));
        // The solution set: w1 = 2, or w1 + w2 = 2.
        if *line == "vertical" {
            p.ref_lines.push(RefLine::vertical(2.0, "o = 0", Rgb::BLUE));
        } else {
            // Endpoints inside the plotted square (w1 + w2 = 2).
            let xs = [-1.5, 3.5];
            let ys = [3.5, -1.5];
            p.series
                .push(Series::dashed("o = 0", &xs, &ys, Rgb::BLUE, 2));
        }
        panels.push(p);
    }
    crate::plot::render_png(
        path,
        "Fig. 3: samples before and after optimization (seed 0)",
        &panels,
        3,
        (520, 460),
    )
}
