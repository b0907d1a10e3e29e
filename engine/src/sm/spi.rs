//! Selective pixel integration (thesis §4.3, §10.2; spec §3.9, §6.3): a per-pixel mask that
//! drops pixels from f and from all of its derivatives.
//!
//! ```text
//! mask      set by the caller (a cascade: the grid's inlier cells), kept until set again
//! residual  at every iteration, at the current estimate (far from the optimum every pixel's
//!           residual is large and few are dropped; near it the object's shrink and what does
//!           not belong to it, an occluder, stands out):
//!             r_k = I_t(w(x_k)) − I_0(x_k)              (SSD: the model's own residual)
//!             r_k = ẑ_t,k − ẑ_0,k, ẑ = (I − μ)/σ         (the other models: invariant to gain
//!                                                         and bias, as they are)
//!             σ̂ = 1.4826 · median_k |r_k|               (robust scale, over the caller's mask)
//!             mask_k = caller's mask_k ∧ |r_k| ≤ c σ̂     (c = `spi_residual`)
//! each iteration: valid ← valid ⊙ mask, and the masked pixels' samples are zeroed, so a
//! masked pixel is exactly one outside the image to every model and Hessian
//! ```
use glam::DMat3;
use regtrack_kernels::{lincomb::mul_in_place, stats::patch_stats, ImageView};

use super::failure::Failure;
use super::iclk::sample_current;
use super::layout::{Lanes, Layout};
use crate::am::AmKind;
use crate::grid::SamplingGrid;

/// Selective pixel integration (thesis §4.3; spec §3.9): takes the pixels that `mask` (one
/// lane of `n_pad`, 0 = masked out; empty for no mask) drops out of `valid` and zeroes their
/// values in `lanes` (each `C · n_pad`, the channels one after the other), as if they had
/// left the image, so that f, its gradient and every Hessian are sums over the remaining
/// pixels only. `count` is the number of valid samples before; returns it after, or
/// `LeftImage` when fewer than `min_valid` per channel are left.
pub(crate) fn apply_pixel_mask(
    mask: &[f32],
    valid: &mut [f32],
    lanes: &mut [&mut [f32]],
    count: usize,
    layout: &Layout,
    min_valid: usize,
) -> std::result::Result<usize, Failure> {
    if mask.is_empty() {
        return Ok(count);
    }
    let np = layout.n_pad;
    for c in 0..layout.channels {
        let seg = c * np..(c + 1) * np;
        mul_in_place(&mut valid[seg.clone()], mask, 1.0);
        for lane in lanes.iter_mut() {
            mul_in_place(&mut lane[seg.clone()], mask, 1.0);
        }
    }
    let count = valid.iter().filter(|&&v| v > 0.0).count();
    if count < min_valid * layout.channels {
        return Err(Failure::LeftImage);
    }
    Ok(count)
}

/// The residual mask of an iteration (module doc): samples the current frame at `m` (the
/// current estimate, grid → image) and writes the effective mask lane, `mask` = the caller's
/// `user_mask` (all ones when empty) with the pixels whose residual exceeds `c` robust
/// standard deviations dropped. With several channels a pixel's residual is its largest over
/// the channels. `it`, `r` and `gx` are used as scratch (every iteration rewrites them; NGF,
/// whose `gx` holds the template's grid gradient, refuses pixel masks). Errors as
/// the iterations' sampling (`LeftImage`) so that the frame fails as it would without the mask.
#[allow(clippy::too_many_arguments)]
pub(crate) fn residual_mask(
    lanes: Lanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    imgs: &[ImageView<'_>],
    m: &DMat3,
    am: AmKind,
    c: f64,
    min_valid: usize,
) -> std::result::Result<(), Failure> {
    let Lanes { xs, ys, it, valid, i0, gx, r, mask, user_mask, .. } = lanes;
    let (n, np) = (layout.n, layout.n_pad);
    // Every pixel inside the image, masked or not: each one's residual is judged again.
    sample_current(xs, ys, it, valid, &[], layout, grid, imgs, m, min_valid)?;
    // |r| per pixel, the largest over the channels, into r[..n]. The standardisation's mean
    // and deviation are taken over the pixels the last iteration kept (`mask` still holds its
    // mask), so that an occluder does not inflate them.
    r[..n].fill(0.0);
    for ch in 0..layout.channels {
        let seg = ch * np..(ch + 1) * np;
        let (t, z, v) = (&it[seg.clone()], &i0[seg.clone()], &valid[seg]);
        let (kt, bt, k0, b0) = if am == AmKind::Ssd {
            (1.0, 0.0, 1.0, 0.0)
        } else {
            let w = &mut gx[..np];
            w.iter_mut().zip(v.iter().zip(mask.iter())).for_each(|(w, (v, m))| *w = v * m);
            let (st, s0) = (patch_stats(t, w), patch_stats(z, w));
            let (dt, d0) = (st.variance.sqrt(), s0.variance.sqrt());
            if !(dt > 1e-9 && d0 > 1e-9) {
                // A flat patch: no residual scale to speak of; the iterations report it.
                return Ok(());
            }
            (1.0 / dt, -st.mean / dt, 1.0 / d0, -s0.mean / d0)
        };
        for k in 0..n {
            if v[k] > 0.0 {
                let d = ((kt * t[k] as f64 + bt) - (k0 * z[k] as f64 + b0)).abs() as f32;
                r[k] = r[k].max(d);
            }
        }
    }
    // The caller's mask, then the residual's on top.
    if user_mask.is_empty() {
        mask.fill(1.0);
    } else {
        mask.copy_from_slice(user_mask);
    }
    let valid0 = &mut valid[..np];
    valid0.iter_mut().zip(mask.iter()).for_each(|(v, m)| *v *= m);
    // The robust scale over the pixels inside the image that the caller keeps: their |r|
    // packed into the scratch lane `gx`, the median by selection (no allocation).
    let mut count = 0;
    for k in 0..n {
        if valid0[k] > 0.0 {
            gx[count] = r[k];
            count += 1;
        }
    }
    if count == 0 {
        return Ok(());
    }
    let (_, median, _) = gx[..count].select_nth_unstable_by(count / 2, f32::total_cmp);
    let limit = (c * 1.4826 * *median as f64) as f32;
    if limit > 0.0 {
        for k in 0..n {
            if r[k] > limit {
                mask[k] = 0.0;
            }
        }
    }
    Ok(())
}
