//! The point tracker (`regtrack_core::points::PointTracks`): `klt` tracks through a video with
//! numeric point ids, re-detection of Shi-Tomasi corners, results into caller-owned arrays.
use std::ffi::c_char;

use regtrack_core::points::{KltConfig, PointId, PointResult, PointStatus, PointTracks};
use regtrack_core::DVec2;

use crate::args::{fill, out, read_config, slice_in};
use crate::error::{guard, regtrack_status, Fail, REGTRACK_INVALID_CONFIG};
use crate::handle::Registry;
use crate::image::{read_image, regtrack_image};

static POINTS: Registry<PointTracks> = Registry::new("point tracker");

/// A point tracker's handle (a number, not a pointer: a freed or zeroed handle is detected).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct regtrack_points {
    /// The handle's id (0: none).
    pub id: u64,
}

/// How a point's last update ended (`regtrack_core::points::PointStatus`).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum regtrack_point_status {
    /// Tracked: every pyramid level converged.
    REGTRACK_POINT_CONVERGED = 0,
    /// Tracked: some level used all its iterations.
    REGTRACK_POINT_MAX_ITERATIONS = 1,
    /// Lost: the point left the image.
    REGTRACK_POINT_LEFT_IMAGE = 2,
    /// Lost: the window is too flat to track (minimum eigenvalue).
    REGTRACK_POINT_FLAT = 3,
    /// Lost: the estimate became NaN or infinite.
    REGTRACK_POINT_NON_FINITE = 4,
    /// Lost: the estimate moved by more than half a window within the finest level.
    REGTRACK_POINT_DIVERGED = 5,
    /// Lost: the forward-backward round trip missed (the `fb=` option).
    REGTRACK_POINT_FORWARD_BACKWARD = 6,
    /// Lost: the final window correlates with the template below `min-correlation`.
    REGTRACK_POINT_LOW_CORRELATION = 7,
    /// Lost: the window left the part of the pyramid that was built.
    REGTRACK_POINT_OUT_OF_RANGE = 8,
}

impl From<PointStatus> for regtrack_point_status {
    fn from(s: PointStatus) -> Self {
        use regtrack_point_status::*;
        match s {
            PointStatus::Converged => REGTRACK_POINT_CONVERGED,
            PointStatus::MaxIterations => REGTRACK_POINT_MAX_ITERATIONS,
            PointStatus::LeftImage => REGTRACK_POINT_LEFT_IMAGE,
            PointStatus::Flat => REGTRACK_POINT_FLAT,
            PointStatus::NonFinite => REGTRACK_POINT_NON_FINITE,
            PointStatus::Diverged => REGTRACK_POINT_DIVERGED,
            PointStatus::ForwardBackward => REGTRACK_POINT_FORWARD_BACKWARD,
            PointStatus::LowCorrelation => REGTRACK_POINT_LOW_CORRELATION,
            PointStatus::OutOfRange => REGTRACK_POINT_OUT_OF_RANGE,
        }
    }
}

/// A live point: its id and its position in the current frame.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct regtrack_point {
    /// The point's id.
    pub id: u64,
    /// Position, pixels (pixel centres at integers).
    pub x: f64,
    /// Position, pixels.
    pub y: f64,
}

/// A point's result of the last update.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct regtrack_point_result {
    /// The point's id.
    pub id: u64,
    /// New position (the old one when the point was lost).
    pub x: f64,
    /// New position.
    pub y: f64,
    /// How it ended; the point stays live only when CONVERGED or MAX_ITERATIONS.
    pub status: regtrack_point_status,
    /// Iterations over all levels.
    pub iterations: u32,
    /// Mean absolute intensity difference over the final window (NaN when lost before it).
    pub residual: f64,
    /// ZNCC of the final window with the template, in [-1, 1] (NaN when not measured).
    pub correlation: f64,
    /// The template window's smaller structure-tensor eigenvalue per pixel (NaN when not
    /// measured).
    pub min_eigen: f64,
    /// Forward-backward error, pixels (NaN when the check is off or the point was lost).
    pub fb_error: f64,
}

impl regtrack_point_result {
    fn new(id: PointId, r: &PointResult) -> Self {
        Self {
            id: id.0,
            x: r.position.x,
            y: r.position.y,
            status: r.status.into(),
            iterations: r.iterations,
            residual: r.residual,
            correlation: r.correlation,
            min_eigen: r.min_eigen,
            fb_error: r.fb_error,
        }
    }
}

/// Makes a point tracker from a configuration string, `klt[,option...]` (for example `"klt"` or
/// `"klt,window=15,levels=3,fb=0.5"`; options window, levels, max-iters, epsilon, min-eigen,
/// fb, min-correlation, share, par), into `*out`.
///
/// # Safety
/// `config` must be NULL or a NUL-terminated string; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_new(config: *const c_char, out: *mut regtrack_points) -> regtrack_status {
    guard("regtrack_points_new", || {
        // SAFETY: the caller's contract.
        let (text, out) = unsafe { (read_config(config)?, out.as_mut().ok_or_else(|| Fail::null("out"))?) };
        let cfg: KltConfig =
            text.parse().map_err(|e| Fail::new(REGTRACK_INVALID_CONFIG, format!("point tracker '{text}': {e}")))?;
        let tracks = PointTracks::new(cfg)?;
        *out = regtrack_points { id: POINTS.insert(tracks) };
        Ok(())
    })
}

/// Frees a point tracker; the handle is invalid afterwards (freeing it again is an error).
#[no_mangle]
pub extern "C" fn regtrack_points_free(points: regtrack_points) -> regtrack_status {
    guard("regtrack_points_free", || POINTS.remove(points.id))
}

/// Moves on to a frame: the first frame becomes the current one; each later frame tracks every
/// live point into it, and the points it loses leave the live set (their results stay
/// readable with `regtrack_points_results`). A frame of another size is an error that changes
/// nothing.
///
/// # Safety
/// `image` as `regtrack_image` describes.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_next_frame(
    points: regtrack_points,
    image: *const regtrack_image,
) -> regtrack_status {
    guard("regtrack_points_next_frame", || {
        // SAFETY: the caller's contract.
        let plane = unsafe { read_image(image)? };
        POINTS.with(points.id, |t| Ok(t.next_frame(plane)?))
    })
}

/// Adds `n` points of the current frame, `xy` = x0, y0, x1, y1, ... (each finite and on the
/// image); their ids are `*first_id` .. `*first_id + n - 1`. An invalid point adds none.
/// `first_id` may be NULL.
///
/// # Safety
/// `xy` must point to `2 n` doubles (or be NULL when `n` is 0); `first_id` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_add(
    points: regtrack_points,
    xy: *const f64,
    n: usize,
    first_id: *mut u64,
) -> regtrack_status {
    guard("regtrack_points_add", || {
        // SAFETY: the caller's contract.
        let xy = unsafe { slice_in(xy, n.checked_mul(2).ok_or_else(|| Fail::arg("n is too large"))?, "xy")? };
        let pts: Vec<DVec2> = xy.chunks_exact(2).map(|p| DVec2::new(p[0], p[1])).collect();
        let ids = POINTS.with(points.id, |t| Ok(t.add(&pts)?))?;
        // SAFETY: the caller's contract.
        unsafe { out(first_id, ids.start) };
        Ok(())
    })
}

/// Detects up to `max` Shi-Tomasi corners of the current frame at least `min_distance` px
/// from each other and from every live point, and adds them (strongest first): their ids are
/// `*first_id` .. `*first_id + *count - 1`. `first_id` and `count` may be NULL.
///
/// # Safety
/// `first_id` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_detect(
    points: regtrack_points,
    max: usize,
    min_distance: f64,
    first_id: *mut u64,
    count: *mut usize,
) -> regtrack_status {
    guard("regtrack_points_detect", || {
        let ids = POINTS.with(points.id, |t| Ok(t.detect(max, min_distance)?))?;
        // SAFETY: the caller's contract.
        unsafe {
            out(first_id, ids.start);
            out(count, (ids.end - ids.start) as usize);
        }
        Ok(())
    })
}

/// Stops tracking the live point `id`.
#[no_mangle]
pub extern "C" fn regtrack_points_remove(points: regtrack_points, id: u64) -> regtrack_status {
    guard("regtrack_points_remove", || POINTS.with(points.id, |t| Ok(t.remove(PointId(id))?)))
}

/// The number of live points into `*count`.
///
/// # Safety
/// `count` must be writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_count(points: regtrack_points, count: *mut usize) -> regtrack_status {
    guard("regtrack_points_count", || {
        // SAFETY: the caller's contract.
        let count = unsafe { count.as_mut() }.ok_or_else(|| Fail::null("count"))?;
        *count = POINTS.with(points.id, |t| Ok(t.len()))?;
        Ok(())
    })
}

/// The live points (ids and current positions, in the order they were added) into `out`
/// (`capacity` entries); `*count` gets their number. When `capacity` is too small nothing is
/// written and the call returns `REGTRACK_BUFFER_TOO_SMALL` with `*count` set; `out` may be
/// NULL when `capacity` is 0 (a size query).
///
/// # Safety
/// `out` must point to `capacity` writable entries (or be NULL when `capacity` is 0); `count`
/// writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_live(
    points: regtrack_points,
    out: *mut regtrack_point,
    capacity: usize,
    count: *mut usize,
) -> regtrack_status {
    guard("regtrack_points_live", || {
        POINTS.with(points.id, |t| {
            let live = t.ids().iter().zip(t.positions()).map(|(id, p)| regtrack_point { id: id.0, x: p.x, y: p.y });
            // SAFETY: the caller's contract.
            unsafe { fill(out, capacity, count, live) }
        })
    })
}

/// The last update's results (every point it tracked, lost ones included, in the order they
/// were added) into `out`, as `regtrack_points_live` does.
///
/// # Safety
/// As `regtrack_points_live`.
#[no_mangle]
pub unsafe extern "C" fn regtrack_points_results(
    points: regtrack_points,
    out: *mut regtrack_point_result,
    capacity: usize,
    count: *mut usize,
) -> regtrack_status {
    guard("regtrack_points_results", || {
        POINTS.with(points.id, |t| {
            let results = t.last_update().map(|(id, r)| regtrack_point_result::new(id, r));
            // SAFETY: the caller's contract.
            unsafe { fill(out, capacity, count, results) }
        })
    })
}
