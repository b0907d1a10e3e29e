//! Annotated previews: a gray frame as RGB with quads drawn on it.
use glam::DVec2;
use image::{Rgb, RgbImage};

use crate::geometry::Quad;
use crate::image::Plane;

/// The plane as an RGB image (values clamped to 0..=255).
pub fn to_rgb(plane: &Plane) -> RgbImage {
    RgbImage::from_fn(plane.width() as u32, plane.height() as u32, |x, y| {
        let v = plane.at(x as usize, y as usize).round().clamp(0.0, 255.0) as u8;
        Rgb([v, v, v])
    })
}

/// Draws the outline of `q` (1 px lines; parts outside the image are clipped).
pub fn draw_quad(img: &mut RgbImage, q: &Quad, color: [u8; 3]) {
    for i in 0..4 {
        draw_line(img, q.0[i], q.0[(i + 1) % 4], color);
    }
}

fn draw_line(img: &mut RgbImage, a: DVec2, b: DVec2, color: [u8; 3]) {
    if !(a.is_finite() && b.is_finite()) {
        return;
    }
    let steps = (b - a).abs().max_element().ceil().clamp(1.0, 1e5) as usize;
    for s in 0..=steps {
        let p = a + (b - a) * (s as f64 / steps as f64);
        let (x, y) = (p.x.round(), p.y.round());
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, Rgb(color));
        }
    }
}

/// Draws a `+` of arms `half` px long centred on `p` (clipped; nothing for a non-finite point).
pub fn draw_cross(img: &mut RgbImage, p: DVec2, half: f64, color: [u8; 3]) {
    draw_line(img, p - DVec2::new(half, 0.0), p + DVec2::new(half, 0.0), color);
    draw_line(img, p - DVec2::new(0.0, half), p + DVec2::new(0.0, half), color);
}

/// Paints a frame `width` px wide around the image's edge (the annotation of a lost frame).
pub fn draw_border(img: &mut RgbImage, width: u32, color: [u8; 3]) {
    let (w, h) = img.dimensions();
    for y in 0..h {
        for x in 0..w {
            if x < width || y < width || x + width >= w || y + width >= h {
                img.put_pixel(x, y, Rgb(color));
            }
        }
    }
}

/// Encodes `img` as PNG and writes it to `path` atomically ([`crate::io::write_atomic`]).
pub fn write_png(path: &std::path::Path, img: &RgbImage) -> crate::error::Result<()> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| crate::error::Error::io(path, std::io::Error::other(e)))?;
    crate::io::write_atomic(path, &png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_are_clipped_and_drawn_where_asked() {
        let mut img = to_rgb(&Plane::from_fn(20, 10, |_, _| 7.0));
        draw_cross(&mut img, DVec2::new(18.6, 4.2), 3.0, [0, 255, 0]);
        assert_eq!(img.get_pixel(19, 4).0, [0, 255, 0], "clipped at the right edge");
        assert_eq!(img.get_pixel(19, 7).0, [0, 255, 0]);
        assert_eq!(img.get_pixel(16, 4).0, [0, 255, 0], "the arm ends 3 px left of 18.6, at 15.6");
        assert_eq!(img.get_pixel(15, 4).0, [7, 7, 7]);
        assert_eq!(img.get_pixel(18, 7).0, [7, 7, 7]);
        draw_cross(&mut img, DVec2::new(f64::NAN, 1.0), 3.0, [255, 0, 0]);
        draw_border(&mut img, 2, [255, 0, 0]);
        assert_eq!(img.get_pixel(1, 5).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(10, 8).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(10, 7).0, [7, 7, 7]);
        draw_quad(&mut img, &Quad::from_rect(4.0, 3.0, 6.0, 3.0), [0, 0, 255]);
        assert_eq!(img.get_pixel(7, 3).0, [0, 0, 255]);
        assert_eq!(img.get_pixel(7, 5).0, [7, 7, 7]);
    }
}
