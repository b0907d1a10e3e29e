//! The conditional-variance family (SCV, RSCV, LSCV: thesis §5.1.2-5.1.4, spec §4.2-4.4) in
//! the batch: each is SSD between the template and the current patch corrected into the
//! template's intensities, so that every search method runs its SSD kernels on the corrected
//! patch (`am::scv` has the definitions and the reference):
//! ```text
//! SCV    I_t ← I_t + I_0 − Î_0,   Î_0 = h(I_0) of this iteration's joint histogram
//! LSCV   I_t ← I_t + I_0 − Î_0,   Î_0 the blended local affine maps, fitted every iteration
//!                                 (or, with `lscv_once_per_frame`, MTF's schedule, on the
//!                                 first iteration of a frame and kept for its others)
//! RSCV   I_t ← Î_t = g(I_t)         (g interpolated between bins: `am::scv`)
//! ```
//! (`I_t − Î_0` is SCV's residual, so `(I_t + I_0 − Î_0) − I_0` is too.) The maps come from
//! `kernels::histogram` in `O(P + L)`; the lane that keeps `Î_0` (`gy`) is free scratch for
//! SSD in every method. The similarity SSD reports is in intensity units; [`f_scale`] turns it
//! into the family's bin units.
use std::cell::RefCell;

use regtrack_kernels::histogram::{conditional_map, local_affine_map, local_weights, Regions};

use super::layout::Layout;
use crate::am::{Am, AmKind};
use crate::grid::SamplingGrid;

thread_local! {
    /// LSCV's blending weights of the last grid and windows this thread mapped with: they
    /// depend on those only, so a batch computes them once per thread.
    static WEIGHTS: RefCell<((usize, usize, Regions), Vec<f32>)> =
        const { RefCell::new(((0, 0, Regions { ku: 0, kv: 0, spacing: 0 }), Vec::new())) };
}

/// Bin units per intensity unit of `am`, `(L − 1)/255`.
fn scale(am: &Am) -> f32 {
    (am.params.bins - 1) as f32 / 255.0
}

/// The factor from SSD's similarity on the corrected patch to the family's (`m²`; 1 for
/// every other model).
pub(crate) fn f_scale(am: &Am) -> f64 {
    if am.kind.is_conditional() {
        let m = scale(am) as f64;
        m * m
    } else {
        1.0
    }
}

/// The model the search methods run once the patch is corrected: SSD for the family, `am`
/// itself otherwise.
pub(crate) fn as_run(am: &Am) -> Am {
    if am.kind.is_conditional() {
        Am { kind: AmKind::Ssd, ..*am }
    } else {
        *am
    }
}

/// Corrects `it` (module docs) for the family's `am` (nothing for the other models), with
/// `valid` the pixels of this iteration; `mapped` keeps LSCV's `Î_0` from the frame's first
/// iteration (`first`) to its last when it is fitted once per frame.
#[allow(clippy::too_many_arguments)]
pub(crate) fn correct_current(
    am: &Am,
    layout: &Layout,
    grid: &SamplingGrid,
    it: &mut [f32],
    i0: &[f32],
    valid: &[f32],
    mapped: &mut [f32],
    first: bool,
) {
    let (bins, s) = (am.params.bins, scale(am));
    match am.kind {
        AmKind::Scv => {
            conditional_map(mapped, it, i0, valid, bins, s, false);
        }
        AmKind::Lscv if first || !am.params.lscv_once_per_frame => {
            // (Only the grid's part is mapped: the padding's correction stays 0.)
            mapped.copy_from_slice(i0);
            let (rx, ry, regions) = (grid.res_x(), grid.res_y(), am.params.regions);
            WEIGHTS.with(|w| {
                let mut w = w.borrow_mut();
                if w.0 != (rx, ry, regions) {
                    *w = ((rx, ry, regions), local_weights(rx, ry, regions));
                }
                local_affine_map(
                    mapped,
                    it,
                    i0,
                    valid,
                    (rx, ry, layout.n_pad, layout.channels),
                    regions,
                    &w.1,
                    bins,
                    s,
                );
            });
        }
        AmKind::Lscv => {}
        AmKind::Rscv => {
            conditional_map(mapped, i0, it, valid, bins, s, true);
            it.copy_from_slice(mapped);
            return;
        }
        _ => return,
    }
    for ((t, z), m) in it.iter_mut().zip(i0).zip(mapped.iter()) {
        *t += z - m;
    }
}
