//! Charts as PNG and SVG files (plotters), with text in an embedded DejaVu Sans so that no
//! system font library is needed: the evaluation's reports and `regtrack diagnose` draw with it.
pub mod glyphs;

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::io::write_atomic;

/// What drawing a chart returns.
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// DejaVu Sans (Bitstream Vera licence, see `engine/cli/assets/LICENSE-DejaVu.txt`).
pub(crate) static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The font family name the charts' text uses (the embedded font).
pub const FAMILY: &str = "sans-serif";

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a file of this crate; it parses (tested below).
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// A chart that can be drawn on any backend.
pub trait Chart {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the chart on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// The `i`-th colour of a ten-colour cycle (matplotlib's).
pub fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// Writes `chart` as `DIR/STEM.png` and `DIR/STEM.svg`, each atomically.
pub fn save(chart: &impl Chart, dir: &Path, stem: &str) -> Result<()> {
    save_png(chart, dir, stem)?;
    let svg = dir.join(format!("{stem}.svg"));
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, chart.size()).into_drawing_area();
        chart.draw(&root).map_err(|e| draw_error(&svg, e))?;
    }
    write_atomic(&svg, s.as_bytes())
}

fn draw_error(p: &Path, e: Box<dyn std::error::Error>) -> Error {
    Error::io(p, std::io::Error::other(e.to_string()))
}

/// Writes `chart` as `DIR/STEM.png`, atomically.
pub fn save_png(chart: &impl Chart, dir: &Path, stem: &str) -> Result<()> {
    register_font();
    let (w, h) = chart.size();
    let png = dir.join(format!("{stem}.png"));
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let backend = glyphs::GlyphBackend::new(&mut buf, (w, h), FONT).map_err(|e| draw_error(&png, Box::new(e)))?;
        let root = backend.into_drawing_area();
        chart.draw(&root).map_err(|e| draw_error(&png, e))?;
    }
    let mut bytes = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    );
    image::ImageEncoder::write_image(encoder, &buf, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::io(&png, std::io::Error::other(e)))?;
    write_atomic(&png, &bytes)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_embedded_font_parses() {
        assert!(plotters::style::register_font(super::FAMILY, plotters::style::FontStyle::Normal, super::FONT).is_ok());
    }
}
