//! # regtrack's C ABI
//!
//! `include/regtrack.h` (generated from this crate by cbindgen; `tests/header.rs` fails when
//! the committed header differs from the code) declares it; link `libregtrack_c.a` (static) or
//! `libregtrack_c.so` (shared). Two objects, each behind a handle:
//!
//! * `regtrack_points`: the `klt` point tracker of a SLAM / VIO front end, made from a
//!   configuration string `klt[,option...]` (`regtrack_core::points::PointTracks`).
//! * `regtrack_batch`: patches tracked by any tracker of the spec grammar (`esm/ncc`, `lmes`,
//!   `pffc`, ...; `regtrack_core::composite::PatchTracks`).
//!
//! Both take frames as `regtrack_image` (pointer, width, height, stride in bytes, 8-bit or
//! float gray), and both follow one protocol: `*_next_frame` (the first frame only becomes the
//! current one), add and remove points or patches on the current frame, read results into
//! caller-owned arrays.
//!
//! **Errors.** Every function returns a `regtrack_status`; on failure
//! `regtrack_last_error` has the message (per thread). No Rust panic crosses the boundary: it
//! is caught and returned as `REGTRACK_INTERNAL_ERROR`. Handles are numbers, not pointers, so a
//! freed, zeroed or made-up handle is an error (`REGTRACK_INVALID_HANDLE`), never a crash.
//!
//! **Threads.** Every function may be called from any thread. Calls on different handles run
//! in parallel; calls on one handle from several threads are serialised by the handle's lock
//! (safe, but they wait for each other). The trackers use regtrack's rayon thread pool inside
//! an update unless the configuration says `par=seq` (point trackers). The last error message
//! is the calling thread's own.
#![deny(missing_docs)]

mod args;
mod error;
mod handle;
mod image;
mod patches;
mod points;

pub use error::regtrack_status::*;
pub use error::{regtrack_last_error, regtrack_status, regtrack_status_name};
pub use image::{regtrack_image, REGTRACK_F32, REGTRACK_U8};
pub use patches::*;
pub use points::*;

/// The library's version, `"MAJOR.MINOR.PATCH"`, as a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn regtrack_version() -> *const std::ffi::c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}
