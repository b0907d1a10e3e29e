//! A bitmap backend whose text keeps each glyph's left side bearing.
//!
//! plotters 0.3.7 draws an `ab_glyph` outline at the pen position without the glyph's bearing
//! (`px_bounds().min.x`), so at label sizes narrow pairs run together: "iclk" reads "idk",
//! "fclk" reads "fdk". This wrapper delegates everything to [`BitMapBackend`] except text,
//! which it rasterises with the same font, advances and kerning, and the bearing added.
use ab_glyph::{Font, FontRef, ScaleFont};
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform};

/// [`BitMapBackend`] with bearing-correct text in `font`.
pub struct GlyphBackend<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl<'a> GlyphBackend<'a> {
    /// Draws into `buf` (RGB, `size.0 × size.1`) with text in `font` (TrueType bytes).
    pub fn new(buf: &'a mut [u8], size: (u32, u32), font: &'static [u8]) -> Result<Self, ab_glyph::InvalidFont> {
        Ok(Self { inner: BitMapBackend::with_buffer(buf, size), font: FontRef::try_from_slice(font)? })
    }
}

type E<'a> = DrawingErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>;

impl<'a> DrawingBackend for GlyphBackend<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), E<'a>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), E<'a>> {
        self.inner.present()
    }
    fn draw_pixel(&mut self, p: BackendCoord, c: BackendColor) -> Result<(), E<'a>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(&mut self, a: BackendCoord, b: BackendCoord, s: &S) -> Result<(), E<'a>> {
        self.inner.draw_line(a, b, s)
    }
    fn draw_rect<S: BackendStyle>(&mut self, a: BackendCoord, b: BackendCoord, s: &S, fill: bool) -> Result<(), E<'a>> {
        self.inner.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, p: I, s: &S) -> Result<(), E<'a>> {
        self.inner.draw_path(p, s)
    }
    fn draw_circle<S: BackendStyle>(&mut self, c: BackendCoord, r: u32, s: &S, fill: bool) -> Result<(), E<'a>> {
        self.inner.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        p: I,
        s: &S,
    ) -> Result<(), E<'a>> {
        self.inner.fill_polygon(p, s)
    }
    fn blit_bitmap(&mut self, pos: BackendCoord, (w, h): (u32, u32), src: &[u8]) -> Result<(), E<'a>> {
        self.inner.blit_bitmap(pos, (w, h), src)
    }

    fn draw_text<S: BackendTextStyle>(&mut self, text: &str, style: &S, pos: BackendCoord) -> Result<(), E<'a>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let size = style.size() as f32;
        let font = self.font.as_scaled(size);
        // The pen positions, then the box plotters lays text out with (width = the advances).
        let mut glyphs = Vec::with_capacity(text.len());
        let mut pen = 0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            glyphs.push((id, pen));
            pen += font.h_advance(id);
            prev = Some(id);
        }
        let (width, height) = (pen as i32, size as i32);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let trans: FontTransform = style.transform();
        let (w, h) = self.get_size();
        for (id, x0) in glyphs {
            let Some(q) = font.outline_glyph(id.with_scale_and_position(size, ab_glyph::point(x0, 0.0))) else {
                continue;
            };
            let b = q.px_bounds();
            // The glyph's box, bearing included, on the baseline plotters uses (half the size).
            let (ox, oy) = (b.min.x as i32, (size / 2.0 + b.min.y) as i32);
            let mut pixels = Vec::new();
            q.draw(|x, y, cov| pixels.push((x as i32 + ox, y as i32 + oy, cov)));
            for (x, y, cov) in pixels {
                let (x, y) = trans.transform(x + dx, y + dy);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 && cov > 0.0 {
                    self.inner.draw_pixel((x, y), BackendColor { alpha: color.alpha * cov as f64, rgb: color.rgb })?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Columns with ink when `text` is drawn at 14 px on a white canvas by `draw`.
    fn ink_runs(draw: impl FnOnce(&mut [u8], (u32, u32))) -> usize {
        let (w, h) = (60u32, 24u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        draw(&mut buf, (w, h));
        let inked: Vec<bool> =
            (0..w as usize).map(|x| (0..h as usize).any(|y| buf[(y * w as usize + x) * 3] < 160)).collect();
        inked.windows(2).filter(|p| p[1] && !p[0]).count() + usize::from(inked[0])
    }

    #[test]
    fn narrow_pairs_keep_their_gap() {
        static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
        fn text<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>) {
            root.draw(&Text::new("cl", (4, 4), ("sans-serif", 14).into_font().color(&BLACK))).unwrap();
            root.present().unwrap();
        }
        // 'c' and 'l' are two runs of ink with a gap between them...
        let ours = ink_runs(|buf, size| text(GlyphBackend::new(buf, size, FONT).unwrap().into_drawing_area()));
        assert_eq!(ours, 2, "'cl' must not read as 'd'");
        // ...which plotters' own bitmap text loses (the reason this backend exists; when this
        // fails, plotters has fixed it and the wrapper can go).
        let theirs = ink_runs(|buf, size| text(BitMapBackend::with_buffer(buf, size).into_drawing_area()));
        assert_eq!(theirs, 1, "plotters' bitmap text drops the bearing");
    }
}
