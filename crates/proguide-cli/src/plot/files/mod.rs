//! Figures of the files the command line writes (`proguide plot`, docs/cli.md).
//!
//! Each submodule turns one kind of file, already loaded into plain data
//! (ProMPs, arrays, names), into panels; [`arrange`] lays out one file's
//! panels, or two files' side by side with shared axis ranges (before and
//! after), and [`write`] renders the figure. Nothing here reads files or
//! runs an inference: `cmd/plot.rs` does that.

pub mod model;
pub mod optimize;
pub mod plan;
pub mod promp;
pub mod relevance;
pub mod samples;

use super::axes::data_extents;
use super::{Band, BandShape, LegendPos, Marker, Panel, Rgb, Series};
use anyhow::Result;
use proguide::ProMp;
use std::path::Path;

/// A figure: its title, its panels (row-major) and the number of columns.
pub struct Figure {
    /// Figure title.
    pub title: String,
    /// The panels, row-major; placeholders (`Panel::default()`) stay blank.
    pub panels: Vec<Panel>,
    /// Columns of the grid.
    pub cols: usize,
}

/// Render `fig` to `path` (PNG, or SVG when `svg`), each panel `panel_px`
/// pixels, atomically.
pub fn write(path: &Path, fig: &Figure, panel_px: (u32, u32), svg: bool) -> Result<()> {
    if svg {
        super::render_svg(path, &fig.title, &fig.panels, fig.cols, panel_px)
    } else {
        super::render_png(path, &fig.title, &fig.panels, fig.cols, panel_px)
    }
}

/// The pixel size of `fig` rendered with panels of `panel_px` (what
/// [`write`] produces).
pub fn size(fig: &Figure, panel_px: (u32, u32)) -> Result<(u32, u32)> {
    super::render::figure_size(fig.panels.len(), fig.cols, panel_px, &fig.title)
}

/// Lays out the panels of one file, or of two files side by side (each
/// file's panels in its own block of columns, corresponding panels with the
/// same axis ranges), and places every legend in the emptiest corner.
pub fn arrange(title: String, mut files: Vec<Vec<Panel>>, panel_px: (u32, u32)) -> Figure {
    if files.len() == 2 {
        let (a, b) = files.split_at_mut(1);
        for (pa, pb) in a[0].iter_mut().zip(b[0].iter_mut()) {
            share_ranges(pa, pb);
        }
    }
    for p in files.iter_mut().flatten() {
        place_legend(p, panel_px);
    }
    match files.len() {
        1 => {
            let mut panels = files.pop().unwrap_or_default();
            // One file: the figure title names it, the panels need not.
            if let Some((name, _)) = title.split_once(": ") {
                let prefix = format!("{name}: ");
                for p in &mut panels {
                    if let Some(rest) = p.title.strip_prefix(&prefix) {
                        p.title = rest.to_string();
                    }
                }
            }
            let n = panels.len();
            let cols = match n {
                0..=3 => n.max(1),
                _ => n.div_ceil(2).min(4),
            };
            Figure {
                title,
                panels,
                cols,
            }
        }
        _ => {
            let n = files.iter().map(|f| f.len()).max().unwrap_or(1);
            let c = match n {
                0..=3 => 1,
                _ => 2,
            };
            let rows = n.div_ceil(c);
            let mut panels = Vec::new();
            for r in 0..rows {
                for f in &files {
                    for k in 0..c {
                        panels.push(f.get(r * c + k).cloned().unwrap_or_default());
                    }
                }
            }
            Figure {
                title,
                panels,
                cols: c * files.len(),
            }
        }
    }
}

/// Gives two corresponding panels the union of their data ranges (numeric
/// axes without a fixed range only).
fn share_ranges(a: &mut Panel, b: &mut Panel) {
    if a.bars.is_some() || b.bars.is_some() {
        return;
    }
    let (ax, ay) = data_extents(a);
    let (bx, by) = data_extents(b);
    let union = |p: super::axes::Extent, q: super::axes::Extent| {
        let mut e = p;
        if !q.is_empty() {
            e.add(q.lo);
            e.add(q.hi);
        }
        padded(e)
    };
    if a.x_range.is_none() && b.x_range.is_none() {
        let r = union(ax, bx);
        a.x_range = Some(r);
        b.x_range = Some(r);
    }
    if a.y_range.is_none() && b.y_range.is_none() && a.y_categories.is_empty() {
        let r = union(ay, by);
        a.y_range = Some(r);
        b.y_range = Some(r);
    }
}

/// Fixes a numeric panel's ranges to its data and moves its legend to the
/// corner the drawing leaves most free.
fn place_legend(p: &mut Panel, (pw, ph): (u32, u32)) {
    if p.bars.is_some() || !p.y_categories.is_empty() || p.legend.is_none() {
        return;
    }
    let (ex, ey) = data_extents(p);
    if ex.is_empty() {
        return;
    }
    p.x_range.get_or_insert_with(|| padded(ex));
    p.y_range.get_or_insert_with(|| padded(ey));
    let labels: Vec<usize> = p
        .series
        .iter()
        .map(|s| s.label.chars().count())
        .chain(p.bands.iter().map(|b| b.label.chars().count()))
        .chain(p.rects.iter().map(|r| r.label.chars().count()))
        .filter(|n| *n > 0)
        .collect();
    if labels.is_empty() {
        return;
    }
    let longest = labels.iter().copied().max().unwrap_or(0) as f64;
    let w = ((longest * 8.5 + 60.0) / (pw as f64 - 90.0).max(50.0)).min(0.9);
    let h = ((labels.len() as f64 * 21.0 + 14.0) / (ph as f64 - 100.0).max(50.0)).min(0.6);
    let pos = p.emptiest_legend_corner(w, h);
    p.legend = Some(pos);
    if covers_data(p, pos, w, h) {
        // No corner is free: raise the top of the y range so that the
        // legend sits above the data.
        if let Some((lo, hi)) = p.y_range {
            p.y_range = Some((lo, lo + (hi - lo) / (1.0 - h)));
            p.legend = Some(LegendPos::UpperRight);
        }
    }
}

/// A data range with a margin; one narrower than rounding noise (e.g. a
/// rotation-vector component that is zero up to 1e-26) as an empty one.
fn padded(e: super::axes::Extent) -> (f64, f64) {
    if !e.is_empty() && e.hi - e.lo <= 1e-9 * (1.0 + e.lo.abs().max(e.hi.abs())) {
        let mid = 0.5 * (e.lo + e.hi);
        let d = (mid.abs() * 0.05).max(0.5);
        return (mid - d, mid + d);
    }
    e.padded()
}

/// Whether a legend box (`w` x `h`, fractions of the fixed ranges) in the
/// corner `pos` covers a point of the panel's series or bands.
fn covers_data(p: &Panel, pos: LegendPos, w: f64, h: f64) -> bool {
    let (Some((x0, x1)), Some((y0, y1))) = (p.x_range, p.y_range) else {
        return false;
    };
    let (bw, bh) = ((x1 - x0) * w, (y1 - y0) * h);
    let (bx, by) = match pos {
        LegendPos::UpperRight => (x1 - bw, y1 - bh),
        LegendPos::UpperLeft => (x0, y1 - bh),
        LegendPos::LowerRight => (x1 - bw, y0),
        LegendPos::LowerLeft => (x0, y0),
    };
    let inside = |x: f64, y: f64| x >= bx && x <= bx + bw && y >= by && y <= by + bh;
    let series = p
        .series
        .iter()
        .any(|s| s.xs.iter().zip(&s.ys).any(|(x, y)| inside(*x, *y)));
    let bands = p.bands.iter().any(|b| match &b.shape {
        BandShape::Curve { xs, lo, hi } => xs.iter().zip(lo.iter().zip(hi)).any(|(x, (l, h))| {
            inside(*x, *l)
                || inside(*x, *h)
                || (*l <= by && *h >= by + bh && *x >= bx && *x <= bx + bw)
        }),
        BandShape::Strip { upper, lower } => upper.iter().chain(lower).any(|q| inside(q.0, q.1)),
        BandShape::Polygon { xs, ys } => xs.iter().zip(ys).any(|(x, y)| inside(*x, *y)),
    });
    series || bands
}

/// `n` phases evenly spread over `[0, 1]`.
pub fn phases(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            }
        })
        .collect()
}

/// A trajectory distribution to draw: its mean and per-step standard
/// deviation (row-major `T x D`).
#[derive(Clone)]
pub struct Dist {
    /// Legend text of the mean.
    pub label: String,
    /// Mean trajectory, `T x D`.
    pub mean: Vec<f64>,
    /// Standard deviation per step and DoF, `T x D`.
    pub sd: Vec<f64>,
    /// Color of the mean and the band.
    pub color: Rgb,
    /// Line width of the mean.
    pub width: u32,
    /// Opacity of the ±2σ band.
    pub band_alpha: f64,
    /// Dashed mean (a secondary distribution).
    pub dashed: bool,
    /// Legend text of the ±2σ band over the phase (empty: none).
    pub band_label: String,
}

impl Dist {
    /// The distribution of a ProMP.
    pub fn of(p: &ProMp, label: &str, color: Rgb) -> Dist {
        Dist {
            label: label.to_string(),
            mean: p.mean_trajectory(),
            sd: p.std_trajectory(),
            color,
            width: 3,
            band_alpha: Band::ALPHA,
            dashed: false,
            band_label: "±2σ".into(),
        }
    }

    fn mean_series(&self, label: &str, xs: &[f64], ys: &[f64]) -> Series {
        if self.dashed {
            Series::dashed(label, xs, ys, self.color, self.width)
        } else {
            Series::line(label, xs, ys, self.color, self.width)
        }
    }
}

/// Trajectories drawn as thin lines (demonstrations, samples).
#[derive(Clone)]
pub struct Traces {
    /// Legend text (one entry for all).
    pub label: String,
    /// The trajectories, each `T_i x D` row-major.
    pub trajs: Vec<Vec<f64>>,
    /// Color.
    pub color: Rgb,
    /// Opacity.
    pub alpha: f64,
}

/// What surrounds a path in space: walls, point obstacles, labelled points.
#[derive(Clone, Default)]
pub struct Scene {
    /// Walls as `[x0, y0, x1, y1]` boxes.
    pub rects: Vec<[f64; 4]>,
    /// Point obstacles: centre, the clearance asked of them, name.
    pub obstacles: Vec<([f64; 2], f64, String)>,
    /// Labelled points (start, goal, target).
    pub points: Vec<([f64; 2], String, Rgb)>,
}

/// Column `d` of a row-major `T x D` array.
pub fn column(a: &[f64], dofs: usize, d: usize) -> Vec<f64> {
    a.iter().skip(d).step_by(dofs.max(1)).copied().collect()
}

/// The pairs of DoFs a path in space is drawn in: `x-y` for 2 DoFs, `x-y`
/// and `x-z` for 3 (and for the positions of a 6-D pose ProMP).
pub fn projections(dofs: usize, pose: bool) -> Vec<(usize, usize)> {
    match dofs {
        2 => vec![(0, 1)],
        3 => vec![(0, 1), (0, 2)],
        6 if pose => vec![(0, 1), (0, 2)],
        _ => Vec::new(),
    }
}

/// The label of DoF `d` (`rx (rad)` for the rotation vector of a pose).
pub fn dof_label(names: &[String], d: usize, pose: bool) -> String {
    let n = names.get(d).cloned().unwrap_or_else(|| format!("x{d}"));
    if pose && d >= 3 {
        format!("{n} (rad, rotation vector)")
    } else {
        n
    }
}

/// Panels of paths in space: for each projection `(a, b)`, the ±2σ tube and
/// mean of every distribution, the traces, and the scene (first projection
/// only).
pub fn path_panels(
    names: &[String],
    dofs: usize,
    pairs: &[(usize, usize)],
    dists: &[Dist],
    traces: &[Traces],
    scene: &Scene,
    title: &str,
) -> Vec<Panel> {
    pairs
        .iter()
        .enumerate()
        .map(|(k, &(a, b))| {
            let (na, nb) = (dof_label(names, a, false), dof_label(names, b, false));
            let mut p = Panel {
                title: format!("{title}: path in {na}-{nb}"),
                x_label: na,
                y_label: nb,
                equal_aspect: true,
                ..Panel::default()
            };
            if k == 0 {
                scene_into(&mut p, scene);
            }
            for t in traces {
                let curves: Vec<(Vec<f64>, Vec<f64>)> = t
                    .trajs
                    .iter()
                    .map(|x| (column(x, dofs, a), column(x, dofs, b)))
                    .collect();
                p.series.push(
                    Series::many(&t.label, &curves, t.color, super::Style::Line { width: 1 })
                        .with_alpha(t.alpha),
                );
            }
            for d in dists {
                let (xs, ys) = (column(&d.mean, dofs, a), column(&d.mean, dofs, b));
                let (sx, sy) = (column(&d.sd, dofs, a), column(&d.sd, dofs, b));
                p.bands.push(
                    Band::tube("", &xs, &ys, &sx, &sy, 2.0, d.color).with_alpha(d.band_alpha),
                );
                p.series.push(d.mean_series(&d.label, &xs, &ys));
            }
            if let Some(d) = dists.first() {
                let (xs, ys) = (column(&d.mean, dofs, a), column(&d.mean, dofs, b));
                if let (Some(x0), Some(y0)) = (xs.first(), ys.first()) {
                    p.markers
                        .push(Marker::circle(*x0, *y0, "start", Rgb::BLACK));
                }
            }
            p
        })
        .collect()
}

/// Draws a scene into a panel.
pub fn scene_into(p: &mut Panel, scene: &Scene) {
    for r in &scene.rects {
        p.rects
            .push(super::Rect::new(r[0], r[1], r[2], r[3], Rgb::DARK_GRAY));
    }
    if let Some(r) = p.rects.first_mut() {
        r.label = "wall".into();
    }
    for (i, (c, radius, name)) in scene.obstacles.iter().enumerate() {
        let (xs, ys): (Vec<f64>, Vec<f64>) = (0..48)
            .map(|k| {
                let a = k as f64 / 48.0 * std::f64::consts::TAU;
                (c[0] + radius * a.cos(), c[1] + radius * a.sin())
            })
            .unzip();
        let label = if i == 0 {
            "obstacle and its clearance"
        } else {
            ""
        };
        p.bands
            .push(Band::polygon(label, &xs, &ys, Rgb::DARK_GRAY).with_alpha(0.3));
        p.markers
            .push(Marker::cross(c[0], c[1], name, Rgb::DARK_GRAY));
    }
    for (c, name, color) in &scene.points {
        p.markers.push(Marker::cross(c[0], c[1], name, *color));
    }
}

/// Panels of every DoF over `xs` (phase or time): the ±2σ band and mean of
/// every distribution and the traces.
#[allow(clippy::too_many_arguments)]
pub fn dof_panels(
    names: &[String],
    dofs: usize,
    pose: bool,
    xs: &[f64],
    x_label: &str,
    dists: &[Dist],
    traces: &[Traces],
    title: &str,
) -> Vec<Panel> {
    (0..dofs)
        .map(|d| {
            let label = dof_label(names, d, pose);
            let short = names.get(d).cloned().unwrap_or_else(|| format!("x{d}"));
            let mut p = Panel {
                title: format!("{title}: {short}"),
                x_label: x_label.into(),
                y_label: label,
                ..Panel::default()
            };
            for t in traces {
                let curves: Vec<(Vec<f64>, Vec<f64>)> = t
                    .trajs
                    .iter()
                    .map(|x| {
                        let c = column(x, dofs, d);
                        let n = c.len();
                        let x = if n == xs.len() {
                            xs.to_vec()
                        } else {
                            phases(n)
                        };
                        (x, c)
                    })
                    .collect();
                p.series.push(
                    Series::many(&t.label, &curves, t.color, super::Style::Line { width: 1 })
                        .with_alpha(t.alpha),
                );
            }
            for dist in dists {
                let m = column(&dist.mean, dofs, d);
                let s = column(&dist.sd, dofs, d);
                let lo: Vec<f64> = m.iter().zip(&s).map(|(m, s)| m - 2.0 * s).collect();
                let hi: Vec<f64> = m.iter().zip(&s).map(|(m, s)| m + 2.0 * s).collect();
                p.bands.push(
                    Band::curve(&dist.band_label, xs, &lo, &hi, dist.color)
                        .with_alpha(dist.band_alpha),
                );
                p.series.push(dist.mean_series(&dist.label, xs, &m));
            }
            p
        })
        .collect()
}

/// A file's name for titles (its last path component).
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// "`a`" or "`a` (left) and `b` (right)".
pub fn names_title(names: &[String]) -> String {
    match names {
        [a, b] => format!("{a} (left) and {b} (right)"),
        _ => names.join(", "),
    }
}
