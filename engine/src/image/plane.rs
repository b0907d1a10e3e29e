//! A single-channel `f32` image, row-major, stride = width.
use regtrack_kernels::ImageView;

use crate::error::{Error, Result};

/// A single-channel `f32` image; pixel `(x, y)` is `data[y * width + x]`, pixel centres at
/// integer coordinates. Intensities use the 8-bit scale (0..255) whatever the source depth.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Plane {
    /// Wraps `data`, checking the size (at least 2×2, `data.len() == width * height`) and that
    /// every pixel is finite.
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Result<Self> {
        if width < 2 || height < 2 {
            return Err(Error::InvalidImage(format!("{width}x{height} is smaller than 2x2")));
        }
        if data.len() != width * height {
            return Err(Error::InvalidImage(format!(
                "{} values for a {width}x{height} image ({} expected)",
                data.len(),
                width * height
            )));
        }
        if width.checked_mul(height).is_none_or(|n| n > i32::MAX as usize) {
            return Err(Error::InvalidImage(format!("{width}x{height} is too large")));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::InvalidImage(format!("pixel ({}, {}) is {}", i % width, i / width, data[i])));
        }
        Ok(Self { width, height, data })
    }

    /// A plane whose pixel `(x, y)` is `f(x, y)`.
    ///
    /// # Panics
    /// If the size is below 2×2 or `f` returns a non-finite value.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let data = (0..width * height).map(|i| f(i % width, i / width)).collect();
        Self::new(width, height, data).expect("Plane::from_fn: invalid size or non-finite value")
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Pixel values, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    /// The value of pixel `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside the image");
        self.data[y * self.width + x]
    }
    /// The kernel view of this plane.
    pub fn view(&self) -> ImageView<'_> {
        ImageView::new(&self.data, self.width, self.height, self.width)
    }
    /// The pixels, for filters that work in place (they keep every value finite).
    pub(crate) fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }
    /// Builds a plane from data known to be valid (internal filters).
    pub(crate) fn from_parts(width: usize, height: usize, data: Vec<f32>) -> Self {
        debug_assert_eq!(data.len(), width * height);
        Self { width, height, data }
    }
}
