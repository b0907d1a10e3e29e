//! Frames as a C program has them: a pointer to gray pixels, a width, a height and a row stride
//! in bytes, 8-bit (`REGTRACK_U8`) or float (`REGTRACK_F32`, in the 8-bit scale 0..255, any
//! alignment). The pixels are read once into the engine's own `f32` plane; the caller's buffer
//! is not kept.
use std::ffi::c_void;

use regtrack_core::Plane;

use crate::error::Fail;

/// 8-bit gray pixels, one byte each.
pub const REGTRACK_U8: u32 = 0;
/// 32-bit float gray pixels (native byte order) in the 8-bit intensity scale 0..255.
pub const REGTRACK_F32: u32 = 1;

/// A gray frame in the caller's memory.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct regtrack_image {
    /// The first pixel of the first row.
    pub data: *const c_void,
    /// Pixels per row (at least 2).
    pub width: u32,
    /// Rows (at least 2).
    pub height: u32,
    /// Bytes from one row's start to the next (at least `width` × the pixel size).
    pub stride: usize,
    /// `REGTRACK_U8` or `REGTRACK_F32`.
    pub format: u32,
}

/// The frame `image` points to, copied into a plane (every check before the first byte is
/// read).
///
/// # Safety
/// `image` must be NULL or point to a `regtrack_image` whose `data` is NULL or holds `height`
/// rows of `stride` bytes (the last row `width` pixels).
pub(crate) unsafe fn read_image(image: *const regtrack_image) -> Result<Plane, Fail> {
    // SAFETY: the caller's contract.
    let im = unsafe { image.as_ref() }.ok_or_else(|| Fail::null("image"))?;
    if im.data.is_null() {
        return Err(Fail::null("image->data"));
    }
    let size = match im.format {
        REGTRACK_U8 => 1,
        REGTRACK_F32 => 4,
        f => return Err(Fail::arg(format!("image->format {f}: expected REGTRACK_U8 (0) or REGTRACK_F32 (1)"))),
    };
    let (w, h) = (im.width as usize, im.height as usize);
    if w < 2 || h < 2 {
        return Err(Fail::arg(format!("image is {w}x{h}: at least 2x2")));
    }
    let row = w * size;
    if im.stride < row {
        return Err(Fail::arg(format!("image->stride {} is less than width x pixel size = {row} bytes", im.stride)));
    }
    if (h - 1).checked_mul(im.stride).and_then(|n| n.checked_add(row)).is_none_or(|n| n > isize::MAX as usize) {
        return Err(Fail::arg(format!("image of {h} rows of stride {} does not fit in memory", im.stride)));
    }
    let mut data = Vec::with_capacity(w * h);
    let base = im.data.cast::<u8>();
    for y in 0..h {
        // SAFETY: row y lies within the caller's buffer (contract), and within isize (checked).
        let bytes = unsafe { std::slice::from_raw_parts(base.add(y * im.stride), row) };
        if size == 1 {
            data.extend(bytes.iter().map(|&b| f32::from(b)));
        } else {
            data.extend(bytes.chunks_exact(4).map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])));
        }
    }
    Plane::new(w, h, data).map_err(Fail::from)
}
