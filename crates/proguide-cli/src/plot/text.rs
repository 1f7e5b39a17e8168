//! Text: the embedded DejaVu Sans font, and glyph placement that is correct on bitmap backends.

use super::*;

/// Font family name under which the embedded DejaVu Sans is registered.
pub(crate) const FONT: &str = "sans-serif";

pub(crate) static FONT_ONCE: Once = Once::new();

/// Registers the embedded DejaVu Sans font with plotters (idempotent).
pub(crate) fn ensure_font() {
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

pub(crate) use text_fix::TextFix;

/// Correct text drawing for bitmap backends (kept apart: `BackendStyle`'s
/// methods would clash with `Color`'s in the rest of the module).
pub(crate) mod text_fix {
    use plotters::prelude::DrawingBackend;
    use plotters_backend::{
        BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
    };

    /// The embedded font, parsed once, for [`TextFix`].
    pub(crate) fn glyph_font() -> &'static ab_glyph::FontRef<'static> {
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
    pub(crate) struct TextFix<DB: DrawingBackend> {
        pub(crate) inner: DB,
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
