//! Layout and drawing of one panel.

use super::*;

/// Fills the union of a strip's quadrilaterals pixel by pixel (each pixel
/// blended once), clipped to the plotting area. Used on bitmap backends,
/// where plotters' polygon fill leaves holes where a polygon overlaps itself.
pub(crate) fn fill_strip<DB: DrawingBackend>(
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
pub(crate) struct Layout {
    pub(crate) x_label_area: u32,
    pub(crate) y_label_area: u32,
    pub(crate) xr: (f64, f64),
    pub(crate) yr: (f64, f64),
    pub(crate) xticks: Vec<f64>,
    pub(crate) xdec: usize,
    pub(crate) yticks: Vec<f64>,
    pub(crate) ydec: usize,
}

/// Number of legend entries a panel will draw.
pub(crate) fn legend_entries(panel: &Panel) -> usize {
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
pub(crate) fn layout(panel: &Panel, fonts: &Fonts, (aw, ah): (u32, u32)) -> Layout {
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
    let ny = panel.y_categories.len();
    let mut yr = match panel.y_range.and_then(fix_range) {
        Some(r) => r,
        None if ny > 0 => (-0.5, ny as f64 - 0.5),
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
        let chars = if ny > 0 {
            panel.y_categories.iter().map(|c| c.chars().count()).max()
        } else {
            t.iter().map(|v| fmt_tick(*v, d).chars().count()).max()
        }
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
    let (yticks, ydec) = if ny > 0 {
        ((0..ny).map(|i| i as f64).collect(), 0)
    } else {
        nice_ticks(yr.0, yr.1, max_yticks)
    };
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

pub(crate) fn draw_panel<DB: DrawingBackend>(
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
    let y_categories = panel.y_categories.clone();
    let y_fmt = move |v: &f64| {
        if y_categories.is_empty() {
            return fmt_tick(*v, ydec);
        }
        let i = v.round();
        if i >= 0.0 && (i as usize) < y_categories.len() {
            return y_categories[i as usize].clone();
        }
        String::new()
    };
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
