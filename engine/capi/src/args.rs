//! Reading the caller's arguments: configuration strings, input arrays, optional outputs and
//! caller-owned result arrays, each NULL-checked with a message naming the argument.
use std::ffi::{c_char, CStr};

use crate::error::{Fail, REGTRACK_BUFFER_TOO_SMALL};

/// The NUL-terminated UTF-8 string `config`.
///
/// # Safety
/// `config` must be NULL or a NUL-terminated string.
pub(crate) unsafe fn read_config<'a>(config: *const c_char) -> Result<&'a str, Fail> {
    if config.is_null() {
        return Err(Fail::null("config"));
    }
    // SAFETY: the caller's contract.
    let c = unsafe { CStr::from_ptr(config) };
    c.to_str().map_err(|e| Fail::arg(format!("config is not UTF-8: {e}")))
}

/// The `n` values at `p` (NULL only when `n` is 0).
///
/// # Safety
/// `p` must point to `n` readable values or be NULL.
pub(crate) unsafe fn slice_in<'a, T>(p: *const T, n: usize, arg: &str) -> Result<&'a [T], Fail> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Fail::null(arg));
    }
    if n.checked_mul(size_of::<T>()).is_none_or(|b| b > isize::MAX as usize) {
        return Err(Fail::arg(format!("{arg}: {n} values do not fit in memory")));
    }
    // SAFETY: the caller's contract; the size fits in isize (checked).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Writes `v` to the optional output `p` (nothing when it is NULL).
///
/// # Safety
/// `p` must be NULL or writable.
pub(crate) unsafe fn out<T>(p: *mut T, v: T) {
    if !p.is_null() {
        // SAFETY: the caller's contract.
        unsafe { p.write(v) };
    }
}

/// Writes `items` to `out[..capacity]` and their number to `*count`; too many: nothing written,
/// `REGTRACK_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `out` must point to `capacity` writable `T`s (or be NULL when `capacity` is 0); `count`
/// writable.
pub(crate) unsafe fn fill<T>(
    out: *mut T,
    capacity: usize,
    count: *mut usize,
    items: impl ExactSizeIterator<Item = T>,
) -> Result<(), Fail> {
    // SAFETY: the caller's contract.
    let count = unsafe { count.as_mut() }.ok_or_else(|| Fail::null("count"))?;
    *count = items.len();
    if items.len() > capacity {
        return Err(Fail::new(
            REGTRACK_BUFFER_TOO_SMALL,
            format!("{} entries do not fit in capacity {capacity}", items.len()),
        ));
    }
    if items.len() > 0 && out.is_null() {
        return Err(Fail::null("out"));
    }
    for (i, item) in items.enumerate() {
        // SAFETY: i < len <= capacity entries at `out` (contract).
        unsafe { out.add(i).write(item) };
    }
    Ok(())
}
