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
