//! Plotting: a small data-in, PNG-out layer over `plotters`.
//!
//! The API takes plain slices and vectors, never the library's types, so the
//! commands that reproduce the paper's figures only convert their data into
//! [`Panel`]s and call [`render_png`]. A figure is a grid of panels (rows x
//! cols) with an optional figure title; each panel is a cartesian plot that can
//! hold, drawn in this order: filled rectangles (walls), filled bands (±2σ
//! tubes of trajectory distributions, lo/hi bands of curves), a grouped bar
//! chart, line/point/dashed series, reference lines and labelled markers, and
//! a legend.
//!
//! Text uses the embedded DejaVu Sans font (registered once, never a system
//! font). Non-finite values (NaN, ±inf) are skipped everywhere; a NaN inside a
//! series breaks the polyline, which is also how many sample trajectories can
//! share one [`Series`] (see [`Series::many`]).

// Not every item is used by every command build; keep the API whole.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{bail, Context};
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Font family name under which the embedded DejaVu Sans is registered.
const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

/// Registers the embedded DejaVu Sans font with plotters (idempotent).
fn ensure_font() {
    FONT_ONCE.call_once(|| {
        // The embedded font is a valid TrueType file; failure would be a
        // packaging bug, and text would then fail loudly when drawn.
        let _ = plotters::style::register_font(
            FONT,
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

use text_fix::TextFix;

/// Correct text drawing for bitmap backends (kept apart: `BackendStyle`'s
/// methods would clash with `Color`'s in the rest of the module).
mod text_fix {
    use plotters::prelude::DrawingBackend;
    use plotters_backend::{
        BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
    };

    /// The embedded font, parsed once, for [`TextFix`].
    fn glyph_font() -> &'static ab_glyph::FontRef<'static> {
        static F: std::sync::OnceLock<ab_glyph::FontRef<'static>> = std::sync::OnceLock::new();
        F.get_or_init(|| {
            ab_glyph::FontRef::try_from_slice(dejavu::sans::regular())
                .expect("the embedded DejaVu Sans font parses")
        })
    }

    /// A bitmap backend wrapper that draws text itself: plotters 0.3.7's
    /// `ab_glyph` text drawing ignores each glyph's left side bearing, which
    /// makes letters like "l" and "i" look badly spaced. Layout (text extents)
    /// stays plotters' own estimate so that its label placement is unchanged.
    pub(super) struct TextFix<DB: DrawingBackend> {
        pub(super) inner: DB,
    }

    impl<DB: DrawingBackend> DrawingBackend for TextFix<DB> {
        type ErrorType = DB::ErrorType;

        fn get_size(&self) -> (u32, u32) {
            self.inner.get_size()
        }
        fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.ensure_prepared()
        }
        fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.present()
        }
        fn draw_pixel(
            &mut self,
            point: BackendCoord,
            color: BackendColor,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_pixel(point, color)
        }
        fn draw_line<S: BackendStyle>(
            &mut self,
            from: BackendCoord,
            to: BackendCoord,
            style: &S,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_line(from, to, style)
        }
        fn draw_rect<S: BackendStyle>(
            &mut self,
            upper_left: BackendCoord,
            bottom_right: BackendCoord,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_rect(upper_left, bottom_right, style, fill)
        }
        fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            path: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_path(path, style)
        }
        fn draw_circle<S: BackendStyle>(
            &mut self,
            center: BackendCoord,
            radius: u32,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.draw_circle(center, radius, style, fill)
        }
        fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            vert: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.fill_polygon(vert, style)
        }
        fn blit_bitmap(
            &mut self,
            pos: BackendCoord,
            size: (u32, u32),
            src: &[u8],
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            self.inner.blit_bitmap(pos, size, src)
        }
        fn estimate_text_size<TStyle: BackendTextStyle>(
            &self,
            text: &str,
            style: &TStyle,
        ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
            self.inner.estimate_text_size(text, style)
        }

        fn draw_text<TStyle: BackendTextStyle>(
            &mut self,
            text: &str,
            style: &TStyle,
            pos: BackendCoord,
        ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
            use ab_glyph::{Font, ScaleFont};
            let color = style.color();
            if color.alpha == 0.0 || text.is_empty() {
                return Ok(());
            }
            let ((min_x, min_y), (max_x, max_y)) = style
                .layout_box(text)
                .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
            let (width, height) = (max_x - min_x, max_y - min_y);
            let dx = match style.anchor().h_pos {
                plotters_backend::text_anchor::HPos::Left => 0,
                plotters_backend::text_anchor::HPos::Right => -width,
                plotters_backend::text_anchor::HPos::Center => -width / 2,
            };
            let dy = match style.anchor().v_pos {
                plotters_backend::text_anchor::VPos::Top => 0,
                plotters_backend::text_anchor::VPos::Center => -height / 2,
                plotters_backend::text_anchor::VPos::Bottom => -height,
            };
            let trans = style.transform();
            let (w, h) = self.get_size();
            let font = glyph_font().as_scaled(style.size() as f32);
            // Center the font's line box (ascent..descent) in the layout box.
            let baseline = height as f32 / 2.0 + (font.ascent() + font.descent()) / 2.0;
            let mut pen = 0.0f32;
            let mut prev: Option<ab_glyph::GlyphId> = None;
            let mut pixels: Vec<(i32, i32, f32)> = Vec::new();
            for c in text.chars() {
                let id = font.glyph_id(c);
                if let Some(p) = prev {
                    pen += font.kern(p, id);
                }
                let glyph =
                    id.with_scale_and_position(font.scale(), ab_glyph::point(pen, baseline));
                if let Some(outline) = font.outline_glyph(glyph) {
                    let b = outline.px_bounds();
                    outline.draw(|x, y, cov| {
                        pixels.push((b.min.x as i32 + x as i32, b.min.y as i32 + y as i32, cov));
                    });
                }
                pen += font.h_advance(id);
                prev = Some(id);
            }
            for (x, y, cov) in pixels {
                if cov <= 0.0 {
                    continue;
                }
                let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                    let c = BackendColor {
                        alpha: color.alpha * cov.min(1.0) as f64,
                        rgb: color.rgb,
                    };
                    self.inner.draw_pixel((x, y), c)?;
                }
            }
            Ok(())
        }
    }
}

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

    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }

    fn with_alpha(self, alpha: f64) -> RGBAColor {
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

fn finite_pairs(xs: &[f64], ys: &[f64]) -> Vec<(f64, f64)> {
    xs.iter()
        .zip(ys)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect()
}

/// Unit normals of a polyline (central differences, one-sided at the ends).
fn normals(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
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

fn tube_polygon(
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
    /// Legend position; `None` hides it. Drawn only if something has a label.
    pub legend: Option<LegendPos>,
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
            legend: Some(LegendPos::UpperRight),
        }
    }
}

/// Renders `panels` in a grid of `cols` columns (rows as needed), each panel
/// `panel_px` = (width, height) pixels, under the figure title `title` (empty:
/// none), to the PNG file `path`. The file is written atomically (a temporary
/// `.<stem>.tmp.png` in the same folder, then renamed); missing parent folders
/// are created.
pub fn render_png(
    path: &Path,
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
) -> anyhow::Result<()> {
    let (w, h) = figure_size(panels.len(), cols, panel_px, title)?;
    let tmp = temp_path(path, "png")?;
    let result = (|| -> anyhow::Result<()> {
        let root = TextFix {
            inner: BitMapBackend::new(&tmp, (w, h)),
        }
        .into_drawing_area();
        draw_figure(&root, title, panels, cols, panel_px, true).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
        Ok(())
    })();
    finish_atomic(result, &tmp, path)
}

/// Like [`render_png`] but writes an SVG file (text as SVG text elements).
pub fn render_svg(
    path: &Path,
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
) -> anyhow::Result<()> {
    let (w, h) = figure_size(panels.len(), cols, panel_px, title)?;
    let tmp = temp_path(path, "svg")?;
    let result = (|| -> anyhow::Result<()> {
        let root = SVGBackend::new(&tmp, (w, h)).into_drawing_area();
        draw_figure(&root, title, panels, cols, panel_px, false).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
        Ok(())
    })();
    finish_atomic(result, &tmp, path)
}

/// Renders like [`render_png`] into memory: returns the RGB8 pixels (row
/// major, 3 bytes per pixel) and the image size (width, height).
pub fn render_rgb(
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
) -> anyhow::Result<(Vec<u8>, (u32, u32))> {
    let (w, h) = figure_size(panels.len(), cols, panel_px, title)?;
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = TextFix {
            inner: BitMapBackend::with_buffer(&mut buf, (w, h)),
        }
        .into_drawing_area();
        draw_figure(&root, title, panels, cols, panel_px, true).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok((buf, (w, h)))
}

fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing the plot failed: {e}")
}

fn figure_size(
    n: usize,
    cols: usize,
    (pw, ph): (u32, u32),
    title: &str,
) -> anyhow::Result<(u32, u32)> {
    if n == 0 {
        bail!("a figure needs at least one panel");
    }
    if cols == 0 {
        bail!("a figure needs at least one column");
    }
    if pw < 100 || ph < 100 || pw > 10_000 || ph > 10_000 {
        bail!("panel size {pw}x{ph} px is outside 100..=10000 px");
    }
    let cols = cols.min(n);
    let rows = n.div_ceil(cols);
    let w = pw as u64 * cols as u64;
    let th = if title.is_empty() {
        0
    } else {
        title_height(ph)
    };
    let h = ph as u64 * rows as u64 + th as u64;
    if w > 30_000 || h > 30_000 {
        bail!("figure size {w}x{h} px is too large");
    }
    Ok((w as u32, h as u32))
}

fn temp_path(path: &Path, ext: &str) -> anyhow::Result<PathBuf> {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty())
        .with_context(|| format!("plot path {} has no file name", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating folder {}", dir.display()))?;
    Ok(dir.join(format!(".{stem}.tmp.{ext}")))
}

fn finish_atomic(result: anyhow::Result<()>, tmp: &Path, path: &Path) -> anyhow::Result<()> {
    match result {
        Ok(()) => {
            std::fs::rename(tmp, path).with_context(|| format!("writing plot {}", path.display()))
        }
        Err(e) => {
            let _ = std::fs::remove_file(tmp);
            Err(e.context(format!("writing plot {}", path.display())))
        }
    }
}

/// Font sizes in pixels, scaled with the panel height (>= 14 px for ticks).
struct Fonts {
    tick: u32,
    axis: u32,
    panel_title: u32,
    fig_title: u32,
    legend: u32,
}

impl Fonts {
    fn for_panel(ph: u32) -> Fonts {
        let s = (ph as f64 / 450.0).clamp(0.8, 3.0);
        let px = |base: f64, min: u32| ((base * s).round() as u32).max(min);
        Fonts {
            tick: px(15.0, 14),
            axis: px(17.0, 15),
            panel_title: px(19.0, 16),
            fig_title: px(24.0, 18),
            legend: px(15.0, 14),
        }
    }
}

fn title_height(ph: u32) -> u32 {
    Fonts::for_panel(ph).fig_title * 2
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
    raster: bool,
) -> DrawResult<DB> {
    ensure_font();
    let fonts = Fonts::for_panel(panel_px.1);
    root.fill(&WHITE)?;
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols);
    let (_, h) = root.dim_in_pixel();
    let th = h.saturating_sub(panel_px.1 * rows as u32) as i32;
    let (head, body) = if th > 0 {
        root.split_vertically(th)
    } else {
        (root.clone(), root.clone())
    };
    if !title.is_empty() && th > 0 {
        let style = TextStyle::from((FONT, fonts.fig_title).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        let (w, _) = head.dim_in_pixel();
        head.draw_text(title, &style, (w as i32 / 2, th / 2))?;
    }
    let areas = body.split_evenly((rows, cols));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, panel, &fonts, raster)?;
    }
    Ok(())
}

/// Extent of finite values.
#[derive(Clone, Copy)]
struct Extent {
    lo: f64,
    hi: f64,
}

impl Extent {
    fn new() -> Extent {
        Extent {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }
    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }
    fn is_empty(&self) -> bool {
        self.lo > self.hi
    }
    /// The range with a 5 % margin on both sides (or fixed-up user range).
    fn padded(self) -> (f64, f64) {
        if self.is_empty() {
            return (0.0, 1.0);
        }
        let span = self.hi - self.lo;
        if span <= 0.0 || !span.is_finite() {
            let d = (self.lo.abs() * 0.05).max(0.5);
            return (self.lo - d, self.hi + d);
        }
        (self.lo - 0.05 * span, self.hi + 0.05 * span)
    }
}

/// Makes a user-given range usable: finite, ordered, non-empty.
fn fix_range((a, b): (f64, f64)) -> Option<(f64, f64)> {
    if !a.is_finite() || !b.is_finite() {
        return None;
    }
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    if hi - lo <= 0.0 {
        let d = (lo.abs() * 0.05).max(0.5);
        return Some((lo - d, hi + d));
    }
    Some((lo, hi))
}

fn data_extents(panel: &Panel) -> (Extent, Extent) {
    let mut ex = Extent::new();
    let mut ey = Extent::new();
    for s in &panel.series {
        for (x, y) in s.xs.iter().zip(&s.ys) {
            if x.is_finite() && y.is_finite() {
                ex.add(*x);
                ey.add(*y);
            }
        }
    }
    for b in &panel.bands {
        match &b.shape {
            BandShape::Curve { xs, lo, hi } => {
                for ((x, l), h) in xs.iter().zip(lo).zip(hi) {
                    if x.is_finite() && l.is_finite() && h.is_finite() {
                        ex.add(*x);
                        ey.add(*l);
                        ey.add(*h);
                    }
                }
            }
            BandShape::Polygon { xs, ys } => {
                for (x, y) in xs.iter().zip(ys) {
                    if x.is_finite() && y.is_finite() {
                        ex.add(*x);
                        ey.add(*y);
                    }
                }
            }
            BandShape::Strip { upper, lower } => {
                for (x, y) in upper.iter().chain(lower) {
                    if x.is_finite() && y.is_finite() {
                        ex.add(*x);
                        ey.add(*y);
                    }
                }
            }
        }
    }
    for r in &panel.rects {
        if [r.x0, r.y0, r.x1, r.y1].iter().all(|v| v.is_finite()) {
            ex.add(r.x0);
            ex.add(r.x1);
            ey.add(r.y0);
            ey.add(r.y1);
        }
    }
    for m in &panel.markers {
        if m.x.is_finite() && m.y.is_finite() {
            ex.add(m.x);
            ey.add(m.y);
        }
    }
    for l in &panel.ref_lines {
        match l.orientation {
            Orientation::Vertical => ex.add(l.value),
            Orientation::Horizontal => ey.add(l.value),
        }
    }
    (ex, ey)
}

/// "Nice" tick positions in `[lo, hi]`, at most about `max_ticks`, and the
/// number of decimals to print them with.
fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> (Vec<f64>, usize) {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return (vec![lo], 2);
    }
    let raw = span / max_ticks.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let mut step = mag * 10.0;
    let mut frac_digit = 0;
    for (m, extra) in [(1.0, 0), (2.0, 0), (2.5, 1), (5.0, 0), (10.0, 0)] {
        if m * mag >= raw {
            step = m * mag;
            frac_digit = extra;
            break;
        }
    }
    let decimals = ((-step.log10().floor()).max(0.0) as usize + frac_digit).min(12);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last)
        .take(200)
        .map(|i| {
            let v = i as f64 * step;
            if v.abs() < step * 1e-9 {
                0.0
            } else {
                v
            }
        })
        .collect();
    (ticks, decimals)
}

fn fmt_tick(v: f64, decimals: usize) -> String {
    if v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A linear f64 axis with precomputed tick positions (no minor grid).
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = (value - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        // `as` saturates (NaN -> 0); clamp far-away points so that lines
        // towards them keep their direction without overflowing.
        px.clamp(-1e6, 1e6).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

const MARGIN: u32 = 8;
const MARGIN_RIGHT: u32 = 22;

/// A point in data coordinates.
type Pt = (f64, f64);

/// Fills the union of a strip's quadrilaterals pixel by pixel (each pixel
/// blended once), clipped to the plotting area. Used on bitmap backends,
/// where plotters' polygon fill leaves holes where a polygon overlaps itself.
fn fill_strip<DB: DrawingBackend>(
    chart: &ChartContext<'_, DB, Cartesian2d<Axis, Axis>>,
    upper: &[(f64, f64)],
    lower: &[(f64, f64)],
    color: RGBAColor,
) -> DrawResult<DB> {
    let pa = chart.plotting_area().strip_coord_spec();
    let base = pa.get_base_pixel();
    let (w, h) = pa.dim_in_pixel();
    let (w, h) = (w as usize, h as usize);
    if w == 0 || h == 0 {
        return Ok(());
    }
    let mut mask = vec![false; w * h];
    let to_px = |p: &(f64, f64)| {
        let q = chart.backend_coord(p);
        ((q.0 - base.0) as f64, (q.1 - base.1) as f64)
    };
    let n = upper.len().min(lower.len());
    let mut tri = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| {
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area == 0.0 || !area.is_finite() {
            return;
        }
        let x0 = a.0.min(b.0).min(c.0).floor().max(0.0) as usize;
        let x1 = (a.0.max(b.0).max(c.0).ceil().min(w as f64 - 1.0)).max(0.0) as usize;
        let y0 = a.1.min(b.1).min(c.1).floor().max(0.0) as usize;
        let y1 = (a.1.max(b.1).max(c.1).ceil().min(h as f64 - 1.0)).max(0.0) as usize;
        let edge = |p: (f64, f64), q: (f64, f64), x: f64, y: f64| {
            (q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0)
        };
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let e0 = edge(a, b, px, py) * area.signum();
                let e1 = edge(b, c, px, py) * area.signum();
                let e2 = edge(c, a, px, py) * area.signum();
                if e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 {
                    mask[y * w + x] = true;
                }
            }
        }
    };
    for i in 1..n {
        let (a, b) = (to_px(&upper[i - 1]), to_px(&upper[i]));
        let (c, d) = (to_px(&lower[i]), to_px(&lower[i - 1]));
        tri(a, b, c);
        tri(a, c, d);
        // The other diagonal too, so that a twisted quad is fully covered.
        tri(a, b, d);
        tri(b, c, d);
    }
    for (k, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        pa.draw_pixel(((k % w) as i32, (k / w) as i32), &color)?;
    }
    Ok(())
}

/// The computed geometry of one panel: label areas, ranges and ticks.
struct Layout {
    x_label_area: u32,
    y_label_area: u32,
    xr: (f64, f64),
    yr: (f64, f64),
    xticks: Vec<f64>,
    xdec: usize,
    yticks: Vec<f64>,
    ydec: usize,
}

/// Number of legend entries a panel will draw.
fn legend_entries(panel: &Panel) -> usize {
    let n = panel.series.iter().filter(|s| !s.label.is_empty()).count()
        + panel.bands.iter().filter(|b| !b.label.is_empty()).count()
        + panel.rects.iter().filter(|r| !r.label.is_empty()).count()
        + panel
            .ref_lines
            .iter()
            .filter(|l| !l.label.is_empty())
            .count()
        + panel.bars.as_ref().map_or(0, |b| {
            b.groups.iter().filter(|g| !g.label.is_empty()).count()
        });
    if panel.legend.is_some() {
        n
    } else {
        0
    }
}

/// Computes the layout of `panel` in an area of `(aw, ah)` pixels (below the
/// panel title).
fn layout(panel: &Panel, fonts: &Fonts, (aw, ah): (u32, u32)) -> Layout {
    let x_label_area = fonts.tick
        + 8
        + if panel.x_label.is_empty() {
            0
        } else {
            fonts.axis + 10
        };
    let plot_h = ah.saturating_sub(2 * MARGIN + x_label_area).max(10) as f64;
    let max_yticks = ((plot_h / 55.0) as usize).clamp(2, 10);

    // Ranges.
    let (ex, ey) = data_extents(panel);
    let n_cat = panel.bars.as_ref().map(|b| b.categories.len().max(1));
    let mut xr = match (panel.x_range.and_then(fix_range), n_cat) {
        (Some(r), _) => r,
        (None, Some(n)) => (-0.5, n as f64 - 0.5),
        (None, None) => ex.padded(),
    };
    let mut yr = match panel.y_range.and_then(fix_range) {
        Some(r) => r,
        None => {
            let mut ey = ey;
            if let Some(b) = &panel.bars {
                ey.add(0.0);
                for g in &b.groups {
                    for v in g.values.iter().take(b.categories.len()) {
                        ey.add(*v);
                    }
                }
                // Bars stand on zero: no margin below/above a zero baseline.
                let (lo, mut hi) = ey.padded();
                let lo = if ey.lo == 0.0 { 0.0 } else { lo };
                if ey.hi == 0.0 {
                    hi = 0.0;
                }
                // Headroom so that a legend in an upper corner clears the bars.
                let n = legend_entries(panel);
                let upper = matches!(
                    panel.legend,
                    Some(LegendPos::UpperLeft) | Some(LegendPos::UpperRight)
                );
                if n > 0 && upper && hi > 0.0 {
                    let legend_px = n as f64 * (fonts.legend as f64 * 1.25 + 3.0) + 24.0;
                    let frac = (legend_px / plot_h).min(0.6);
                    hi = lo + (hi - lo) / (1.0 - frac);
                }
                (lo, hi)
            } else {
                ey.padded()
            }
        }
    };
    if yr.1 <= yr.0 {
        yr = (yr.0 - 0.5, yr.0 + 0.5);
    }

    // The y label area fits the widest tick label (estimated before the
    // equal-aspect widening, with slack for one more character).
    let y_area = |yr: (f64, f64)| {
        let (t, d) = nice_ticks(yr.0, yr.1, max_yticks);
        let chars = t
            .iter()
            .map(|v| fmt_tick(*v, d).chars().count())
            .max()
            .unwrap_or(1)
            + 1;
        (chars as f64 * fonts.tick as f64 * 0.6).ceil() as u32
            + 10
            + if panel.y_label.is_empty() {
                0
            } else {
                fonts.axis + 12
            }
    };
    let y_label_area = y_area(yr);
    let plot_w = aw
        .saturating_sub(MARGIN + MARGIN_RIGHT + y_label_area)
        .max(10) as f64;
    if panel.equal_aspect {
        let sx = (xr.1 - xr.0) / plot_w;
        let sy = (yr.1 - yr.0) / plot_h;
        let s = sx.max(sy);
        let cx = 0.5 * (xr.0 + xr.1);
        let cy = 0.5 * (yr.0 + yr.1);
        xr = (cx - 0.5 * s * plot_w, cx + 0.5 * s * plot_w);
        yr = (cy - 0.5 * s * plot_h, cy + 0.5 * s * plot_h);
    }

    // Ticks.
    let (yticks, ydec) = nice_ticks(yr.0, yr.1, max_yticks);
    let (xticks, xdec) = match &panel.bars {
        Some(b) if panel.x_range.is_none() => {
            let longest = b
                .categories
                .iter()
                .map(|c| c.chars().count())
                .max()
                .unwrap_or(1);
            let per = (longest as f64 * fonts.tick as f64 * 0.65 + 12.0).max(1.0);
            let max_labels = ((plot_w / per) as usize).max(1);
            let step = b.categories.len().div_ceil(max_labels).max(1);
            let t = (0..b.categories.len())
                .step_by(step)
                .map(|i| i as f64)
                .collect();
            (t, 0)
        }
        _ => nice_ticks(xr.0, xr.1, ((plot_w / 90.0) as usize).clamp(2, 10)),
    };
    Layout {
        x_label_area,
        y_label_area,
        xr,
        yr,
        xticks,
        xdec,
        yticks,
        ydec,
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    fonts: &Fonts,
    raster: bool,
) -> DrawResult<DB> {
    let area = if panel.title.is_empty() {
        area.clone()
    } else {
        area.titled(
            &panel.title,
            TextStyle::from((FONT, fonts.panel_title).into_font()).color(&BLACK),
        )?
    };
    let Layout {
        x_label_area,
        y_label_area,
        xr,
        yr,
        xticks,
        xdec,
        yticks,
        ydec,
    } = layout(panel, fonts, area.dim_in_pixel());
    let xspec = Axis {
        lo: xr.0,
        hi: xr.1,
        ticks: xticks,
    };
    let yspec = Axis {
        lo: yr.0,
        hi: yr.1,
        ticks: yticks,
    };
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .margin_right(MARGIN_RIGHT)
        .x_label_area_size(x_label_area)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(xspec, yspec)?;

    let categories: Vec<String> = panel
        .bars
        .as_ref()
        .map(|b| b.categories.clone())
        .unwrap_or_default();
    let bar_axis = panel.bars.is_some() && panel.x_range.is_none();
    let x_fmt = move |v: &f64| {
        if bar_axis {
            let i = v.round();
            if i >= 0.0 && (i as usize) < categories.len() {
                return categories[i as usize].clone();
            }
            String::new()
        } else {
            fmt_tick(*v, xdec)
        }
    };
    let y_fmt = move |v: &f64| fmt_tick(*v, ydec);
    let tick_style = TextStyle::from((FONT, fonts.tick).into_font()).color(&BLACK);
    let axis_style = TextStyle::from((FONT, fonts.axis).into_font()).color(&BLACK);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style(tick_style)
        .axis_desc_style(axis_style)
        .bold_line_style(RGBColor(225, 225, 225).stroke_width(1))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt);
    if bar_axis {
        mesh.disable_x_mesh();
    }
    mesh.draw()?;

    let mut any_label = false;

    // Rectangles.
    for r in &panel.rects {
        if ![r.x0, r.y0, r.x1, r.y1].iter().all(|v| v.is_finite()) {
            continue;
        }
        let style = r.color.rgb().filled();
        let anno = chart.draw_series(std::iter::once(Rectangle::new(
            [(r.x0, r.y0), (r.x1, r.y1)],
            style,
        )))?;
        if !r.label.is_empty() {
            any_label = true;
            let lf = fonts.legend as i32;
            anno.label(r.label.as_str()).legend(move |(x, y)| {
                Rectangle::new([(x, y - lf / 2), (x + 2 * lf, y + lf / 2)], style)
            });
        }
    }

    // Bands.
    for b in &panel.bands {
        // Strips (pairs of finite runs) and plain polygons.
        let mut strips: Vec<(Vec<Pt>, Vec<Pt>)> = Vec::new();
        let mut polys: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut push_runs = |pairs: Vec<Option<(Pt, Pt)>>| {
            let mut up = Vec::new();
            let mut down = Vec::new();
            for p in pairs.into_iter().chain(std::iter::once(None)) {
                match p {
                    Some((u, l)) => {
                        up.push(u);
                        down.push(l);
                    }
                    None if !up.is_empty() => {
                        strips.push((std::mem::take(&mut up), std::mem::take(&mut down)))
                    }
                    None => {}
                }
            }
        };
        let fin = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
        match &b.shape {
            BandShape::Curve { xs, lo, hi } => push_runs(
                xs.iter()
                    .zip(lo.iter().zip(hi))
                    .map(|(x, (l, h))| {
                        let (u, d) = ((*x, *h), (*x, *l));
                        (fin(&u) && fin(&d)).then_some((u, d))
                    })
                    .collect(),
            ),
            BandShape::Strip { upper, lower } => push_runs(
                upper
                    .iter()
                    .zip(lower)
                    .map(|(u, l)| (fin(u) && fin(l)).then_some((*u, *l)))
                    .collect(),
            ),
            BandShape::Polygon { xs, ys } => polys.push(finite_pairs(xs, ys)),
        }
        let style = b.color.with_alpha(b.alpha).filled();
        if raster {
            for (up, down) in &strips {
                fill_strip(&chart, up, down, b.color.with_alpha(b.alpha))?;
            }
        } else {
            for (up, mut down) in strips {
                let mut p = up;
                down.reverse();
                p.extend(down);
                polys.push(p);
            }
        }
        let anno = chart.draw_series(
            polys
                .into_iter()
                .filter(|p| p.len() >= 3)
                .map(|p| Polygon::new(p, style)),
        )?;
        if !b.label.is_empty() {
            any_label = true;
            let lf = fonts.legend as i32;
            anno.label(b.label.as_str()).legend(move |(x, y)| {
                Rectangle::new([(x, y - lf / 2), (x + 2 * lf, y + lf / 2)], style)
            });
        }
    }

    // Bars.
    if let Some(bars) = &panel.bars {
        let ng = bars.groups.len().max(1) as f64;
        let width = 0.8 / ng;
        for (gi, g) in bars.groups.iter().enumerate() {
            let style = g.color.rgb().filled();
            let x_off = -0.4 + gi as f64 * width;
            let anno = chart.draw_series(
                g.values
                    .iter()
                    .take(bars.categories.len())
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(ci, v)| {
                        let x0 = ci as f64 + x_off;
                        Rectangle::new([(x0, 0.0), (x0 + width, *v)], style)
                    }),
            )?;
            if !g.label.is_empty() {
                any_label = true;
                let lf = fonts.legend as i32;
                anno.label(g.label.as_str()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - lf / 2), (x + 2 * lf, y + lf / 2)], style)
                });
            }
        }
    }

    // Series.
    for s in &panel.series {
        let color = s.color.with_alpha(s.alpha);
        let legend_color = s.color.with_alpha(s.alpha.max(0.6));
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (x, y) in s.xs.iter().zip(&s.ys) {
            if x.is_finite() && y.is_finite() {
                segments.last_mut().expect("non-empty").push((*x, *y));
            } else if !segments.last().expect("non-empty").is_empty() {
                segments.push(Vec::new());
            }
        }
        segments.retain(|seg| !seg.is_empty());
        let lf = fonts.legend as i32;
        match s.style {
            Style::Line { width } => {
                let style = color.stroke_width(width.max(1));
                let lstyle = legend_color.stroke_width(width.clamp(2, 4));
                let anno = chart.draw_series(
                    segments
                        .into_iter()
                        .filter(|seg| seg.len() >= 2)
                        .map(|seg| PathElement::new(seg, style)),
                )?;
                if !s.label.is_empty() {
                    any_label = true;
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 2 * lf, y)], lstyle)
                    });
                }
            }
            Style::Dashed { width } => {
                let style = color.stroke_width(width.max(1));
                let lstyle = legend_color.stroke_width(width.clamp(2, 4));
                let anno = chart.draw_series(
                    segments
                        .into_iter()
                        .filter(|seg| seg.len() >= 2)
                        .map(|seg| DashedPathElement::new(seg, 8, 5, style)),
                )?;
                if !s.label.is_empty() {
                    any_label = true;
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 2 * lf, y)], 6, 4, lstyle)
                    });
                }
            }
            Style::Points { size } => {
                let style = color.filled();
                let lstyle = legend_color.filled();
                let r = size.max(1);
                let anno = chart.draw_series(
                    segments
                        .into_iter()
                        .flatten()
                        .map(|p| Circle::new(p, r, style)),
                )?;
                if !s.label.is_empty() {
                    any_label = true;
                    let lr = r.clamp(3, 6);
                    anno.label(s.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + lf, y), lr, lstyle));
                }
            }
        }
    }

    // Reference lines.
    for l in &panel.ref_lines {
        if !l.value.is_finite() {
            continue;
        }
        let pts = match l.orientation {
            Orientation::Vertical => vec![(l.value, yr.0), (l.value, yr.1)],
            Orientation::Horizontal => vec![(xr.0, l.value), (xr.1, l.value)],
        };
        let style = l.color.rgb().stroke_width(2);
        let anno = chart.draw_series(std::iter::once(DashedPathElement::new(pts, 10, 6, style)))?;
        if !l.label.is_empty() {
            any_label = true;
            let lf = fonts.legend as i32;
            anno.label(l.label.as_str()).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 2 * lf, y)], 6, 4, style)
            });
        }
    }

    // Markers.
    let label_font = TextStyle::from((FONT, fonts.legend).into_font()).color(&BLACK);
    for m in &panel.markers {
        if !m.x.is_finite() || !m.y.is_finite() {
            continue;
        }
        let c = m.color.rgb();
        let sz = m.size.max(2) as i32;
        let at = EmptyElement::at((m.x, m.y));
        let shape: DynElement<'static, DB, (i32, i32)> = match m.shape {
            MarkerShape::Cross => Cross::new((0, 0), sz, c.stroke_width(3)).into_dyn(),
            MarkerShape::Circle => Circle::new((0, 0), sz, c.filled()).into_dyn(),
            MarkerShape::Ring => Circle::new((0, 0), sz, c.stroke_width(2)).into_dyn(),
            MarkerShape::Square => Rectangle::new([(-sz, -sz), (sz, sz)], c.filled()).into_dyn(),
        };
        let text = Text::new(
            m.label.clone(),
            (sz + 4, -sz - fonts.legend as i32),
            label_font.clone(),
        );
        chart.draw_series(std::iter::once(at + shape + text))?;
    }

    if any_label {
        if let Some(pos) = panel.legend {
            let pos = match pos {
                LegendPos::UpperLeft => SeriesLabelPosition::UpperLeft,
                LegendPos::UpperRight => SeriesLabelPosition::UpperRight,
                LegendPos::LowerLeft => SeriesLabelPosition::LowerLeft,
                LegendPos::LowerRight => SeriesLabelPosition::LowerRight,
            };
            chart
                .configure_series_labels()
                .position(pos)
                .margin(8)
                .legend_area_size(fonts.legend * 2 + 6)
                .label_font(TextStyle::from((FONT, fonts.legend).into_font()).color(&BLACK))
                .background_style(WHITE)
                .border_style(RGBColor(160, 160, 160))
                .draw()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("proguide-plot-test-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Checks the PNG signature and the IHDR width/height.
    fn check_png(path: &Path, w: u32, h: u32) {
        let bytes = std::fs::read(path).unwrap();
        assert!(
            bytes.len() > 2000,
            "{} is only {} bytes",
            path.display(),
            bytes.len()
        );
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        assert_eq!((be(16), be(20)), (w, h));
    }

    fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect()
    }

    /// A tiny deterministic generator for test data (no RNG dependency).
    fn noise(i: usize) -> f64 {
        let x = ((i as f64 + 1.0) * 12.9898).sin() * 43758.5453;
        x - x.floor() - 0.5
    }

    fn line_panel() -> Panel {
        let xs = linspace(0.0, 10.0, 50);
        let ys: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
        let zs: Vec<f64> = xs.iter().map(|x| (0.5 * x).cos()).collect();
        Panel {
            title: "lines".into(),
            x_label: "t".into(),
            y_label: "value".into(),
            series: vec![
                Series::line("sin", &xs, &ys, Rgb::BLUE, 2),
                Series::dashed("cos", &xs, &zs, Rgb::ORANGE, 2),
            ],
            ..Panel::default()
        }
    }

    /// Fig. 4-like: a wall with a window, samples, mean, tube, markers.
    fn trajectory_panel() -> Panel {
        let t = linspace(0.0, 1.0, 100);
        let mean_x: Vec<f64> = t.iter().map(|t| 0.1 + 0.8 * t).collect();
        let mean_y: Vec<f64> = t
            .iter()
            .map(|t| 0.1 + 0.8 * t - 0.15 * (std::f64::consts::PI * t).sin())
            .collect();
        let sd: Vec<f64> = t
            .iter()
            .map(|t| 0.01 + 0.04 * (std::f64::consts::PI * t).sin())
            .collect();
        let samples: Vec<(Vec<f64>, Vec<f64>)> = (0..20)
            .map(|k| {
                let a = noise(k) * 2.0;
                let b = noise(k + 100) * 2.0;
                let xs = mean_x
                    .iter()
                    .zip(&sd)
                    .map(|(m, s)| m + a * s * 0.5)
                    .collect();
                let ys = mean_y.iter().zip(&sd).map(|(m, s)| m + b * s).collect();
                (xs, ys)
            })
            .collect();
        Panel {
            title: "samples over the wall".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            x_range: Some((0.0, 1.0)),
            y_range: Some((0.0, 1.0)),
            equal_aspect: true,
            rects: vec![
                Rect {
                    label: "wall".into(),
                    ..Rect::new(0.49, 0.0, 0.51, 0.45, Rgb::DARK_GRAY)
                },
                Rect::new(0.49, 0.55, 0.51, 1.0, Rgb::DARK_GRAY),
            ],
            bands: vec![Band::tube(
                "±2σ",
                &mean_x,
                &mean_y,
                &sd,
                &sd,
                2.0,
                Rgb::BLUE,
            )],
            series: vec![
                Series::many("samples", &samples, Rgb::BLUE, Style::Line { width: 1 })
                    .with_alpha(0.3),
                Series::line("mean", &mean_x, &mean_y, Rgb::BLUE, 3),
            ],
            markers: vec![
                Marker::cross(0.1, 0.1, "start", Rgb::RED),
                Marker::circle(0.5, 0.5, "window", Rgb::GREEN),
                Marker::cross(0.9, 0.9, "goal", Rgb::RED),
            ],
            legend: Some(LegendPos::UpperLeft),
            ..Panel::default()
        }
    }

    fn bars_panel() -> Panel {
        let n = 20;
        Panel {
            title: "relevance per weight".into(),
            x_label: "weight index".into(),
            y_label: "relevance".into(),
            bars: Some(Bars {
                categories: (0..n).map(|i| i.to_string()).collect(),
                groups: vec![
                    BarGroup {
                        label: "start".into(),
                        values: (0..n).map(|i| (-(i as f64) / 2.0).exp()).collect(),
                        color: Rgb::BLUE,
                    },
                    BarGroup {
                        label: "via".into(),
                        values: (0..n)
                            .map(|i| (-((i as f64 - 5.0) / 2.0).powi(2)).exp())
                            .collect(),
                        color: Rgb::ORANGE,
                    },
                    BarGroup {
                        label: "end".into(),
                        values: (0..n)
                            .map(|i| (-((n - 1 - i) as f64) / 2.0).exp())
                            .collect(),
                        color: Rgb::GREEN,
                    },
                ],
            }),
            ..Panel::default()
        }
    }

    fn scatter_panel() -> Panel {
        let before_x: Vec<f64> = (0..100).map(|i| noise(i) * 3.0).collect();
        let before_y: Vec<f64> = (0..100).map(|i| noise(i + 500) * 3.0).collect();
        let after_x: Vec<f64> = (0..100).map(|i| 2.0 + noise(i + 1000) * 0.3).collect();
        let after_y: Vec<f64> = (0..100).map(|i| noise(i + 1500) * 3.0).collect();
        Panel {
            title: "samples before/after".into(),
            x_label: "w1".into(),
            y_label: "w2".into(),
            equal_aspect: true,
            series: vec![
                Series::points("before", &before_x, &before_y, Rgb::GRAY, 3).with_alpha(0.6),
                Series::points("after", &after_x, &after_y, Rgb::RED, 3).with_alpha(0.8),
            ],
            ref_lines: vec![RefLine::vertical(2.0, "w1 = 2", Rgb::BLACK)],
            ..Panel::default()
        }
    }

    /// Three learning-curve panels, two methods, raw points + running mean.
    fn learning_panels() -> Vec<Panel> {
        let n = 400;
        let it: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let names = ["start error", "end error", "clearance"];
        names
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let pro: Vec<f64> = (0..n)
                    .map(|i| {
                        (1.0 + k as f64) * (-(i as f64) / 100.0).exp() + 0.3 * noise(i + 7 * k)
                    })
                    .collect();
                let gpr: Vec<f64> = (0..n)
                    .map(|i| (1.0 + k as f64) * 0.8 + 0.3 * noise(i + 3000 + k))
                    .collect();
                let mut series = Vec::new();
                for (label, ys, c) in [
                    ("PRO + GPR", &pro, Rgb::BLUE),
                    ("GPR only", &gpr, Rgb::ORANGE),
                ] {
                    series.push(Series::points("", &it, ys, c, 2).with_alpha(0.25));
                    series.push(Series::line(
                        &format!("{label} (mean 50)"),
                        &it,
                        &proguide::selfimprove::running_mean(ys, 50),
                        c,
                        3,
                    ));
                }
                Panel {
                    title: name.to_string(),
                    x_label: "inference".into(),
                    y_label: name.to_string(),
                    series,
                    ..Panel::default()
                }
            })
            .collect()
    }

    #[test]
    fn renders_each_kind_of_panel() {
        let dir = tmp_dir("kinds");
        let cases: Vec<(&str, Vec<Panel>, usize)> = vec![
            ("lines", vec![line_panel()], 1),
            ("trajectory", vec![trajectory_panel()], 1),
            ("bars", vec![bars_panel()], 1),
            ("scatter", vec![scatter_panel()], 1),
            ("learning", learning_panels(), 3),
            ("empty", vec![Panel::default()], 1),
        ];
        for (name, panels, cols) in cases {
            let path = dir.join(format!("{name}.png"));
            render_png(&path, name, &panels, cols, (600, 450)).unwrap();
            let rows = panels.len().div_ceil(cols) as u32;
            check_png(&path, 600 * cols as u32, 450 * rows + title_height(450));
            assert!(!dir.join(format!(".{name}.tmp.png")).exists());
        }
        let svg = dir.join("grid.svg");
        render_svg(&svg, "grid", &[line_panel(), bars_panel()], 2, (600, 450)).unwrap();
        assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn grid_without_title_has_exact_size() {
        let dir = tmp_dir("grid");
        let path = dir.join("g.png");
        let panels = vec![line_panel(), scatter_panel(), bars_panel()];
        render_png(&path, "", &panels, 2, (400, 300)).unwrap();
        check_png(&path, 800, 600);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn filled_rect_interior_has_its_color() {
        let color = Rgb(200, 30, 40);
        let panel = Panel {
            x_range: Some((0.0, 10.0)),
            y_range: Some((0.0, 10.0)),
            rects: vec![Rect::new(2.0, 2.0, 8.0, 8.0, color)],
            ..Panel::default()
        };
        let (buf, (w, h)) = render_rgb("", std::slice::from_ref(&panel), 1, (600, 450)).unwrap();
        assert_eq!(buf.len(), (w * h * 3) as usize);
        let px = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            Rgb(buf[i], buf[i + 1], buf[i + 2])
        };
        // Map data coordinates to pixels with the panel's own layout.
        let fonts = Fonts::for_panel(450);
        let th = 0; // no figure title: no title row
        let l = layout(&panel, &fonts, (600, 450));
        let left = (MARGIN + l.y_label_area) as f64;
        let right = (600 - MARGIN_RIGHT) as f64;
        let top = (th + MARGIN) as f64;
        let bottom = (th + 450 - MARGIN - l.x_label_area) as f64;
        let to_px = |x: f64, y: f64| {
            let fx = (x - l.xr.0) / (l.xr.1 - l.xr.0);
            let fy = (y - l.yr.0) / (l.yr.1 - l.yr.0);
            (
                (left + fx * (right - left)).round() as u32,
                (bottom - fy * (bottom - top)).round() as u32,
            )
        };
        let mut checked = 0;
        for x in [2.3, 3.0, 5.0, 7.0, 7.7] {
            for y in [2.3, 3.0, 5.0, 7.0, 7.7] {
                let (px_x, px_y) = to_px(x, y);
                assert_eq!(
                    px(px_x, px_y),
                    color,
                    "data ({x}, {y}) at pixel ({px_x}, {px_y})"
                );
                checked += 1;
            }
        }
        for (x, y) in [(1.5, 1.5), (8.5, 8.5), (1.5, 5.0), (5.0, 9.0)] {
            let (px_x, px_y) = to_px(x, y);
            assert_ne!(
                px(px_x, px_y),
                color,
                "data ({x}, {y}) is outside the rectangle"
            );
        }
        assert_eq!(checked, 25);
        assert_eq!(px(w - 2, 2), Rgb(255, 255, 255));
    }

    #[test]
    fn non_finite_data_does_not_panic() {
        let dir = tmp_dir("nan");
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        let panel = Panel {
            title: "nan".into(),
            series: vec![
                Series::line(
                    "a",
                    &[0.0, nan, 2.0, 3.0, inf],
                    &[1.0, 2.0, nan, 4.0, 5.0],
                    Rgb::BLUE,
                    2,
                ),
                Series::points("b", &[nan, nan], &[nan, nan], Rgb::RED, 3),
                Series::line("empty", &[], &[], Rgb::GREEN, 1),
                Series::line("ragged", &[1.0, 2.0, 3.0], &[1.0], Rgb::GREEN, 1),
            ],
            bands: vec![
                Band::curve(
                    "band",
                    &[0.0, 1.0, nan, 3.0],
                    &[0.0, nan, 1.0, 1.0],
                    &[1.0, 2.0, 2.0, inf],
                    Rgb::BLUE,
                ),
                Band::tube(
                    "tube",
                    &[0.0, 1.0, 2.0],
                    &[0.0, nan, 1.0],
                    &[0.1, 0.1, nan],
                    &[0.1; 3],
                    2.0,
                    Rgb::RED,
                ),
            ],
            rects: vec![Rect::new(nan, 0.0, 1.0, 1.0, Rgb::BLACK)],
            markers: vec![Marker::cross(nan, 1.0, "m", Rgb::BLACK)],
            ref_lines: vec![RefLine::vertical(nan, "r", Rgb::BLACK)],
            x_range: Some((nan, 1.0)),
            ..Panel::default()
        };
        let all_nan = Panel {
            series: vec![Series::line("x", &[nan], &[nan], Rgb::BLUE, 1)],
            bars: Some(Bars {
                categories: vec!["a".into(), "b".into()],
                groups: vec![BarGroup {
                    label: "g".into(),
                    values: vec![nan, inf, 1.0],
                    color: Rgb::BLUE,
                }],
            }),
            y_range: Some((3.0, 3.0)),
            ..Panel::default()
        };
        let path = dir.join("nan.png");
        render_png(&path, "nan", &[panel, all_nan], 2, (600, 450)).unwrap();
        check_png(&path, 1200, 450 + title_height(450));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_figure_arguments_are_errors() {
        let dir = tmp_dir("bad");
        let p = dir.join("x.png");
        assert!(render_png(&p, "", &[], 1, (600, 450)).is_err());
        assert!(render_png(&p, "", &[Panel::default()], 0, (600, 450)).is_err());
        assert!(render_png(&p, "", &[Panel::default()], 1, (0, 450)).is_err());
        assert!(!p.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn nice_ticks_are_round() {
        let (t, d) = nice_ticks(0.0, 1.0, 5);
        assert_eq!(t, vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        assert_eq!(d, 1);
        assert_eq!(fmt_tick(t[3], d), "0.6");
        assert_eq!(fmt_tick(-0.0, 2), "0.00");
        let (t, _) = nice_ticks(-0.5, 19.5, 10);
        assert_eq!(t.first(), Some(&0.0));
        assert_eq!(t.last(), Some(&18.0));
    }

    /// Particle task: moving wall with a hole, start, goal, mean, ±2σ band
    /// and a few samples, for environment `(xc, yc, xg, yg)`.
    fn particle_panel(k: usize, (xc, yc, xg, yg): (f64, f64, f64, f64)) -> Panel {
        let t = linspace(0.0, 1.0, 200);
        // A path through the hole: two smooth halves.
        let (sx, sy) = (0.5, 5.0);
        let mx: Vec<f64> = t.iter().map(|t| sx + (xg - sx) * t).collect();
        let my: Vec<f64> = t
            .iter()
            .map(|&t| {
                let a = ((mx_at(t, sx, xg) - sx) / (xc - sx)).clamp(0.0, 1.0);
                let b = ((mx_at(t, sx, xg) - xc) / (xg - xc)).clamp(0.0, 1.0);
                let s = |u: f64| u * u * (3.0 - 2.0 * u);
                if mx_at(t, sx, xg) <= xc {
                    sy + (yc - sy) * s(a)
                } else {
                    yc + (yg - yc) * s(b)
                }
            })
            .collect();
        let sd: Vec<f64> = t
            .iter()
            .map(|t| 0.05 + 0.4 * (std::f64::consts::PI * t).sin().powi(2))
            .collect();
        let samples: Vec<(Vec<f64>, Vec<f64>)> = (0..8)
            .map(|j| {
                let b = noise(j + 31 * k) * 2.0;
                (
                    mx.clone(),
                    my.iter().zip(&sd).map(|(m, s)| m + b * s).collect(),
                )
            })
            .collect();
        let c = Rgb::palette(k);
        Panel {
            title: format!("environment {k}"),
            x_label: "x".into(),
            y_label: "y".into(),
            x_range: Some((0.0, 10.0)),
            y_range: Some((0.0, 10.0)),
            equal_aspect: true,
            rects: vec![
                Rect {
                    label: "wall".into(),
                    ..Rect::new(xc - 1.0, 0.0, xc + 1.0, yc - 1.0, Rgb::DARK_GRAY)
                },
                Rect::new(xc - 1.0, yc + 1.0, xc + 1.0, 10.0, Rgb::DARK_GRAY),
            ],
            bands: vec![Band::tube("±2σ", &mx, &my, &vec![0.0; 200], &sd, 2.0, c)],
            series: vec![
                Series::many("samples", &samples, c, Style::Line { width: 1 }).with_alpha(0.35),
                Series::line("mean", &mx, &my, c, 3),
            ],
            markers: vec![
                Marker::cross(sx, sy, "start", Rgb::BLACK),
                Marker::circle(xg, yg, "goal", Rgb::RED),
                Marker {
                    shape: MarkerShape::Ring,
                    ..Marker::circle(xc, yc, "", Rgb::GREEN)
                },
            ],
            legend: Some(LegendPos::LowerRight),
            ..Panel::default()
        }
    }

    fn mx_at(t: f64, sx: f64, xg: f64) -> f64 {
        sx + (xg - sx) * t
    }

    /// Renders one figure of each kind to `temp_dir()/proguide-plot-gallery/`
    /// for looking at.
    #[test]
    fn demo_gallery() {
        let dir = std::env::temp_dir().join("proguide-plot-gallery");
        let size = (600, 450);
        render_png(
            &dir.join("lines.png"),
            "Line plot",
            &[line_panel()],
            1,
            size,
        )
        .unwrap();
        render_png(
            &dir.join("fig3_scatter.png"),
            "Fig. 3: samples before/after",
            &[scatter_panel()],
            1,
            size,
        )
        .unwrap();
        render_png(
            &dir.join("fig4.png"),
            "Fig. 4: trajectory through a window",
            &[trajectory_panel(), bars_panel()],
            2,
            size,
        )
        .unwrap();
        render_png(
            &dir.join("learning_curves.png"),
            "Learning curves",
            &learning_panels(),
            3,
            size,
        )
        .unwrap();
        let envs = [
            (3.0, 7.0, 8.0, 2.0),
            (5.0, 2.5, 9.0, 8.0),
            (6.5, 5.0, 9.5, 5.0),
            (4.0, 8.5, 7.0, 1.0),
        ];
        let panels: Vec<Panel> = envs
            .iter()
            .enumerate()
            .map(|(k, e)| particle_panel(k, *e))
            .collect();
        render_png(
            &dir.join("particle.png"),
            "Particle task: inferred ProMPs",
            &panels,
            2,
            (500, 500),
        )
        .unwrap();
        // A learning curve as a band (running min/max) with its running mean.
        let ys: Vec<f64> = (0..300)
            .map(|i| (-(i as f64) / 80.0).exp() + 0.2 * noise(i))
            .collect();
        let xs: Vec<f64> = (0..300).map(|i| i as f64).collect();
        let mean = proguide::selfimprove::running_mean(&ys, 50);
        let lo: Vec<f64> = mean.iter().map(|m| m - 0.15).collect();
        let hi: Vec<f64> = mean.iter().map(|m| m + 0.15).collect();
        let band_panel = Panel {
            title: "band".into(),
            x_label: "inference".into(),
            y_label: "end error".into(),
            bands: vec![Band::curve("±0.15", &xs, &lo, &hi, Rgb::PURPLE)],
            series: vec![Series::line("running mean", &xs, &mean, Rgb::PURPLE, 2)],
            ref_lines: vec![RefLine::horizontal(0.1, "success threshold", Rgb::RED)],
            ..Panel::default()
        };
        render_png(&dir.join("band.png"), "", &[band_panel], 1, size).unwrap();
        for f in [
            "lines",
            "fig3_scatter",
            "fig4",
            "learning_curves",
            "particle",
            "band",
        ] {
            assert!(dir.join(format!("{f}.png")).exists());
        }
    }
}
