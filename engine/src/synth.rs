//! Synthetic sequences (thesis §8.1.1, first set "clean"; `evaluation.md` §1.4): frame 1 is the
//! source image; every later frame is the source warped by an independent random homography
//! obtained by perturbing each of the 8 coordinates of the original box with `N(0, σ²)` px and
//! solving the DLT. The whole image is warped with bilinear interpolation (inverse mapping;
//! pixels that map outside the source are 0) and quantised to 8 bits, as it is when saved.
use std::path::Path;

use glam::{DMat3, DVec2};
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::{Error, Result};
use crate::geometry::{homography_from_quads, project, Quad};
use crate::image::Plane;
use crate::io::{write_atomic, write_corners, CornerRow};

/// A generated sequence: frames and their ground-truth corners.
#[derive(Clone, Debug)]
pub struct SyntheticSequence {
    /// The frames (8-bit values stored as `f32`).
    pub frames: Vec<Plane>,
    /// Ground-truth corners per frame.
    pub ground_truth: Vec<Quad>,
}

/// The default object box of an image: centred, half its width and height.
pub fn default_box(width: usize, height: usize) -> Quad {
    let (w, h) = (width as f64, height as f64);
    Quad::from_rect((w / 4.0).round(), (h / 4.0).round(), (w / 2.0).round(), (h / 2.0).round())
}

/// A standard normal sample by the Box-Muller transform.
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let u2 = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `src` warped by the homography `g` (source → destination): `out(x) = src(g⁻¹ x)`, bilinear,
/// 0 outside the source, rounded and clamped to 0..=255.
pub fn warp_image(src: &Plane, g: &DMat3) -> Plane {
    let inv = g.inverse();
    let (w, h) = (src.width(), src.height());
    Plane::from_fn(w, h, |x, y| {
        let p = project(&inv, DVec2::new(x as f64, y as f64));
        bilinear_or_zero(src, p).round().clamp(0.0, 255.0)
    })
}

fn bilinear_or_zero(src: &Plane, p: DVec2) -> f32 {
    let (w, h) = (src.width() as f64, src.height() as f64);
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0) {
        return 0.0;
    }
    let x0 = p.x.floor().min(w - 2.0);
    let y0 = p.y.floor().min(h - 2.0);
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (x0, y0) = (x0 as usize, y0 as usize);
    let at = |x, y| src.at(x, y) as f64;
    let top = at(x0, y0) + fx * (at(x0 + 1, y0) - at(x0, y0));
    let bot = at(x0, y0 + 1) + fx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
    (top + fy * (bot - top)) as f32
}

/// Generates `n_frames` frames (frame 1 unwarped) with corner noise `sigma` px around `object`,
/// deterministically from `seed`.
pub fn generate(src: &Plane, object: &Quad, sigma: f64, n_frames: usize, seed: u64) -> Result<SyntheticSequence> {
    object.validate()?;
    if !(sigma.is_finite() && sigma >= 0.0) {
        return Err(Error::Config(format!("sigma = {sigma}: must be a non-negative number")));
    }
    if n_frames == 0 {
        return Err(Error::Config("the sequence needs at least one frame".into()));
    }
    let quantised = Plane::from_fn(src.width(), src.height(), |x, y| src.at(x, y).round().clamp(0.0, 255.0));
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut frames = vec![quantised.clone()];
    let mut gt = vec![*object];
    while frames.len() < n_frames {
        let perturbed = Quad(object.0.map(|c| c + DVec2::new(sigma * gaussian(&mut rng), sigma * gaussian(&mut rng))));
        // A draw that folds the quad is redrawn (only possible for sigma comparable to the box).
        let Ok(g) = homography_from_quads(object, &perturbed) else { continue };
        frames.push(warp_image(&quantised, &g));
        gt.push(perturbed);
    }
    Ok(SyntheticSequence { frames, ground_truth: gt })
}

/// Writes `seq` to `dir` as `frame00001.png`, ... and `groundtruth.txt` (MTF format); every
/// file is written atomically. Returns the frame file names.
pub fn write_sequence(dir: impl AsRef<Path>, seq: &SyntheticSequence) -> Result<Vec<String>> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut names = Vec::with_capacity(seq.frames.len());
    for (i, f) in seq.frames.iter().enumerate() {
        let name = format!("frame{:05}.png", i + 1);
        let bytes: Vec<u8> = f.data().iter().map(|&v| v.round().clamp(0.0, 255.0) as u8).collect();
        let img = image::GrayImage::from_raw(f.width() as u32, f.height() as u32, bytes).expect("size matches");
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| Error::io(dir.join(&name), std::io::Error::other(e)))?;
        write_atomic(dir.join(&name), &png)?;
        names.push(name);
    }
    let rows: Vec<CornerRow> =
        names.iter().zip(&seq.ground_truth).map(|(n, q)| CornerRow { frame: n.clone(), corners: Some(*q) }).collect();
    write_corners(dir.join("groundtruth.txt"), &rows)?;
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let v: Vec<f64> = (0..200_000).map(|_| gaussian(&mut rng)).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(m.abs() < 0.01 && (var - 1.0).abs() < 0.02, "mean {m} var {var}");
    }

    #[test]
    fn frames_are_deterministic_and_ground_truth_maps_the_box() {
        let src = Plane::from_fn(64, 48, |x, y| ((x * 7 + y * 3) % 50) as f32 * 5.0);
        let object = default_box(64, 48);
        let a = generate(&src, &object, 2.0, 4, 9).unwrap();
        let b = generate(&src, &object, 2.0, 4, 9).unwrap();
        assert_eq!(a.ground_truth, b.ground_truth);
        assert_eq!(a.frames[3], b.frames[3]);
        assert_eq!(a.ground_truth[0], object);
        assert_eq!(a.frames[0], src);
        let mean_shift: f64 = a.ground_truth[1..].iter().map(|q| q.alignment_error(&object)).sum::<f64>() / 3.0;
        assert!(mean_shift > 0.1 && mean_shift < 10.0);
        // A point of the source lands where the homography sends it.
        let g = homography_from_quads(&object, &a.ground_truth[1]).unwrap();
        let p = project(&g, DVec2::new(20.0, 20.0));
        let (px, py) = (p.x.round() as usize, p.y.round() as usize);
        let back = project(&g.inverse(), DVec2::new(px as f64, py as f64));
        assert!((a.frames[1].at(px, py) - bilinear_or_zero(&src, back).round()).abs() < 1e-3);
    }
}
