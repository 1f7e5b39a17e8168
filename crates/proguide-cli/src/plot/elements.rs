//! What a figure is made of: colors, series, bands (tubes), rectangles, markers, reference lines, bars and panels.

use super::*;

/// An opaque RGB color.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// Blue (matplotlib "tab:blue").
    pub const BLUE: Rgb = Rgb(31, 119, 180);
    /// Orange ("tab:orange").
    pub const ORANGE: Rgb = Rgb(255, 127, 14);
    /// Green ("tab:green").
    pub const GREEN: Rgb = Rgb(44, 160, 44);
    /// Red ("tab:red").
    pub const RED: Rgb = Rgb(214, 39, 40);
    /// Purple ("tab:purple").
    pub const PURPLE: Rgb = Rgb(148, 103, 189);
    /// Brown ("tab:brown").
    pub const BROWN: Rgb = Rgb(140, 86, 75);
    /// Gray ("tab:gray").
    pub const GRAY: Rgb = Rgb(127, 127, 127);
    /// Dark gray, for walls and obstacles.
    pub const DARK_GRAY: Rgb = Rgb(80, 80, 80);
    /// Black.
    pub const BLACK: Rgb = Rgb(0, 0, 0);

    /// The `i`-th color of a 10-color categorical palette (cycles).
    pub fn palette(i: usize) -> Rgb {
        const P: [Rgb; 10] = [
            Rgb::BLUE,
            Rgb::ORANGE,
            Rgb::GREEN,
            Rgb::RED,
            Rgb::PURPLE,
            Rgb::BROWN,
            Rgb(227, 119, 194),
            Rgb::GRAY,
            Rgb(188, 189, 34),
            Rgb(23, 190, 207),
        ];
        P[i % P.len()]
    }

    pub(crate) fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }

    pub(crate) fn with_alpha(self, alpha: f64) -> RGBAColor {
        self.rgb().mix(alpha.clamp(0.0, 1.0))
    }
}

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// A solid polyline of the given width in pixels.
    Line {
        /// Stroke width in pixels.
        width: u32,
    },
    /// A dashed polyline of the given width in pixels.
    Dashed {
        /// Stroke width in pixels.
        width: u32,
    },
    /// Filled circles of the given radius in pixels (a scatter plot).
    Points {
        /// Radius in pixels.
        size: u32,
    },
}

/// A sequence of points drawn as a line, dashed line or scatter.
///
/// `xs` and `ys` are paired up to the shorter length. A point with a
/// non-finite coordinate is skipped and breaks a line into separate pieces.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; empty means no legend entry.
    pub label: String,
    /// X coordinates.
    pub xs: Vec<f64>,
    /// Y coordinates.
    pub ys: Vec<f64>,
    /// Color.
    pub color: Rgb,
    /// Opacity in `[0, 1]` (1 = opaque); use e.g. 0.2 for many thin samples.
    pub alpha: f64,
    /// Line, dashed line or points.
    pub style: Style,
}

impl Series {
    /// A solid line of `width` pixels.
    pub fn line(label: &str, xs: &[f64], ys: &[f64], color: Rgb, width: u32) -> Series {
        Series {
            label: label.to_string(),
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            color,
            alpha: 1.0,
            style: Style::Line { width },
        }
    }

    /// A dashed line of `width` pixels.
    pub fn dashed(label: &str, xs: &[f64], ys: &[f64], color: Rgb, width: u32) -> Series {
        Series {
            style: Style::Dashed { width },
            ..Series::line(label, xs, ys, color, width)
        }
    }

    /// A scatter of filled circles of radius `size` pixels.
    pub fn points(label: &str, xs: &[f64], ys: &[f64], color: Rgb, size: u32) -> Series {
        Series {
            style: Style::Points { size },
            ..Series::line(label, xs, ys, color, 1)
        }
    }

    /// Many polylines (e.g. sampled trajectories) as one series with one
    /// legend entry: the pieces are joined with a NaN separator.
    pub fn many(label: &str, curves: &[(Vec<f64>, Vec<f64>)], color: Rgb, style: Style) -> Series {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for (i, (cx, cy)) in curves.iter().enumerate() {
            if i > 0 {
                xs.push(f64::NAN);
                ys.push(f64::NAN);
            }
            let n = cx.len().min(cy.len());
            xs.extend_from_slice(&cx[..n]);
            ys.extend_from_slice(&cy[..n]);
        }
        Series {
            label: label.to_string(),
            xs,
            ys,
            color,
            alpha: 1.0,
            style,
        }
    }

    /// Returns the series with opacity `alpha`.
    pub fn with_alpha(mut self, alpha: f64) -> Series {
        self.alpha = alpha;
        self
    }
}

/// The geometry of a [`Band`].
#[derive(Clone, Debug, PartialEq)]
pub enum BandShape {
    /// The region between `lo` and `hi` over `xs` (a curve's confidence band).
    /// Points where any of the three values is non-finite split the band.
    Curve {
        /// X coordinates.
        xs: Vec<f64>,
        /// Lower bound at each x.
        lo: Vec<f64>,
        /// Upper bound at each x.
        hi: Vec<f64>,
    },
    /// The region swept between two polylines with corresponding points
    /// (a trajectory tube): the union of the quadrilaterals
    /// `upper[i], upper[i+1], lower[i+1], lower[i]`, so a tube that folds
    /// over itself at a sharp turn is still filled everywhere.
    Strip {
        /// One side's points.
        upper: Vec<(f64, f64)>,
        /// The other side's points (paired with `upper` by index).
        lower: Vec<(f64, f64)>,
    },
    /// A closed polygon (vertices in order; non-finite vertices are dropped).
    Polygon {
        /// X coordinates of the vertices.
        xs: Vec<f64>,
        /// Y coordinates of the vertices.
        ys: Vec<f64>,
    },
}

/// A filled, semi-transparent region: a ±2σ tube or a lo/hi band.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Legend text; empty means no legend entry.
    pub label: String,
    /// The region.
    pub shape: BandShape,
    /// Fill color.
    pub color: Rgb,
    /// Fill opacity in `[0, 1]`.
    pub alpha: f64,
}

impl Band {
    /// Default fill opacity of the constructors.
    pub const ALPHA: f64 = 0.25;

    /// The band between `lo` and `hi` over `xs`.
    pub fn curve(label: &str, xs: &[f64], lo: &[f64], hi: &[f64], color: Rgb) -> Band {
        Band {
            label: label.to_string(),
            shape: BandShape::Curve {
                xs: xs.to_vec(),
                lo: lo.to_vec(),
                hi: hi.to_vec(),
            },
            color,
            alpha: Band::ALPHA,
        }
    }

    /// Returns the band with fill opacity `alpha`.
    pub fn with_alpha(mut self, alpha: f64) -> Band {
        self.alpha = alpha;
        self
    }

    /// A closed polygon.
    pub fn polygon(label: &str, xs: &[f64], ys: &[f64], color: Rgb) -> Band {
        Band {
            label: label.to_string(),
            shape: BandShape::Polygon {
                xs: xs.to_vec(),
                ys: ys.to_vec(),
            },
            color,
            alpha: Band::ALPHA,
        }
    }

    /// The tube `mean ± k·σ_n` around a 2-D mean trajectory `(xs, ys)`, where
    /// `σ_n` is the standard deviation along the trajectory's normal computed
    /// from per-axis standard deviations (`sd_x`, `sd_y`, cross-covariance
    /// ignored): `σ_n² = n_x² sd_x² + n_y² sd_y²`. Use `k = 2` for ±2σ.
    #[allow(clippy::too_many_arguments)]
    pub fn tube(
        label: &str,
        xs: &[f64],
        ys: &[f64],
        sd_x: &[f64],
        sd_y: &[f64],
        k: f64,
        color: Rgb,
    ) -> Band {
        let pts = finite_pairs(xs, ys);
        let normals = normals(&pts);
        let sd_n: Vec<f64> = xs
            .iter()
            .zip(ys)
            .zip(sd_x.iter().zip(sd_y))
            .filter(|((x, y), _)| x.is_finite() && y.is_finite())
            .zip(&normals)
            .map(|((_, (sx, sy)), (nx, ny))| (nx * nx * sx * sx + ny * ny * sy * sy).sqrt())
            .collect();
        tube_polygon(label, &pts, &normals, &sd_n, k, color)
    }

    /// The tube `mean ± k·sd_normal[t]` around a 2-D mean trajectory, with
    /// the standard deviation along the normal given directly.
    pub fn tube_normal(
        label: &str,
        xs: &[f64],
        ys: &[f64],
        sd_normal: &[f64],
        k: f64,
        color: Rgb,
    ) -> Band {
        let pts = finite_pairs(xs, ys);
        let normals = normals(&pts);
        let sd_n: Vec<f64> = xs
            .iter()
            .zip(ys)
            .zip(sd_normal)
            .filter(|((x, y), _)| x.is_finite() && y.is_finite())
            .map(|(_, s)| *s)
            .collect();
        tube_polygon(label, &pts, &normals, &sd_n, k, color)
    }
}

pub(crate) fn finite_pairs(xs: &[f64], ys: &[f64]) -> Vec<(f64, f64)> {
    xs.iter()
        .zip(ys)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect()
}

/// Unit normals of a polyline (central differences, one-sided at the ends).
pub(crate) fn normals(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let n = pts.len();
    let mut out = Vec::with_capacity(n);
    let mut last = (0.0, 1.0);
    for i in 0..n {
        let a = pts[i.saturating_sub(1)];
        let b = pts[(i + 1).min(n - 1)];
        let (tx, ty) = (b.0 - a.0, b.1 - a.1);
        let len = (tx * tx + ty * ty).sqrt();
        if len > 0.0 && len.is_finite() {
            last = (-ty / len, tx / len);
        }
        out.push(last);
    }
    out
}

pub(crate) fn tube_polygon(
    label: &str,
    pts: &[(f64, f64)],
    normals: &[(f64, f64)],
    sd_n: &[f64],
    k: f64,
    color: Rgb,
) -> Band {
    let n = pts.len().min(sd_n.len());
    let mut upper = Vec::with_capacity(n);
    let mut lower = Vec::with_capacity(n);
    let off = |i: usize| {
        let s = if sd_n[i].is_finite() {
            k * sd_n[i]
        } else {
            0.0
        };
        (normals[i].0 * s, normals[i].1 * s)
    };
    for (i, p) in pts.iter().enumerate().take(n) {
        let (dx, dy) = off(i);
        upper.push((p.0 + dx, p.1 + dy));
        lower.push((p.0 - dx, p.1 - dy));
    }
    Band {
        label: label.to_string(),
        shape: BandShape::Strip { upper, lower },
        color,
        alpha: Band::ALPHA,
    }
}

/// A filled axis-aligned rectangle in data coordinates (e.g. a wall).
#[derive(Clone, Debug, PartialEq)]
pub struct Rect {
    /// One corner's x.
    pub x0: f64,
    /// One corner's y.
    pub y0: f64,
    /// The opposite corner's x.
    pub x1: f64,
    /// The opposite corner's y.
    pub y1: f64,
    /// Fill color (opaque).
    pub color: Rgb,
    /// Legend text; empty means no legend entry.
    pub label: String,
}

impl Rect {
    /// A rectangle without a legend entry.
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64, color: Rgb) -> Rect {
        Rect {
            x0,
            y0,
            x1,
            y1,
            color,
            label: String::new(),
        }
    }
}

/// Shape of a [`Marker`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerShape {
    /// A diagonal cross (×).
    Cross,
    /// A filled circle.
    Circle,
    /// An unfilled circle (ring).
    Ring,
    /// A filled square.
    Square,
}

/// A single labelled point (start, goal, window center, ...). The label is
/// written next to the marker, not in the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// X coordinate.
    pub x: f64,
    /// Y coordinate.
    pub y: f64,
    /// Text next to the marker; may be empty.
    pub label: String,
    /// Shape.
    pub shape: MarkerShape,
    /// Color.
    pub color: Rgb,
    /// Half-size (radius) in pixels.
    pub size: u32,
}

impl Marker {
    /// A cross marker of half-size 7 px.
    pub fn cross(x: f64, y: f64, label: &str, color: Rgb) -> Marker {
        Marker {
            x,
            y,
            label: label.to_string(),
            shape: MarkerShape::Cross,
            color,
            size: 7,
        }
    }

    /// A filled circle marker of radius 6 px.
    pub fn circle(x: f64, y: f64, label: &str, color: Rgb) -> Marker {
        Marker {
            shape: MarkerShape::Circle,
            size: 6,
            ..Marker::cross(x, y, label, color)
        }
    }
}

/// Orientation of a [`RefLine`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// A vertical line `x = value`.
    Vertical,
    /// A horizontal line `y = value`.
    Horizontal,
}

/// A dashed reference line spanning the whole panel (e.g. `w1 = 2`).
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    /// Vertical (`x = value`) or horizontal (`y = value`).
    pub orientation: Orientation,
    /// Position on the corresponding axis.
    pub value: f64,
    /// Legend text; empty means no legend entry.
    pub label: String,
    /// Color.
    pub color: Rgb,
}

impl RefLine {
    /// The vertical line `x = value`.
    pub fn vertical(value: f64, label: &str, color: Rgb) -> RefLine {
        RefLine {
            orientation: Orientation::Vertical,
            value,
            label: label.to_string(),
            color,
        }
    }

    /// The horizontal line `y = value`.
    pub fn horizontal(value: f64, label: &str, color: Rgb) -> RefLine {
        RefLine {
            orientation: Orientation::Horizontal,
            ..RefLine::vertical(value, label, color)
        }
    }
}

/// One group of a grouped bar chart: one value per category (e.g. the
/// relevance of every weight for one objective).
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    /// Legend text; empty means no legend entry.
    pub label: String,
    /// One value per category; missing or non-finite values draw no bar.
    pub values: Vec<f64>,
    /// Fill color.
    pub color: Rgb,
}

/// A grouped bar chart: for every category, one bar per group side by side.
/// Category `i` sits at x = `i`; the x axis shows the category names.
#[derive(Clone, Debug, PartialEq)]
pub struct Bars {
    /// Category names (x tick labels), e.g. `"0"`, `"1"`, ... for weights.
    pub categories: Vec<String>,
    /// The groups (e.g. one per objective).
    pub groups: Vec<BarGroup>,
}

/// Corner of the legend box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegendPos {
    /// Upper left corner.
    UpperLeft,
    /// Upper right corner.
    UpperRight,
    /// Lower left corner.
    LowerLeft,
    /// Lower right corner.
    LowerRight,
}

/// One plot in a figure.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Panel title (empty: none).
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Fixed x range; `None`: the data's range with a 5 % margin. A reversed
    /// range is swapped, an empty one widened.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None`: the data's range with a 5 % margin.
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (the ranges are widened to achieve it), for
    /// 2-D trajectories.
    pub equal_aspect: bool,
    /// Lines, dashed lines and scatters (drawn over bands, rects and bars).
    pub series: Vec<Series>,
    /// Filled semi-transparent regions (drawn over rects).
    pub bands: Vec<Band>,
    /// Filled rectangles (drawn first, over the grid).
    pub rects: Vec<Rect>,
    /// Labelled markers (drawn last).
    pub markers: Vec<Marker>,
    /// Reference lines spanning the panel.
    pub ref_lines: Vec<RefLine>,
    /// A grouped bar chart (the x axis then shows its categories).
    pub bars: Option<Bars>,
    /// Names of the rows of a categorical y axis (row `i` at y = `i`, e.g.
    /// the objectives of a heat map); empty: a numeric y axis.
    pub y_categories: Vec<String>,
    /// Legend position; `None` hides it. Drawn only if something has a label.
    pub legend: Option<LegendPos>,
}

impl Panel {
    /// The corner whose legend-sized box (`width` x `height`, fractions of
    /// the fixed ranges) covers the least of the drawing: the box is split
    /// into 12 x 6 cells and the cells that a series point, a band vertex or
    /// a marker (with the cell to its right, for its label) falls in are
    /// counted, so a dense line counts by the area it crosses. Ties keep the
    /// order upper right, upper left, lower right, lower left. Without fixed
    /// ranges: the current position (or upper right).
    pub fn emptiest_legend_corner(&self, width: f64, height: f64) -> LegendPos {
        const NX: usize = 12;
        const NY: usize = 6;
        let current = self.legend.unwrap_or(LegendPos::UpperRight);
        let (Some((x0, x1)), Some((y0, y1))) = (self.x_range, self.y_range) else {
            return current;
        };
        let (w, h) = ((x1 - x0) * width, (y1 - y0) * height);
        let mut points: Vec<(f64, f64)> = Vec::new();
        for s in &self.series {
            points.extend(s.xs.iter().copied().zip(s.ys.iter().copied()));
        }
        for b in &self.bands {
            match &b.shape {
                BandShape::Curve { xs, lo, hi } => {
                    points.extend(xs.iter().copied().zip(lo.iter().copied()));
                    points.extend(xs.iter().copied().zip(hi.iter().copied()));
                }
                BandShape::Strip { upper, lower } => {
                    points.extend(upper.iter().chain(lower).copied());
                }
                BandShape::Polygon { xs, ys } => {
                    points.extend(xs.iter().copied().zip(ys.iter().copied()));
                }
            }
        }
        for m in &self.markers {
            points.push((m.x, m.y));
            points.push((m.x + w / NX as f64, m.y));
        }
        let boxes = [
            (LegendPos::UpperRight, x1 - w, y1 - h),
            (LegendPos::UpperLeft, x0, y1 - h),
            (LegendPos::LowerRight, x1 - w, y0),
            (LegendPos::LowerLeft, x0, y0),
        ];
        let mut best = (current, usize::MAX);
        for (pos, bx, by) in boxes {
            let mut hit = [[false; NX]; NY];
            for &(x, y) in &points {
                let (u, v) = ((x - bx) / w, (y - by) / h);
                if (0.0..1.0).contains(&u) && (0.0..1.0).contains(&v) {
                    hit[(v * NY as f64) as usize][(u * NX as f64) as usize] = true;
                }
            }
            let cost = hit.iter().flatten().filter(|&&c| c).count();
            if cost < best.1 {
                best = (pos, cost);
            }
        }
        best.0
    }
}

impl Default for Panel {
    fn default() -> Panel {
        Panel {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            x_range: None,
            y_range: None,
            equal_aspect: false,
            series: Vec::new(),
            bands: Vec::new(),
            rects: Vec::new(),
            markers: Vec::new(),
            ref_lines: Vec::new(),
            bars: None,
            y_categories: Vec::new(),
            legend: Some(LegendPos::UpperRight),
        }
    }
}
