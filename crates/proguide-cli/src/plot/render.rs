//! Rendering a grid of panels to PNG, SVG or an RGB buffer, written atomically.

use super::*;

/// Renders `panels` in a grid of `cols` columns (rows as needed), each panel
/// `panel_px` = (width, height) pixels, under the figure title `title` (empty:
/// none), to the PNG file `path`. The file is written atomically (a temporary
/// uniquely named `.pg-*.tmp.png` in the same folder, then renamed); missing parent folders
/// are created.
pub fn render_png(
    path: &Path,
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_px: (u32, u32),
) -> anyhow::Result<()> {
    let (w, h) = figure_size(panels.len(), cols, panel_px, title)?;
    let tmp = staged(path, "png")?;
    let result = (|| -> anyhow::Result<()> {
        let root = TextFix {
            inner: BitMapBackend::new(tmp.path(), (w, h)),
        }
        .into_drawing_area();
        draw_figure(&root, title, panels, cols, panel_px, true).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
        Ok(())
    })();
    finish_atomic(result, tmp, path)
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
    let tmp = staged(path, "svg")?;
    let result = (|| -> anyhow::Result<()> {
        let root = SVGBackend::new(tmp.path(), (w, h)).into_drawing_area();
        draw_figure(&root, title, panels, cols, panel_px, false).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
        Ok(())
    })();
    finish_atomic(result, tmp, path)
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

pub(crate) fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing the plot failed: {e}")
}

pub(crate) fn figure_size(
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

/// A staging file beside `path` whose extension tells the encoder the format
/// (missing parent folders are created).
pub(crate) fn staged(path: &Path, ext: &str) -> anyhow::Result<proguide::io::Staged> {
    path.file_name()
        .filter(|s| !s.is_empty())
        .with_context(|| format!("plot path {} has no file name", path.display()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating folder {}", dir.display()))?;
    Ok(proguide::io::Staged::file(path, Some(ext))?)
}

/// Move a drawn figure into place, or drop the staging file if drawing failed.
pub(crate) fn finish_atomic(
    result: anyhow::Result<()>,
    tmp: proguide::io::Staged,
    path: &Path,
) -> anyhow::Result<()> {
    let what = || format!("writing plot {}", path.display());
    match result {
        Ok(()) => tmp.commit().with_context(what),
        Err(e) => Err(e.context(what())),
    }
}

/// Font sizes in pixels, scaled with the panel height (>= 14 px for ticks).
pub(crate) struct Fonts {
    pub(crate) tick: u32,
    pub(crate) axis: u32,
    pub(crate) panel_title: u32,
    pub(crate) fig_title: u32,
    pub(crate) legend: u32,
}

impl Fonts {
    pub(crate) fn for_panel(ph: u32) -> Fonts {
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

pub(crate) fn title_height(ph: u32) -> u32 {
    Fonts::for_panel(ph).fig_title * 2
}

pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

pub(crate) fn draw_figure<DB: DrawingBackend>(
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
        // A default panel is a placeholder that keeps a grid's rows aligned: leave it blank.
        if panel.title.is_empty()
            && panel.series.is_empty()
            && panel.bands.is_empty()
            && panel.rects.is_empty()
        {
            continue;
        }
        draw_panel(area, panel, &fonts, raster)?;
    }
    Ok(())
}
