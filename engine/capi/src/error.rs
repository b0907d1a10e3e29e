//! Status codes, the thread's last error message, and the guard every exported function runs
//! its body in: a Rust error becomes a status code and a message, and a panic is caught at the
//! boundary (it never unwinds into C) and becomes `REGTRACK_INTERNAL_ERROR`.
use std::cell::RefCell;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use regtrack_core::{Error, ErrorKind};

/// What a `regtrack_*` function returns: `REGTRACK_OK`, or why it failed (the message is then
/// `regtrack_last_error`'s).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum regtrack_status {
    /// Success.
    REGTRACK_OK = 0,
    /// A pointer argument that must not be NULL was NULL.
    REGTRACK_NULL_POINTER = 1,
    /// A handle that was freed, never created, or is of the other kind.
    REGTRACK_INVALID_HANDLE = 2,
    /// An argument out of range: a size, stride or pixel format, a point or corners that are
    /// not finite or not on the image, a degenerate quad.
    REGTRACK_INVALID_ARGUMENT = 3,
    /// The configuration string does not parse or names an unsupported combination.
    REGTRACK_INVALID_CONFIG = 4,
    /// The frame is unusable: too small, non-finite pixels, or another size than the current
    /// frame.
    REGTRACK_INVALID_IMAGE = 5,
    /// The call needs a frame first (`regtrack_*_next_frame`).
    REGTRACK_NO_FRAME = 6,
    /// The point or patch id names no live point or patch of this handle.
    REGTRACK_UNKNOWN_ID = 7,
    /// The caller's array is too short; the count argument has the length needed.
    REGTRACK_BUFFER_TOO_SMALL = 8,
    /// The tracker cannot start on this patch (textureless: no contrast or a singular Hessian).
    REGTRACK_TEXTURELESS = 9,
    /// A bug in regtrack, caught at the boundary (a Rust panic); the handle it happened on may
    /// be unusable and should be freed.
    REGTRACK_INTERNAL_ERROR = 10,
}

pub use regtrack_status::*;

/// A failed call: its status and message.
#[derive(Debug)]
pub(crate) struct Fail {
    pub status: regtrack_status,
    pub message: String,
}

impl Fail {
    pub fn new(status: regtrack_status, message: impl Into<String>) -> Self {
        Self { status, message: message.into() }
    }

    /// `REGTRACK_NULL_POINTER` naming the argument.
    pub fn null(arg: &str) -> Self {
        Self::new(REGTRACK_NULL_POINTER, format!("{arg} is NULL"))
    }

    /// `REGTRACK_INVALID_ARGUMENT`.
    pub fn arg(message: impl Into<String>) -> Self {
        Self::new(REGTRACK_INVALID_ARGUMENT, message)
    }
}

impl From<Error> for Fail {
    /// The engine's error with the status code of its kind.
    fn from(e: Error) -> Self {
        let status = match e.kind() {
            ErrorKind::Config => REGTRACK_INVALID_CONFIG,
            ErrorKind::Image => REGTRACK_INVALID_IMAGE,
            ErrorKind::Argument => REGTRACK_INVALID_ARGUMENT,
            ErrorKind::NoFrame => REGTRACK_NO_FRAME,
            ErrorKind::UnknownId => REGTRACK_UNKNOWN_ID,
            ErrorKind::Textureless => REGTRACK_TEXTURELESS,
            // The C ABI reads and writes no files.
            ErrorKind::File => REGTRACK_INTERNAL_ERROR,
        };
        Fail::new(status, e.to_string())
    }
}

thread_local! {
    /// The message of this thread's last failed call.
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Runs `body`, turning its error or panic into a status code and this thread's last error.
pub(crate) fn guard(name: &str, body: impl FnOnce() -> Result<(), Fail>) -> regtrack_status {
    let fail = match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => return REGTRACK_OK,
        Ok(Err(f)) => f,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Fail::new(REGTRACK_INTERNAL_ERROR, format!("internal error (a bug in regtrack, please report it): {what}"))
        }
    };
    LAST_ERROR.with(|m| *m.borrow_mut() = format!("{name}: {}", fail.message));
    fail.status
}

/// The message of the last call on this thread that failed, as a NUL-terminated UTF-8
/// string, into `buf` (`len` bytes; the message is cut to fit, never mid-character). Returns
/// the message's full length in bytes without the NUL, so a caller can size the buffer; `buf`
/// may be NULL when `len` is 0. An empty string when no call has failed on this thread.
///
/// # Safety
/// `buf` must be NULL or point to `len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn regtrack_last_error(buf: *mut c_char, len: usize) -> usize {
    LAST_ERROR.with(|m| {
        let m = m.borrow();
        if !buf.is_null() && len > 0 {
            let mut n = m.len().min(len - 1);
            while !m.is_char_boundary(n) {
                n -= 1;
            }
            // SAFETY: the caller gives `len` writable bytes at `buf`; n + 1 <= len.
            unsafe {
                std::ptr::copy_nonoverlapping(m.as_ptr(), buf.cast::<u8>(), n);
                *buf.add(n) = 0;
            }
        }
        m.len()
    })
}

/// The name of a status code (`"REGTRACK_OK"`, ...) as a static NUL-terminated string;
/// `"REGTRACK_UNKNOWN_STATUS"` for a value that is none.
#[no_mangle]
pub extern "C" fn regtrack_status_name(status: i32) -> *const c_char {
    let s: &CStr = match status {
        0 => c"REGTRACK_OK",
        1 => c"REGTRACK_NULL_POINTER",
        2 => c"REGTRACK_INVALID_HANDLE",
        3 => c"REGTRACK_INVALID_ARGUMENT",
        4 => c"REGTRACK_INVALID_CONFIG",
        5 => c"REGTRACK_INVALID_IMAGE",
        6 => c"REGTRACK_NO_FRAME",
        7 => c"REGTRACK_UNKNOWN_ID",
        8 => c"REGTRACK_BUFFER_TOO_SMALL",
        9 => c"REGTRACK_TEXTURELESS",
        10 => c"REGTRACK_INTERNAL_ERROR",
        _ => c"REGTRACK_UNKNOWN_STATUS",
    };
    s.as_ptr()
}
