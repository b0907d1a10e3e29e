//! Loading 8/16-bit gray and RGB(A) images through the `image` crate into `f32` planes on the
//! 8-bit intensity scale (16-bit values are divided by 257, float images multiplied by 255).
use std::path::Path;

use image::DynamicImage;

use super::Plane;
use crate::error::{Error, Result};

/// ITU-R BT.601 luma of an RGB triple (the weights OpenCV's `cvtColor` uses).
pub fn luma(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
}

/// Loads an image file (any format the build supports: PNG, JPEG, BMP, PNM, TIFF) as a
/// grayscale plane. Errors name the file.
pub fn load_gray(path: impl AsRef<Path>) -> Result<Plane> {
    let path = path.as_ref();
    let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader.with_guessed_format().map_err(|e| Error::io(path, e))?;
    let img = reader.decode().map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })?;
    decode_gray(&img).map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })
}

/// Loads an image file as three colour planes (R, G, B) on the 8-bit scale; gray images give
/// three equal planes. Errors name the file.
pub fn load_rgb(path: impl AsRef<Path>) -> Result<[Plane; 3]> {
    let path = path.as_ref();
    let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader.with_guessed_format().map_err(|e| Error::io(path, e))?;
    let img = reader.decode().map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })?;
    decode_rgb(&img).map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })
}

/// Converts a decoded image to three colour planes on the 8-bit scale.
pub fn decode_rgb(img: &DynamicImage) -> Result<[Plane; 3]> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let rgb = img.to_rgb32f();
    let raw = rgb.as_raw();
    let plane = |c: usize| Plane::new(w, h, raw.chunks_exact(3).map(|p| 255.0 * p[c]).collect());
    Ok([plane(0)?, plane(1)?, plane(2)?])
}

/// Decodes an in-memory encoded image (e.g. one embedded in the binary) as a grayscale plane.
pub fn load_gray_from_memory(bytes: &[u8]) -> Result<Plane> {
    let img =
        image::load_from_memory(bytes).map_err(|e| Error::Decode { path: "<memory>".into(), msg: e.to_string() })?;
    decode_gray(&img)
}

/// Converts a decoded image to a grayscale plane on the 8-bit scale.
pub fn decode_gray(img: &DynamicImage) -> Result<Plane> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data: Vec<f32> = match img {
        DynamicImage::ImageLuma8(g) => g.as_raw().iter().map(|&v| v as f32).collect(),
        DynamicImage::ImageLuma16(g) => g.as_raw().iter().map(|&v| v as f32 / 257.0).collect(),
        DynamicImage::ImageRgb8(c) => {
            c.as_raw().chunks_exact(3).map(|p| luma(p[0] as f32, p[1] as f32, p[2] as f32)).collect()
        }
        other => other.to_rgb32f().as_raw().chunks_exact(3).map(|p| 255.0 * luma(p[0], p[1], p[2])).collect(),
    };
    Plane::new(w, h, data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, Luma, Rgb};

    #[test]
    fn gray16_and_rgb8_map_to_the_8bit_scale() {
        let g16: ImageBuffer<Luma<u16>, _> = ImageBuffer::from_raw(2, 2, vec![0u16, 257, 65535, 25700]).unwrap();
        let p = decode_gray(&DynamicImage::ImageLuma16(g16)).unwrap();
        assert_eq!(p.data(), &[0.0, 1.0, 255.0, 100.0]);
        let rgb: ImageBuffer<Rgb<u8>, _> =
            ImageBuffer::from_raw(2, 2, vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 10, 10]).unwrap();
        let p = decode_gray(&DynamicImage::ImageRgb8(rgb)).unwrap();
        let want = [0.299 * 255.0, 0.587 * 255.0, 0.114 * 255.0, 10.0];
        for (a, b) in p.data().iter().zip(want) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn missing_and_corrupt_files_are_errors_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("regtrack-load-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = dir.join("nope.png");
        let e = load_gray(&missing).unwrap_err().to_string();
        assert!(e.contains("nope.png"), "{e}");
        let corrupt = dir.join("corrupt.png");
        std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
        let e = load_gray(&corrupt).unwrap_err().to_string();
        assert!(e.contains("corrupt.png") && e.contains("decode"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
