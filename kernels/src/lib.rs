//! # regtrack-kernels
//!
//! Pure, allocation-free kernels for registration-based tracking over struct-of-arrays slices.
//! Every kernel `op` comes as a pair in the same file:
//!
//! * `op_scalar`: the plain loop that *is* the specification;
//! * `op`: the SIMD version used by the engine, on the path chosen at run time (below).
//!
//! The SIMD version processes whole vectors and hands any remainder to the scalar reference, so
//! callers may pass any length; the engine pads its buffers to a multiple of [`LANES`], the
//! widest vector, so in practice there is no tail.
//!
//! ## Instruction set
//! Every SIMD kernel is written once, generic over the path (`simd`), and compiled for each:
//! the baseline (SSE2 on x86-64, `wide`'s portable code elsewhere), AVX2 + FMA and AVX-512.
//! The path is chosen at **run time**, once per process ([`isa`]): the fastest the CPU supports,
//! or the one the environment variable `REGTRACK_SIMD` names. Each kernel `op` also comes as
//! `op_on(isa, ...)`, which runs a given path (the tests compare every supported path with the
//! scalar reference that way).
//!
//! ## Numerical contract
//! SIMD and scalar results may differ in the last bits (fused multiply-add on AVX2 and AVX-512,
//! different summation order in reductions); tests compare them by relative tolerance.
#![deny(missing_docs)]

pub mod bspline;
pub mod convolve;
pub mod grid;
pub mod histogram;
pub mod isa;
pub mod lincomb;
pub mod local_kld;
pub mod moments;
pub mod mutual;
pub mod nearest;
pub mod pixelwise;
pub mod projective;
pub mod reduce;
pub mod residual;
pub mod sample;
pub mod sd;
pub(crate) mod simd;
pub mod stats;
pub mod warp;
pub mod window;

#[cfg(test)]
pub(crate) mod testutil;

/// Lanes of the widest vector (AVX-512: 16 `f32`). Buffers padded to a multiple of it have no
/// tail on any path.
pub const LANES: usize = 16;

/// `n` rounded up to a multiple of [`LANES`].
///
/// ```
/// assert_eq!(regtrack_kernels::pad_to_lanes(2500), 2512);
/// assert_eq!(regtrack_kernels::pad_to_lanes(16), 16);
/// ```
pub const fn pad_to_lanes(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// Whether an accumulating kernel overwrites its output or adds to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accum {
    /// `out = result`.
    Replace,
    /// `out += result`.
    Add,
}

/// The name of the path the kernels run on in this process (`scalar`, `sse2`, `avx2`,
/// `avx512`): [`isa::active`].
pub fn simd_backend() -> &'static str {
    isa::active().name()
}

/// A read-only view of a single-channel `f32` image, row-major with a row stride.
///
/// Pixel `(x, y)` is `data[y * stride + x]`; pixel centres sit at integer coordinates. The
/// fields are private so that the invariant checked by [`ImageView::new`] always holds.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    data: &'a [f32],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// Creates a view, checking that `data` covers `height` rows of `stride` elements.
    ///
    /// # Panics
    /// If `width < 2`, `height < 2`, `stride < width`, or `data` is too short, or if the image
    /// has more than `i32::MAX` pixels.
    pub fn new(data: &'a [f32], width: usize, height: usize, stride: usize) -> Self {
        assert!(width >= 2 && height >= 2, "image must be at least 2x2");
        assert!(stride >= width, "stride must be at least the width");
        assert!(data.len() >= (height - 1) * stride + width, "image data too short");
        assert!(height * stride <= i32::MAX as usize, "image too large");
        Self { data, width, height, stride }
    }

    /// Pixel values, row-major.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Row stride in elements.
    pub fn stride(&self) -> usize {
        self.stride
    }
    /// The part of the image from pixel `(x, y)` to its bottom-right corner: pixel `(0, 0)` of
    /// the result is pixel `(x, y)` of `self`, with the same stride.
    ///
    /// Points sampled in a sub-view are small numbers when `(x, y)` is near them, and the
    /// `f32` resolution of a coordinate is that of its size: 3.8e-6 px at 32-64 px against
    /// 3.05e-5 px at 256-512 px.
    ///
    /// # Panics
    /// If `x > width - 2` or `y > height - 2` (the result must be at least 2×2).
    pub fn sub_view(&self, x: usize, y: usize) -> ImageView<'a> {
        assert!(
            x + 2 <= self.width && y + 2 <= self.height,
            "sub-view from ({x}, {y}) of a {}x{} image",
            self.width,
            self.height
        );
        Self {
            data: &self.data[y * self.stride + x..],
            width: self.width - x,
            height: self.height - y,
            stride: self.stride,
        }
    }

    /// The image without a band `k` pixels wide along each of its four edges: pixel `(0, 0)`
    /// of the result is pixel `(k, k)` of `self`, and points within `k` px of an edge fall
    /// outside it (the forward search methods sample the current image's gradient only where
    /// its stencil reads the image, not its border policy).
    ///
    /// # Panics
    /// If the result would be smaller than 2×2 (`2k + 2` > the width or the height).
    pub fn inset(&self, k: usize) -> ImageView<'a> {
        assert!(
            2 * k + 2 <= self.width && 2 * k + 2 <= self.height,
            "a {k} px inset of a {}x{} image",
            self.width,
            self.height
        );
        Self {
            data: &self.data[k * self.stride + k..],
            width: self.width - 2 * k,
            height: self.height - 2 * k,
            stride: self.stride,
        }
    }

    /// The value of pixel `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside the image");
        self.data[y * self.stride + x]
    }
}
