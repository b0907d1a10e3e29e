//! The patch-tracker batch (`regtrack_core::composite::PatchTracks`): any tracker the spec
//! grammar names (template trackers, pyramids, grids, cascades, parallel and stochastic
//! trackers), many patches at once, with numeric patch ids.
use std::ffi::c_char;

use regtrack_core::composite::{LayerConfig, PatchId, PatchTracks};
use regtrack_core::{Failure, Quad, TrackResult, TrackStatus};

use crate::args::{fill, out, read_config, slice_in};
use crate::error::{guard, regtrack_status, Fail, REGTRACK_INVALID_CONFIG};
use crate::handle::Registry;
use crate::image::{read_image, regtrack_image};

static BATCHES: Registry<PatchTracks> = Registry::new("patch batch");

/// A patch-tracker batch's handle (a number, not a pointer: a freed or zeroed handle is
/// detected).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct regtrack_batch {
    /// The handle's id (0: none).
    pub id: u64,
}

/// How a patch's last update ended (`regtrack_core::TrackStatus` and its failures).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum regtrack_patch_status {
    /// Added (or its corners set), not updated since.
    REGTRACK_PATCH_INITIALIZED = 0,
    /// Tracked: the corner change fell below the tracker's epsilon.
    REGTRACK_PATCH_CONVERGED = 1,
    /// Tracked: all iterations ran; the last estimate is returned.
    REGTRACK_PATCH_MAX_ITERATIONS = 2,
    /// Failed: too few sampling points inside the image.
    REGTRACK_PATCH_LEFT_IMAGE = 3,
    /// Failed: a step or the corners became NaN or infinite.
    REGTRACK_PATCH_NON_FINITE = 4,
    /// Failed: the patch has no contrast.
    REGTRACK_PATCH_FLAT = 5,
    /// Failed: the quad became degenerate.
    REGTRACK_PATCH_DEGENERATE = 6,
    /// Failed: the corners jumped or an edge shrank or grew beyond the limits.
    REGTRACK_PATCH_DIVERGED = 7,
    /// Failed: the Hessian is not positive definite.
    REGTRACK_PATCH_SINGULAR = 8,
    /// Failed: a grid or parallel tracker found no consensus.
    REGTRACK_PATCH_NO_CONSENSUS = 9,
    /// Failed: a stochastic tracker found no state with a positive likelihood.
    REGTRACK_PATCH_LOST = 10,
    /// Failed: the result does not look like the patch on its last accepted frame (the
    /// appearance check).
    REGTRACK_PATCH_MISMATCH = 11,
}

impl From<TrackStatus> for regtrack_patch_status {
    fn from(s: TrackStatus) -> Self {
        use regtrack_patch_status::*;
        match s {
            TrackStatus::Initialized => REGTRACK_PATCH_INITIALIZED,
            TrackStatus::Converged => REGTRACK_PATCH_CONVERGED,
            TrackStatus::MaxIterations => REGTRACK_PATCH_MAX_ITERATIONS,
            TrackStatus::Failed(f) => match f {
                Failure::LeftImage => REGTRACK_PATCH_LEFT_IMAGE,
                Failure::NonFinite => REGTRACK_PATCH_NON_FINITE,
                Failure::Flat => REGTRACK_PATCH_FLAT,
                Failure::Degenerate => REGTRACK_PATCH_DEGENERATE,
                Failure::Diverged => REGTRACK_PATCH_DIVERGED,
                Failure::Singular => REGTRACK_PATCH_SINGULAR,
                Failure::NoConsensus => REGTRACK_PATCH_NO_CONSENSUS,
                Failure::Lost => REGTRACK_PATCH_LOST,
                Failure::Mismatch => REGTRACK_PATCH_MISMATCH,
            },
        }
    }
}

/// A patch's result: its corners (UL, UR, LR, LL as x0, y0, x1, y1, ...) and status.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct regtrack_patch_result {
    /// The patch's id.
    pub id: u64,
    /// The estimated corners, pixels (the last good estimate's when the update failed).
    pub corners: [f64; 8],
    /// How the update ended; the corners are a fresh estimate unless it is a failure.
    pub status: regtrack_patch_status,
    /// Iterations run in the last update.
    pub iterations: u32,
}

impl regtrack_patch_result {
    fn new(id: PatchId, r: &TrackResult) -> Self {
        Self { id: id.0, corners: r.corners.to_flat(), status: r.status.into(), iterations: r.iterations }
    }
}

/// Reads 8 corner coordinates.
///
/// # Safety
/// `corners` must be NULL or point to 8 doubles.
unsafe fn read_quad(corners: *const f64) -> Result<Quad, Fail> {
    // SAFETY: the caller's contract.
    let c = unsafe { slice_in(corners, 8, "corners")? };
    Ok(Quad::from_flat(c.try_into().expect("8 values")))
}

/// Makes a patch-tracker batch from a tracker spec (for example `"esm/ncc/homography"`,
/// `"iclk/ssd/affine,pyramid=3"`, `"lmes"`, `"grid,grid=5x5 + iclk/ssd"`, `"pffc"`; the
/// grammar is regtrack's `--tracker` argument), into `*out`.
///
/// # Safety
/// `spec` must be NULL or a NUL-terminated string; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_new(spec: *const c_char, out: *mut regtrack_batch) -> regtrack_status {
    guard("regtrack_batch_new", || {
        // SAFETY: the caller's contract.
        let (text, out) = unsafe { (read_config(spec)?, out.as_mut().ok_or_else(|| Fail::null("out"))?) };
        let cfg: LayerConfig =
            text.parse().map_err(|e| Fail::new(REGTRACK_INVALID_CONFIG, format!("tracker '{text}': {e}")))?;
        let tracks = PatchTracks::new(cfg)?;
        *out = regtrack_batch { id: BATCHES.insert(tracks) };
        Ok(())
    })
}

/// Turns the batch's appearance check on with the bar `min_zncc` (in [-1, 1]; the default,
/// on a new batch, is 0.25) or, with `enabled` 0, off. The check fails a result whose ZNCC with
/// the patch's last accepted appearance is below the bar (`REGTRACK_PATCH_MISMATCH`), or that
/// has no contrast (`REGTRACK_PATCH_FLAT`); a patch's appearance becomes its current one.
#[no_mangle]
pub extern "C" fn regtrack_batch_set_appearance_check(
    batch: regtrack_batch,
    enabled: i32,
    min_zncc: f64,
) -> regtrack_status {
    guard("regtrack_batch_set_appearance_check", || {
        BATCHES.with(batch.id, |t| Ok(t.set_min_zncc((enabled != 0).then_some(min_zncc))?))
    })
}

/// Frees a batch; the handle is invalid afterwards (freeing it again is an error).
#[no_mangle]
pub extern "C" fn regtrack_batch_free(batch: regtrack_batch) -> regtrack_status {
    guard("regtrack_batch_free", || BATCHES.remove(batch.id))
}

/// Moves on to a frame: the first frame becomes the current one; each later frame tracks every
/// patch into it. A patch that fails stays in the batch with its failure status. A frame of
/// another size is an error that changes nothing.
///
/// # Safety
/// `image` as `regtrack_image` describes.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_next_frame(
    batch: regtrack_batch,
    image: *const regtrack_image,
) -> regtrack_status {
    guard("regtrack_batch_next_frame", || {
        // SAFETY: the caller's contract.
        let plane = unsafe { read_image(image)? };
        BATCHES.with(batch.id, |t| Ok(t.next_frame(plane)?))
    })
}

/// Adds a patch on the region `corners` (8 doubles: UL, UR, LR, LL as x, y) of the current
/// frame; its id into `*id` (may be NULL).
///
/// # Safety
/// `corners` must point to 8 doubles; `id` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_add(
    batch: regtrack_batch,
    corners: *const f64,
    id: *mut u64,
) -> regtrack_status {
    guard("regtrack_batch_add", || {
        // SAFETY: the caller's contract.
        let q = unsafe { read_quad(corners)? };
        let new = BATCHES.with(batch.id, |t| Ok(t.add(&q)?))?;
        // SAFETY: the caller's contract.
        unsafe { out(id, new.0) };
        Ok(())
    })
}

/// Stops tracking patch `id`.
#[no_mangle]
pub extern "C" fn regtrack_batch_remove(batch: regtrack_batch, id: u64) -> regtrack_status {
    guard("regtrack_batch_remove", || BATCHES.with(batch.id, |t| Ok(t.remove(PatchId(id))?)))
}

/// Moves patch `id`'s estimate to `corners` (8 doubles), from where the next frame is tracked.
///
/// # Safety
/// `corners` must point to 8 doubles.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_set_corners(
    batch: regtrack_batch,
    id: u64,
    corners: *const f64,
) -> regtrack_status {
    guard("regtrack_batch_set_corners", || {
        // SAFETY: the caller's contract.
        let q = unsafe { read_quad(corners)? };
        BATCHES.with(batch.id, |t| Ok(t.set_corners(PatchId(id), &q)?))
    })
}

/// The number of patches into `*count`.
///
/// # Safety
/// `count` must be writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_count(batch: regtrack_batch, count: *mut usize) -> regtrack_status {
    guard("regtrack_batch_count", || {
        // SAFETY: the caller's contract.
        let count = unsafe { count.as_mut() }.ok_or_else(|| Fail::null("count"))?;
        *count = BATCHES.with(batch.id, |t| Ok(t.len()))?;
        Ok(())
    })
}

/// Patch `id`'s result into `*out`.
///
/// # Safety
/// `out` must be writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_result(
    batch: regtrack_batch,
    id: u64,
    out: *mut regtrack_patch_result,
) -> regtrack_status {
    guard("regtrack_batch_result", || {
        // SAFETY: the caller's contract.
        let out = unsafe { out.as_mut() }.ok_or_else(|| Fail::null("out"))?;
        *out = BATCHES.with(batch.id, |t| Ok(regtrack_patch_result::new(PatchId(id), &t.result(PatchId(id))?)))?;
        Ok(())
    })
}

/// Every patch's result, in the order they were added, into `out` (`capacity` entries);
/// `*count` gets their number. When `capacity` is too small nothing is written and the call
/// returns `REGTRACK_BUFFER_TOO_SMALL` with `*count` set; `out` may be NULL when `capacity` is
/// 0.
///
/// # Safety
/// `out` must point to `capacity` writable entries (or be NULL when `capacity` is 0); `count`
/// writable.
#[no_mangle]
pub unsafe extern "C" fn regtrack_batch_results(
    batch: regtrack_batch,
    out: *mut regtrack_patch_result,
    capacity: usize,
    count: *mut usize,
) -> regtrack_status {
    guard("regtrack_batch_results", || {
        BATCHES.with(batch.id, |t| {
            let results = t.results().map(|(id, r)| regtrack_patch_result::new(id, r));
            // SAFETY: the caller's contract.
            unsafe { fill(out, capacity, count, results) }
        })
    })
}
