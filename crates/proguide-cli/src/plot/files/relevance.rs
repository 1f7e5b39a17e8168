//! `relevance`'s JSON: a heat map of the relevance of every weight (x) to
//! every objective (rows), in five bins of 0.2.

use crate::plot::{Bars, LegendPos, Panel, Rect, Rgb};

/// One relevance file to draw.
pub struct RelevanceFig {
    /// The file's name (for titles).
    pub name: String,
    /// Objective names, in task order.
    pub objectives: Vec<String>,
    /// Per objective, the relevance of each weight (DoF-major), in `[0, 1]`.
    pub relevance: Vec<Vec<f64>>,
    /// `S_rel`, if recorded.
    pub samples: Option<u64>,
}

/// Colors of the bins `[0, 0.2)`, ..., `[0.8, 1]` (light to dark, ColorBrewer YlGnBu).
const BINS: [Rgb; 5] = [
    Rgb(255, 255, 204),
    Rgb(161, 218, 180),
    Rgb(65, 182, 196),
    Rgb(44, 127, 184),
    Rgb(37, 52, 148),
];

fn bin(v: f64) -> usize {
    ((v * 5.0).floor().max(0.0) as usize).min(4)
}

/// The heat map of one file.
pub fn panels(f: &RelevanceFig) -> Vec<Panel> {
    let w = f.relevance.iter().map(|r| r.len()).max().unwrap_or(0);
    // Blank categories to the right leave the legend room.
    let room = (w * 2).div_ceil(5).max(3);
    let mut categories: Vec<String> = (1..=w).map(|i| i.to_string()).collect();
    categories.extend(vec![String::new(); room]);
    // The first objective on top.
    let n_rows = f.objectives.len();
    let rows: Vec<String> = f
        .objectives
        .iter()
        .zip(&f.relevance)
        .rev()
        .map(|(n, r)| {
            if r.iter().all(|v| *v == 0.0) {
                format!("{n} (skipped)")
            } else {
                n.clone()
            }
        })
        .collect();
    let mut p = Panel {
        title: format!(
            "{}: {} objectives, {w} weights{}",
            f.name,
            n_rows,
            f.samples
                .map(|s| format!(", S_rel = {s}"))
                .unwrap_or_default()
        ),
        x_label: "weight (DoF-major: the first DoF's weights, then the next DoF's)".into(),
        y_label: "objective".into(),
        bars: Some(Bars {
            categories,
            groups: Vec::new(),
        }),
        y_categories: rows,
        legend: Some(LegendPos::UpperRight),
        ..Panel::default()
    };
    // Cells, the darkest bin first so that the legend lists bins high to low;
    // the first cell of each bin carries its legend entry.
    let mut cells: Vec<(usize, usize, usize)> = Vec::new();
    for (k, r) in f.relevance.iter().enumerate() {
        for (i, v) in r.iter().enumerate() {
            if v.is_finite() {
                cells.push((bin(*v), k, i));
            }
        }
    }
    cells.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut labelled = [false; 5];
    for (b, k, i) in cells {
        let y = (n_rows - 1 - k) as f64;
        let mut rect = Rect::new(i as f64 - 0.5, y - 0.5, i as f64 + 0.5, y + 0.5, BINS[b]);
        if !labelled[b] {
            labelled[b] = true;
            rect.label = if b == 4 {
                "relevance 0.8 – 1".into()
            } else {
                format!(
                    "relevance {:.1} – {:.1}",
                    b as f64 * 0.2,
                    (b + 1) as f64 * 0.2
                )
            };
        }
        p.rects.push(rect);
    }
    vec![p]
}

/// The figure title for one or two relevance files.
pub fn title(files: &[RelevanceFig]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    if files.len() > 1 {
        return format!("{}: PRO relevance", super::names_title(&names));
    }
    format!(
        "{}: PRO relevance (Algorithm 1; 1 = the weight most correlated with the objective)",
        names[0]
    )
}
