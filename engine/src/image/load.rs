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
    let img = decode_file(path)?;
    decode_gray(&img).map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })
}

/// Reads and decodes a whole image file. A file that does not decode completely is an error:
/// the decoders fill a truncated JPEG's missing rows with gray and report success, so a JPEG
/// whose last scan has no end-of-image marker after it is refused here.
fn decode_file(path: &Path) -> Result<DynamicImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let reader = image::ImageReader::new(std::io::Cursor::new(&bytes[..]))
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    if reader.format() == Some(image::ImageFormat::Jpeg) && !jpeg_is_complete(&bytes) {
        return Err(Error::Decode {
            path: path.into(),
            msg: "truncated JPEG: no end-of-image marker after the last scan".into(),
        });
    }
    reader.decode().map_err(|e| Error::Decode { path: path.into(), msg: e.to_string() })
}

/// Whether a JPEG stream has an end-of-image marker (`FF D9`) after its last start-of-scan
/// (`FF DA`). Inside entropy-coded data `FF` is always followed by `00` or a restart marker, so
/// an `FF D9` there is the real end; an embedded thumbnail's markers all come before the main
/// image's scans.
pub fn jpeg_is_complete(bytes: &[u8]) -> bool {
    let last_sos = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    match last_sos {
        Some(s) => bytes[s..].windows(2).any(|w| w == [0xFF, 0xD9]),
        None => false,
    }
}

/// Loads an image file as three colour planes (R, G, B) on the 8-bit scale; gray images give
/// three equal planes. Errors name the file.
pub fn load_rgb(path: impl AsRef<Path>) -> Result<[Plane; 3]> {
    let path = path.as_ref();
    let img = decode_file(path)?;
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
        // Truncated files: the JPEG decoder alone would return a partly gray image.
        let img = image::GrayImage::from_fn(64, 48, |x, y| Luma([((x * 7 + y * 13) % 251) as u8]));
        for (name, format) in [("cut.jpg", image::ImageFormat::Jpeg), ("cut.png", image::ImageFormat::Png)] {
            let mut bytes = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut bytes), format).unwrap();
            let whole = dir.join(format!("whole-{name}"));
            std::fs::write(&whole, &bytes).unwrap();
            load_gray(&whole).unwrap();
            let cut = dir.join(name);
            std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
            let e = load_gray(&cut).unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
            assert!(load_rgb(&cut).is_err());
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
