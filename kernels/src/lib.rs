//! # regtrack-kernels
//!
//! Pure, allocation-free kernels for registration-based tracking over struct-of-arrays slices.
//! Every kernel `op` comes as a pair in the same file:
//!
//! * `op_scalar`: the plain loop that *is* the specification;
//! * `op`: the `wide::f32x8` version used by the engine.
//!
//! The SIMD version processes whole groups of [`LANES`] elements and hands any remainder to the
//! scalar reference, so callers may pass any length (the engine pads its buffers to a multiple of
//! [`LANES`], so in practice there is no tail).
//!
//! ## Instruction set
//! `wide` selects its code path at **compile time** from the enabled target features: the
//! default `x86_64` build uses SSE2 (an `f32x8` is two `f32x4` halves), a build with
//! `RUSTFLAGS="-C target-cpu=x86-64-v3"` (or `native`) uses AVX2 + FMA. There is no runtime
//! dispatch. The feature `force-scalar` routes every public `op` to `op_scalar`, so the scalar
//! reference can be run end to end.
//!
//! ## Numerical contract
//! SIMD and scalar results may differ in the last bits (fused multiply-add only with FMA,
//! different summation order in reductions); tests compare them by relative tolerance.
#![deny(missing_docs)]

pub mod grid;
pub mod lincomb;
pub mod pixelwise;
pub mod projective;
pub mod reduce;
pub mod residual;
pub mod sample;
pub mod sd;
pub mod stats;
pub mod warp;
pub mod window;

#[cfg(test)]
pub(crate) mod testutil;

/// Number of `f32` lanes of the SIMD type the kernels use (`wide::f32x8`).
pub const LANES: usize = 8;

/// `n` rounded up to a multiple of [`LANES`].
///
/// ```
/// assert_eq!(regtrack_kernels::pad_to_lanes(2500), 2504);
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

/// True when the crate was built with the `force-scalar` feature, i.e. every public kernel
/// runs its scalar reference.
pub const FORCE_SCALAR: bool = cfg!(feature = "force-scalar");

/// A short description of the instruction set the SIMD kernels were compiled for.
pub fn simd_backend() -> &'static str {
    if FORCE_SCALAR {
        "scalar (force-scalar feature)"
    } else if cfg!(all(target_feature = "avx2", target_feature = "fma")) {
        "avx2+fma"
    } else if cfg!(target_feature = "avx") {
        "avx"
    } else if cfg!(target_feature = "sse2") {
        "sse2"
    } else {
        "portable fallback"
    }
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
    /// The value of pixel `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside the image");
        self.data[y * self.stride + x]
    }
}
