//! Mosaics, the thesis's first use case of registration-based tracking (§7.5, Ch. 10): the
//! frames of a moving camera, each mapped into the first frame's coordinates by the chain of
//! frame-to-frame homographies a tracker measured, warped into one canvas and averaged where
//! they overlap.
use glam::{DMat3, DVec2};

use crate::error::{Error, Result};
use crate::geometry::{project, Quad};
use crate::image::Plane;
use crate::synth::bilinear_or_zero;

/// A canvas in mosaic coordinates (the first frame's pixel grid, extended), accumulating frames.
#[derive(Clone, Debug)]
pub struct Mosaic {
    /// Mosaic coordinates of the canvas pixel (0, 0).
    origin: DVec2,
    width: usize,
    height: usize,
    sum: Vec<f32>,
    count: Vec<u16>,
}

/// The smallest and largest coordinates of `q`'s corners.
fn bounds(q: &Quad) -> (DVec2, DVec2) {
    q.0.iter()
        .fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(lo, hi), &p| (lo.min(p), hi.max(p)))
}

impl Mosaic {
    /// A canvas that covers every `frame_size` frame mapped by `to_mosaic` (frame → mosaic
    /// coordinates), at most `max_pixels` pixels (errors: no warp, a non-finite or degenerate
    /// warp, a canvas larger than that: a chain that drifted away).
    pub fn covering(frame_size: (usize, usize), to_mosaic: &[DMat3], max_pixels: usize) -> Result<Self> {
        if to_mosaic.is_empty() {
            return Err(Error::InvalidArgument("a mosaic needs at least one frame".into()));
        }
        let frame = Quad::frame(frame_size.0, frame_size.1);
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for m in to_mosaic {
            let mapped = frame.warped(m);
            if !mapped.is_finite() {
                return Err(Error::InvalidArgument(format!(
                    "a frame-to-mosaic warp maps the frame corners to {mapped}"
                )));
            }
            let (l, h) = bounds(&mapped);
            (lo, hi) = (lo.min(l), hi.max(h));
        }
        let (origin, size) = (lo.floor(), (hi.ceil() - lo.floor()) + 1.0);
        if size.x * size.y > max_pixels as f64 {
            return Err(Error::InvalidArgument(format!(
                "the frames span {} x {} px, more than {max_pixels} pixels (a drifting chain of warps?)",
                size.x, size.y
            )));
        }
        let (width, height) = (size.x as usize, size.y as usize);
        Ok(Self { origin, width, height, sum: vec![0.0; width * height], count: vec![0; width * height] })
    }

    /// Canvas width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Mosaic coordinates of the canvas pixel (0, 0).
    pub fn origin(&self) -> DVec2 {
        self.origin
    }

    /// Adds `frame`, mapped into the mosaic by `to_mosaic`: every canvas pixel whose preimage
    /// lies on the frame gets the frame's bilinear value there.
    pub fn add(&mut self, frame: &Plane, to_mosaic: &DMat3) {
        let to_canvas = DMat3::from_translation(-self.origin) * *to_mosaic;
        let back = to_canvas.inverse();
        let (fw, fh) = (frame.width() as f64, frame.height() as f64);
        let (lo, hi) = bounds(&Quad::frame(frame.width(), frame.height()).warped(&to_canvas));
        let x0 = lo.x.floor().max(0.0) as usize;
        let y0 = lo.y.floor().max(0.0) as usize;
        let x1 = (hi.x.ceil().max(0.0) as usize).min(self.width - 1);
        let y1 = (hi.y.ceil().max(0.0) as usize).min(self.height - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = project(&back, DVec2::new(x as f64, y as f64));
                if p.x >= 0.0 && p.y >= 0.0 && p.x <= fw - 1.0 && p.y <= fh - 1.0 {
                    let i = y * self.width + x;
                    self.sum[i] += bilinear_or_zero(frame, p);
                    self.count[i] = self.count[i].saturating_add(1);
                }
            }
        }
    }

    /// The mosaic: each pixel the mean of the frames that cover it, 0 where none does.
    pub fn to_plane(&self) -> Plane {
        Plane::from_fn(self.width, self.height, |x, y| {
            let i = y * self.width + x;
            if self.count[i] == 0 {
                0.0
            } else {
                self.sum[i] / f32::from(self.count[i])
            }
        })
    }

    /// The fraction of canvas pixels covered by a frame.
    pub fn coverage(&self) -> f64 {
        self.count.iter().filter(|&&c| c > 0).count() as f64 / self.count.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::warp_to;

    #[test]
    fn frames_of_known_warps_rebuild_the_image() {
        let src =
            Plane::from_fn(120, 90, |x, y| ((x as f32) * 0.3).sin() * 50.0 + ((y as f32) * 0.2).cos() * 50.0 + 128.0);
        // Two views: the left and the right part of the image; view → source is a shift.
        let views = [DMat3::from_translation(DVec2::new(0.0, 10.0)), DMat3::from_translation(DVec2::new(50.0, 12.0))];
        let frames: Vec<Plane> = views.iter().map(|v| warp_to(&src, &v.inverse(), 70, 60)).collect();
        // Frame k → mosaic (the first frame's coordinates): view_0⁻¹ · view_k.
        let warps: Vec<DMat3> = views.iter().map(|v| views[0].inverse() * *v).collect();
        let mut m = Mosaic::covering((70, 60), &warps, 1 << 20).unwrap();
        assert_eq!(m.size(), (120, 62));
        assert_eq!(m.origin(), DVec2::ZERO);
        for (f, w) in frames.iter().zip(&warps) {
            m.add(f, w);
        }
        let out = m.to_plane();
        // Mosaic (x, y) is source (x, y + 10); integer shifts keep the rounded source values.
        for (x, y) in [(5, 5), (60, 30), (110, 50)] {
            assert_eq!(out.at(x, y), src.at(x, y + 10).round(), "({x}, {y})");
        }
        assert_eq!(out.at(110, 0), 0.0, "not covered: the second view starts 2 px lower");
        assert!(m.coverage() > 0.97 && m.coverage() < 1.0);
        let far = [DMat3::IDENTITY, DMat3::from_translation(DVec2::new(1e6, 0.0))];
        assert!(Mosaic::covering((70, 60), &far, 1 << 20).unwrap_err().to_string().contains("drifting"));
    }
}
