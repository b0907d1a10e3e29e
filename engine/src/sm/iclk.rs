//! Inverse compositional Lucas-Kanade, ICLK (thesis §4.1.1 Eq. 4.7, §4.1.3 Eq. 4.20, Alg. 1),
//! with the self Hessian computed once from the template (§4.1.2), for every differentiable
//! appearance model. Shown here for SSD; NCC and ZNCC replace the residual by
//! `∂f/∂I_0 = (î_t − f î_0)/c` and `sdᵀsd` by `−H_self = J̃ᵀJ̃ − (J̃ᵀî_0)(î_0ᵀJ̃)`,
//! `J̃ = P_c sd / c` (spec §5; ZNCC = `P (NCC − 1)` gives the same step).
//!
//! Template time (once per tracker):
//! ```text
//! sd = ∇_u I_0(x_0) · ∂w/∂p|_{p=0}          steepest-descent images, N×S
//! H  = sdᵀ sd                                 (SSD: −∂²f/∂I² = I, Eq. 4.11)
//! ```
//! Each iteration (warp → sample → residual → Jᵀr → solve):
//! ```text
//! I_t = I_t(w(x_0, p))                        bilinear, with in-image mask m
//! r   = m ⊙ (I_t − I_0)                       = (∂f/∂I_0)ᵀ for SSD
//! Δp  = H⁻¹ sdᵀ r                             (H recomputed over m when pixels left the image)
//! W   ← W · G(Δp)⁻¹                           inverse compositional update
//! ```
use glam::DMat3;
use regtrack_kernels::{
    grid::{grid_adjoint, grid_gradient, ngf_weights, stencil},
    lincomb::{axpy, lincomb, mul_in_place},
    pixelwise::spss_grad,
    projective::{plane_factor, IDENTITY},
    reduce::{dot, dot_weighted, jtj, jtr},
    sample::{sample_bilinear, sample_gradient, sample_residual},
    sd::steepest_descent,
    stats::{patch_stats, PatchStats},
    warp::warp_projective,
    Accum, ImageView,
};

use super::conditional;
use super::failure::Failure;
use super::gradient::{pixel_gradient, PairStats, Role};
use super::layout::{Lanes, Layout, AUX_LANES};
use super::mutual;
use super::spi::apply_pixel_mask;
use crate::am::{Am, AmKind, IlmKind};
use crate::config::HessianKind;
use crate::error::{Error, Result};
use crate::geometry::{
    cholesky_in_place, cholesky_solve, mat3_to_rows_f32, mat3_to_rows_f32_unscaled, Cholesky, MAX_PARAMS,
};
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::ssm::Ssm;

/// Relative pivot threshold below which a Hessian counts as singular.
pub(crate) const RCOND: f64 = 1e-9;
/// Template variance (8-bit intensity units squared) below which a patch is textureless.
const MIN_TEMPLATE_VARIANCE: f64 = 1e-3;

/// What the template step needs to know about the tracker's geometry.
pub(crate) struct TemplateGeometry {
    /// Normalised grid → image (`B_0`).
    pub grid_to_image: DMat3,
    /// Normalised grid → template frame (`N B_0`).
    pub grid_to_frame: DMat3,
    /// Scale `s` of the template frame (`u = s (x − c)`).
    pub frame_scale: f64,
}

/// Template statistics over all template pixels: mean and centred norm `‖I_0 − μ_0‖`, and
/// NGF's `η` resolved for the template (`NgfEta::resolve`; 0 for the other models).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct TemplateStats {
    pub mean: f64,
    pub norm: f64,
    pub ngf_eta: f64,
}

impl From<PatchStats> for TemplateStats {
    /// The mean and the centred norm `sqrt(variance · weight)` of a patch's statistics.
    fn from(s: PatchStats) -> Self {
        Self { mean: s.mean, norm: (s.variance * s.weight).sqrt(), ngf_eta: 0.0 }
    }
}

/// Fills the template lanes (`i0`, `sd`) of a tracker block, writes `−H_self` (row-major,
/// `P × P` with `P = S + A`) into `hess` and returns the template statistics. `dw` is scratch
/// of `2 · S · n_pad` values. Errors when `−H_self` is not positive definite (textureless).
#[allow(clippy::too_many_arguments)]
pub(crate) fn init_template(
    lanes: Lanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    frame: &Frame,
    geom: &TemplateGeometry,
    ssm: &Ssm,
    am: &Am,
    ilm: Option<IlmKind>,
    dw: &mut [f32],
    hess: &mut [f64],
) -> Result<TemplateStats> {
    let Lanes { xs, ys, it, valid, i0, gx, gy, r, sd, basis, aux, mask, user_mask, .. } = lanes;
    // A new template integrates every pixel until a mask is set.
    mask.fill(1.0);
    user_mask.fill(1.0);
    let (n, np, dof, nc) = (layout.n, layout.n_pad, layout.dof, layout.channels);
    let lane = layout.lane();
    let img = frame.image().view();
    // The template points relative to the patch's origin, as every iteration's (a reciprocal
    // that is off by 1e-7 moves a point by 3e-5 px at 300 px, by 3e-6 px at 30 px).
    let o = PatchOrigin::warp(xs, ys, grid, &geom.grid_to_image, &img);
    // The quad was checked to lie inside the image in f64; a point of a corner on the border
    // can still round 1e-5 px outside in f32, so clamp the real points (not the NaN padding).
    let sub = o.view(&img);
    let (wm1, hm1) = ((sub.width() - 1) as f32, (sub.height() - 1) as f32);
    xs[..n].iter_mut().for_each(|x| *x = x.clamp(0.0, wm1));
    ys[..n].iter_mut().for_each(|y| *y = y.clamp(0.0, hm1));
    let mut count = 0;
    for c in 0..nc {
        let seg = c * np..(c + 1) * np;
        count +=
            sample_bilinear(&mut i0[seg.clone()], &mut valid[seg.clone()], &o.view(&frame.channel(c).view()), xs, ys);
        let (gxp, gyp) = frame.gradients_of(c);
        sample_gradient(&mut gx[seg.clone()], &mut gy[seg], &o.view(&gxp.view()), &o.view(&gyp.view()), xs, ys);
    }
    if count < nc * n {
        return Err(Error::QuadOutsideImage {
            quad: format!("{} of {n} template points", n - count / nc),
            width: img.width(),
            height: img.height(),
        });
    }
    // ∇_u I = ∇_x I · ∂x/∂u = ∇_x I / s.
    let inv_s = (1.0 / geom.frame_scale) as f32;
    gx.iter_mut().chain(gy.iter_mut()).for_each(|g| *g *= inv_s);
    if layout.forward {
        // IALK keeps the template gradient ∇_u I_0.
        aux[4 * lane..5 * lane].copy_from_slice(gx);
        aux[5 * lane..6 * lane].copy_from_slice(gy);
    }
    if layout.template_factor {
        // ESM's direct sums: the template's plane factor (`kernels::moments`), that of the warp
        // T = B (grid → template frame), L = I on ∇_u I_0, after the 7 aux lanes.
        let (head, factor) = aux.split_at_mut(AUX_LANES * lane);
        let (g0x, g0y) = (&head[4 * lane..5 * lane], &head[5 * lane..6 * lane]);
        let (f0, rest) = factor.split_at_mut(lane);
        let (f1, f2) = rest.split_at_mut(lane);
        let b = mat3_to_rows_f32_unscaled(&geom.grid_to_frame);
        for c in 0..nc {
            let seg = c * np..(c + 1) * np;
            let out = [&mut f0[seg.clone()], &mut f1[seg.clone()], &mut f2[seg.clone()]];
            plane_factor(out, &g0x[seg.clone()], &g0y[seg.clone()], grid.xs(), grid.ys(), &b, &IDENTITY, &valid[seg]);
        }
    }
    // Template-frame coordinates u of the grid points, in the (still unused) it / r lanes.
    warp_projective(&mut it[..np], &mut r[..np], grid.xs(), grid.ys(), &mat3_to_rows_f32(&geom.grid_to_frame));
    let (dwx, dwy) = dw.split_at_mut(dof * np);
    ssm.dw_dp_identity(&it[..n], &r[..n], np, dwx, dwy)?;
    if nc == 1 {
        steepest_descent(&mut sd[..dof * np], dof, gx, gy, dwx, dwy);
    } else {
        // Plane j, channel c: ∇_u I_c · ∂w/∂p_j (the warp Jacobian is shared by the channels).
        for j in 0..dof {
            for c in 0..nc {
                let (seg, ch) = (j * lane + c * np, c * np..(c + 1) * np);
                let out = &mut sd[seg..seg + np];
                out.copy_from_slice(&dwx[j * np..(j + 1) * np]);
                mul_in_place(out, &gx[ch.clone()], 1.0);
                let tmp = &mut it[..np];
                tmp.copy_from_slice(&dwy[j * np..(j + 1) * np]);
                mul_in_place(tmp, &gy[ch], 1.0);
                axpy(out, 1.0, tmp);
            }
        }
    }
    for j in 0..dof {
        for c in 0..nc {
            sd[j * lane + c * np + n..j * lane + (c + 1) * np].fill(0.0);
        }
    }
    // With an ILM (gray only): the gain basis, and the photometric planes −∂g/∂p_a at I_0
    // (ω_j ⊙ I_0, then 1).
    if let Some(ilm) = ilm {
        let r_planes = ilm.regions();
        ilm.gain_basis(grid.res_x(), grid.res_y(), lane, basis);
        for j in 0..r_planes {
            let plane = &mut sd[(dof + j) * lane..(dof + j + 1) * lane];
            lincomb(plane, -1.0, i0, 0.0, i0, 0.0, &basis[j * lane..(j + 1) * lane]);
        }
        lincomb(&mut sd[(dof + r_planes) * lane..(dof + r_planes + 1) * lane], 0.0, i0, 0.0, i0, -1.0, valid);
    }
    let params = dof + ilm.map_or(0, |i| i.state_size());
    let stats = patch_stats(i0, valid);
    if stats.variance < MIN_TEMPLATE_VARIANCE {
        return Err(Error::Textureless(format!("the template has intensity variance {:.3e}", stats.variance)));
    }
    let mut tstats = TemplateStats::from(stats);
    if am.kind == AmKind::Ngf {
        // The template's grid gradients g_0 replace the image gradients in gx, gy; a
        // template-relative η is their mean norm over the grid points inside the image, times κ.
        grid_gradient(gx, gy, i0, grid.res_x(), grid.res_y());
        let (norms, count) = (0..layout.n)
            .filter(|&k| valid[k] > 0.0)
            .fold((0.0f64, 0usize), |(s, c), k| (s + (gx[k] as f64).hypot(gy[k] as f64), c + 1));
        tstats.ngf_eta = am.params.ngf_eta.resolve(norms / count.max(1) as f64);
        if !(tstats.ngf_eta.is_finite() && tstats.ngf_eta > 0.0) {
            return Err(Error::Textureless(format!("ngf: η = {} from the template's gradients", tstats.ngf_eta)));
        }
        let h = &mut hess[..dof * dof];
        // The thesis's Gauss-Newton-like self Hessian −H ≈ 2 (RJ)ᵀ(RJ) (Eq. 5.100), R at
        // alignment: R = diag(A_x) G_x + diag(A_y) G_y with A = g_0 η² / n_0⁴. It omits the
        // curvature of the non-vanishing ∂f/∂I term, so the steps need LM damping (the batch
        // refuses NGF without it).
        let (rx, ry) = (grid.res_x(), grid.res_y());
        let eta2 = tstats.ngf_eta * tstats.ngf_eta;
        let m = &mut dw[..dof * np];
        ngf_current_planes(m, sd, gx, gy, &mut it[..np], &mut r[..np], valid, eta2, dof, np, rx, ry);
        jtj(h, dof, m, valid, Accum::Replace);
        h.iter_mut().for_each(|v| *v *= 2.0);
        if Cholesky::new(h, dof, RCOND).is_none() {
            return Err(Error::Textureless(format!("the ngf+{} self Hessian of the template is singular", ssm.kind())));
        }
        return Ok(tstats);
    }
    // The `gy` lane keeps the per-pixel self-Hessian weights of the pixel-wise models.
    if am.kind == AmKind::Spss {
        for k in 0..lane {
            let v = i0[k] as f64;
            gy[k] = valid[k] * (2.0 / (2.0 * v * v + am.params.c1)) as f32;
        }
    }
    if am.kind == AmKind::Riu {
        if (0..lane).any(|k| valid[k] > 0.0 && i0[k] as f64 + am.params.riu_c <= 0.0) {
            return Err(Error::Config(format!("RIU needs template values above −C = {}", -am.params.riu_c)));
        }
        // `gy` keeps 1/(I_0 + C) (0 on padding), and so does `aux` lane 6 for the forward methods.
        for k in 0..lane {
            gy[k] = if valid[k] > 0.0 { (1.0 / (i0[k] as f64 + am.params.riu_c)) as f32 } else { 0.0 };
        }
        if layout.forward {
            aux[6 * lane..7 * lane].copy_from_slice(gy);
        }
    }
    let h = &mut hess[..params * params];
    neg_self_hessian(h, am, Role::Template, sd, i0, valid, gy, r, params, &tstats);
    if Cholesky::new(h, params, RCOND).is_none() {
        return Err(Error::Textureless(format!("the {}+{} Hessian of the template is singular", am.kind, ssm.kind())));
    }
    Ok(tstats)
}

/// Writes `−H_self` (`dof × dof`, row-major) into `h`, over the pixels weighted by `valid`,
/// with template statistics `t` over those same pixels; `weights` are the per-pixel
/// self-Hessian weights of the pixel-wise models and `scratch` a free lane. `role` is the side
/// of `f(I_0, I_t)` the method differentiates (only CCRE, asymmetric, tells them apart).
#[allow(clippy::too_many_arguments)]
pub(crate) fn neg_self_hessian(
    h: &mut [f64],
    am: &Am,
    role: Role,
    sd: &[f32],
    i0: &[f32],
    valid: &[f32],
    weights: &[f32],
    scratch: &mut [f32],
    dof: usize,
    t: &TemplateStats,
) {
    let np = valid.len();
    if am.kind == AmKind::Sum {
        return super::sum::neg_self_hessian(h, am, role, sd, i0, valid, weights, scratch, dof, t);
    }
    if am.kind.is_parzen() {
        // The exact self Hessian of MI or CCRE at the patch (`sm::mutual`).
        mutual::neg_self_hessian(am, role, h, sd, i0, valid, dof);
        return;
    }
    if am.kind == AmKind::Spss {
        // −H_self = sdᵀ diag(2/(2 I_0² + C1)) sd over the valid pixels.
        lincomb(scratch, 1.0, weights, 0.0, weights, 0.0, valid);
        jtj(h, dof, sd, scratch, Accum::Replace);
        return;
    }
    if am.kind == AmKind::Riu {
        // −H_self = (2/W) (KᵀK − (1ᵀK)ᵀ(1ᵀK)/W), K = diag(1/(I_0 + C)) sd, over the valid pixels.
        let w = patch_stats(valid, valid).weight;
        lincomb(scratch, 1.0, weights, 0.0, weights, 0.0, weights);
        mul_in_place(scratch, valid, 1.0);
        jtj(h, dof, sd, scratch, Accum::Replace);
        let mut s = [0.0f64; 8];
        for j in 0..dof {
            s[j] = dot_weighted(&sd[j * np..(j + 1) * np], weights, valid);
        }
        for a in 0..dof {
            for b in 0..dof {
                h[a * dof + b] = 2.0 / w * (h[a * dof + b] - s[a] * s[b] / w);
            }
        }
        return;
    }
    jtj(h, dof, sd, valid, Accum::Replace);
    if am.kind == AmKind::Ssim {
        // −H_self = (2/(cd)) [ d/W² s sᵀ + c/(W−1) (A − s sᵀ/W) ], c = 2μ_0² + C1, d = 2σ_0² + C2.
        let w = patch_stats(valid, valid).weight;
        let mut s = [0.0f64; 8];
        jtr(&mut s[..dof], sd, valid, Accum::Replace);
        let c = 2.0 * t.mean * t.mean + am.params.c1;
        let d = 2.0 * t.norm * t.norm / (w - 1.0) + am.params.c2;
        let k = 2.0 / (c * d);
        for a in 0..dof {
            for b in 0..dof {
                let ss = s[a] * s[b];
                h[a * dof + b] = k * (d / (w * w) * ss + c / (w - 1.0) * (h[a * dof + b] - ss / w));
            }
        }
    }
    if matches!(am.kind, AmKind::Ncc | AmKind::Zncc) {
        // −H_self = (A − s sᵀ/W − û ûᵀ) / c², A = sdᵀ W sd, s = sdᵀ w, û = sdᵀ (w ⊙ (I_0 − μ_0)) / c.
        let w = patch_stats(valid, valid).weight;
        let (mut s, mut u) = ([0.0f64; 8], [0.0f64; 8]);
        jtr(&mut s[..dof], sd, valid, Accum::Replace);
        // w ⊙ (I_0 − μ_0) into scratch: û in one pass over the planes.
        lincomb(scratch, 1.0, i0, 0.0, i0, -t.mean as f32, valid);
        jtr(&mut u[..dof], sd, scratch, Accum::Replace);
        u.iter_mut().for_each(|v| *v /= t.norm);
        let c2 = t.norm * t.norm;
        for a in 0..dof {
            for b in 0..dof {
                h[a * dof + b] = (h[a * dof + b] - s[a] * s[b] / w - u[a] * u[b]) / c2;
            }
        }
    }
}

/// What an evaluation returns besides the gradient and Hessian it writes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Evaluation {
    /// The similarity per valid pixel, `f / W` (0 when it was not asked for).
    pub f: f64,
    /// True when the Hessian written is the template's own, so that its factor (computed once
    /// per template) gives the Gauss-Newton step.
    pub template_hessian: bool,
}

/// Evaluates one tracker block at the grid → image matrix `m` for ICLK: samples `I_t`, writes
/// the gradient `Ĵ_icᵀ = sdᵀ (∂f/∂I_0)ᵀ` (Eq. 4.7) into `jac` and `−Ĥ` into `hess` (the
/// template's `hess_template`, or the self Hessian re-summed over the pixels still inside the
/// image), and returns the similarity per valid pixel, `f / W` (what Levenberg-Marquardt
/// compares between iterations; it is not computed when `want_f` is false, and 0 returned),
/// and whether the Hessian is the template's. `first` is true on the frame's first iteration
/// (LSCV fits its maps then: `sm::conditional`).
/// Errors give the reason the tracker cannot continue.
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate(
    lanes: Lanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    imgs: &[ImageView<'_>],
    m: &DMat3,
    hess_template: &[f64],
    tstats: &TemplateStats,
    am: &Am,
    photometric: &[f64],
    min_valid: usize,
    want_f: bool,
    first: bool,
    hessian: HessianKind,
    jac: &mut [f64],
    hess: &mut [f64],
) -> std::result::Result<Evaluation, Failure> {
    let Lanes { xs, ys, it, valid, i0, gx, gy, r, sd, basis, sdt, mask, .. } = lanes;
    let params = layout.params();
    let np = layout.n_pad;
    // SSD without photometric parameters forms its residual while sampling.
    let fused_ssd = am.kind == AmKind::Ssd && layout.photometric == 0;
    let count = if fused_ssd {
        let count = warp_and_sample(xs, ys, layout, grid, &imgs[0], m, min_valid, |c, seg, xs, ys, o| {
            sample_residual(
                &mut it[seg.clone()],
                &mut valid[seg.clone()],
                &mut r[seg.clone()],
                &o.view(&imgs[c]),
                xs,
                ys,
                &i0[seg],
            )
        })?;
        apply_pixel_mask(mask, valid, &mut [&mut *it, &mut *r], count, layout, min_valid)?
    } else {
        sample_current(xs, ys, it, valid, mask, layout, grid, imgs, m, min_valid)?
    };
    // The SCV family runs SSD's step on the corrected current patch (`sm::conditional`), its
    // residual formed here as the fused path forms SSD's.
    let run = conditional::as_run(am);
    if am.kind.is_conditional() {
        conditional::correct_current(am, layout, grid, it, i0, valid, gy, first);
        lincomb(r, 1.0, it, -1.0, i0, 0.0, valid);
    }
    let am = &run;
    let full = count == layout.pixels();
    // Template statistics over the pixels still inside the image.
    let t = if full || matches!(am.kind, AmKind::Ssd | AmKind::Spss | AmKind::Riu) {
        *tstats
    } else {
        patch_stats(i0, valid).into()
    };
    let w = count as f64;
    // The current self Hessian (CurrentSelf, SumOfSelf): the self Hessian at (I_t, I_t) with
    // the template's pixel Jacobian, before the gradient below overwrites `it`. The pixel-wise
    // models' weights from I_t go into the free `gx` lane (config: no illumination model); NGF
    // computes its own in its branch below (`gx`, `gy` hold the template's grid gradient).
    let mut h_cur = [0.0f64; MAX_PARAMS * MAX_PARAMS];
    let want_current = matches!(hessian, HessianKind::CurrentSelf | HessianKind::SumOfSelf);
    let h_cur = &mut h_cur[..if want_current { params * params } else { 0 }];
    if want_current && am.kind != AmKind::Ngf {
        let stats_t = TemplateStats::from(patch_stats(it, valid));
        for k in 0..it.len() {
            let v = it[k] as f64;
            gx[k] = match am.kind {
                AmKind::Spss => valid[k] * (2.0 / (2.0 * v * v + am.params.c1)) as f32,
                AmKind::Riu if valid[k] > 0.0 && v + am.params.riu_c > 0.0 => (1.0 / (v + am.params.riu_c)) as f32,
                _ => 0.0,
            };
        }
        // (SPSS, RIU, NCC and ZNCC use the scratch lane `r`, which only SSD reads below: its
        // residual, kept because SSD does not touch the scratch.)
        // (ICLK differentiates the template: CCRE's Hessian along that side, at I_t.)
        neg_self_hessian(h_cur, am, Role::Template, sd, it, valid, gx, r, params, &stats_t);
        if layout.photometric > 0 {
            current_photometric_block(h_cur, layout, sd, basis, it, valid, gx);
        }
    }
    // g = ∂f/∂I_0 (masked); the AMs' gradients are all affine combinations of I_t and I_0.
    // f is the similarity per valid pixel.
    let (g, f): (&[f32], f64) = match am.kind {
        AmKind::Ssd if layout.photometric > 0 => {
            // e = valid ⊙ ((1 + Σ α_j ω_j) ⊙ I_t + β − I_0).
            let rp = layout.basis;
            lincomb(gx, photometric[0] as f32, &basis[..np], 0.0, i0, 0.0, valid);
            for j in 1..rp {
                axpy(gx, photometric[j] as f32, &basis[j * np..(j + 1) * np]);
            }
            mul_in_place(gx, it, 1.0);
            lincomb(gy, 1.0, gx, -1.0, i0, 0.0, valid);
            lincomb(r, 1.0, it, 1.0, gy, photometric[rp] as f32, valid);
            let f = if want_f { -0.5 * dot(r, r) / w } else { 0.0 };
            (r, f)
        }
        AmKind::Ssd => {
            // r = valid ⊙ (I_t − I_0), formed by `sample_residual` above.
            let f = if want_f { -0.5 * dot(r, r) / w } else { 0.0 };
            (r, f)
        }
        AmKind::Ncc | AmKind::Zncc => {
            let st = patch_stats(it, valid);
            let b = (st.variance * st.weight).sqrt();
            if b.is_nan() || b <= 1e-6 * (1.0 + st.mean.abs()) || t.norm <= 0.0 {
                return Err(Failure::Flat);
            }
            // r = valid ⊙ (I_t − μ_t); f = rᵀ(I_0 − μ_0) / (b c).
            lincomb(r, 1.0, it, 0.0, i0, -st.mean as f32, valid);
            let cov = dot(r, i0) - t.mean * dot(r, valid);
            let (c, f) = (t.norm, cov / (b * t.norm));
            // ∂f/∂I_0 = (I_t − μ_t)/(b c) − f (I_0 − μ_0)/c², written into the `it` lane.
            let (ka, kb) = ((1.0 / (b * c)) as f32, (-f / (c * c)) as f32);
            lincomb(it, ka, r, kb, i0, (f * t.mean / (c * c)) as f32, valid);
            (it, f)
        }
        AmKind::Ssim => {
            let st = patch_stats(it, valid);
            let w = st.weight;
            lincomb(r, 1.0, it, 0.0, i0, -st.mean as f32, valid);
            let cov = (dot(r, i0) - t.mean * dot(r, valid)) / (w - 1.0);
            let (mu_t, mu_0) = (st.mean, t.mean);
            let (var_t, var_0) = (st.variance * w / (w - 1.0), t.norm * t.norm / (w - 1.0));
            let (c1, c2) = (am.params.c1, am.params.c2);
            let (a, b) = (2.0 * mu_t * mu_0 + c1, 2.0 * cov + c2);
            let (c, d) = (mu_t * mu_t + mu_0 * mu_0 + c1, var_t + var_0 + c2);
            let (f, k) = (a * b / (c * d), 2.0 / (c * d));
            // ∂f/∂I_0 = k [ (μ_t b − f μ_0 d)/W + (a Ī_t − f c Ī_0)/(W−1) ], into the `it` lane.
            let k1 = k * (mu_t * b - f * mu_0 * d) / w + k * f * c * mu_0 / (w - 1.0);
            lincomb(it, (k * a / (w - 1.0)) as f32, r, (-k * f * c / (w - 1.0)) as f32, i0, k1 as f32, valid);
            (it, f)
        }
        AmKind::Spss => {
            let f = spss_grad(r, i0, it, am.params.c1 as f32, valid);
            (r, f / w)
        }
        AmKind::Riu => {
            // R = valid ⊙ (I_t + C)/(I_0 + C); `gy` holds 1/(I_0 + C).
            lincomb(r, 1.0, it, 0.0, it, am.params.riu_c as f32, gy);
            mul_in_place(r, valid, 1.0);
            let st = patch_stats(r, valid);
            let (w, m) = (st.weight, st.mean);
            if m.is_nan() || m <= 0.0 {
                return Err(Failure::Flat);
            }
            let f = -st.variance / m;
            // g = ∂f/∂R = −2R/(W m) + (2m − f)/(W m); ∂f/∂I_0 = −g R/(I_0 + C), into `it`.
            lincomb(it, (-2.0 / (w * m)) as f32, r, 0.0, r, ((2.0 * m - f) / (w * m)) as f32, valid);
            mul_in_place(it, r, -1.0);
            mul_in_place(it, gy, 1.0);
            (it, f)
        }
        AmKind::Ngf => {
            let (rx, ry) = (grid.res_x(), grid.res_y());
            if !full {
                // A grid difference is usable only where both of its points are inside the image.
                for k in 0..layout.n {
                    let [(a, b), (c, d)] = stencil(k, rx, ry);
                    r[k] = valid[k] * valid[a] * valid[b] * valid[c] * valid[d];
                }
                valid[..layout.n].copy_from_slice(&r[..layout.n]);
            }
            let eta2 = (tstats.ngf_eta * tstats.ngf_eta) as f32;
            // g_t on the grid (into the no longer needed xs, ys), the weights 2 r A, then
            // ∂f/∂I_0 = G_xᵀ w_x + G_yᵀ w_y into xs.
            grid_gradient(xs, ys, it, rx, ry);
            if want_current {
                // The current self Hessian −2 (R_t sd)ᵀ(R_t sd) (`ngf_current_planes`), with the
                // template's pixel Jacobian; `r` and `it` are free until the weights below.
                ngf_current_planes(sdt, sd, xs, ys, r, it, valid, eta2 as f64, params, layout.n_pad, rx, ry);
                jtj(h_cur, params, sdt, valid, Accum::Replace);
                h_cur.iter_mut().for_each(|v| *v *= 2.0);
            }
            let f = ngf_weights(r, it, gx, gy, xs, ys, eta2, valid);
            grid_adjoint(xs, r, it, rx, ry);
            (xs, f / w)
        }
        AmKind::Mi | AmKind::Ccre | AmKind::Kld | AmKind::Lkld => {
            // ∂f/∂I_0 of f(I_0, I_t), into `r`.
            let f = mutual::gradient(am, Role::Template, r, it, i0, valid)?;
            (r, f)
        }
        AmKind::Sum => {
            // ∂f/∂I_0 of the terms added, into `r` (`gx` is free scratch).
            let stats = PairStats::of(am, it, i0, valid);
            let f = pixel_gradient(am, Role::Template, r, gx, i0, it, valid, gy, want_f, stats.as_ref())?;
            (r, f)
        }
        AmKind::Sad | AmKind::Scv | AmKind::Rscv | AmKind::Lscv => {
            unreachable!("rejected when the batch is built, or run as SSD")
        }
    };
    let jac = &mut jac[..params];
    jtr(jac, sd, g, Accum::Replace);
    // NGF keeps its template Hessian when points left the image (its masked form would need
    // S more scratch planes); the gradient above is masked.
    let hess = &mut hess[..params * params];
    let template_hessian = (full || am.kind == AmKind::Ngf) && hessian == HessianKind::InitialSelf;
    if full || am.kind == AmKind::Ngf {
        hess.copy_from_slice(&hess_template[..params * params]);
    } else {
        // `g` may live in `it` or `r`; the other one is free scratch (Jᵀ g is taken above).
        let scratch = if std::ptr::eq(g.as_ptr(), r.as_ptr()) { &mut *it } else { &mut *r };
        neg_self_hessian(hess, am, Role::Template, sd, i0, valid, gy, scratch, params, &t);
    }
    match hessian {
        // (The batch replaces the Hessian with the std one, `sm::newton`; the mean of
        // Jacobians is ESM's and refused for ICLK by `TrackerConfig::validate`.)
        HessianKind::InitialSelf | HessianKind::Std | HessianKind::MeanOfJacobians => {}
        HessianKind::CurrentSelf => hess.copy_from_slice(h_cur),
        HessianKind::SumOfSelf => hess.iter_mut().zip(h_cur.iter()).for_each(|(a, b)| *a += b),
    }
    if jac.iter().all(|v| v.is_finite()) && f.is_finite() {
        Ok(Evaluation { f, template_hessian })
    } else {
        Err(Failure::NonFinite)
    }
}

/// SSD + ILM with ICLK's current self Hessian: the photometric rows and columns of `h`
/// (`P × P`, from the template's planes) re-evaluated at the current patch, whose photometric
/// planes are `−ω_j ⊙ I_t` and `−1` (the template's with `I_t` for `I_0`), over the valid
/// pixels; the geometric block stays the template's (ICLK differentiates the template).
/// `sq` is scratch of one lane.
fn current_photometric_block(
    h: &mut [f64],
    layout: &Layout,
    sd: &[f32],
    basis: &[f32],
    it: &[f32],
    valid: &[f32],
    sq: &mut [f32],
) {
    let (np, dof, rp, p) = (layout.n_pad, layout.dof, layout.basis, layout.params());
    let plane = |j: usize| &sd[j * np..(j + 1) * np];
    let omega = |j: usize| &basis[j * np..(j + 1) * np];
    lincomb(sq, 1.0, it, 0.0, it, 0.0, it);
    let mut set = |a: usize, b: usize, v: f64| {
        h[a * p + b] = v;
        h[b * p + a] = v;
    };
    for i in 0..dof {
        for j in 0..rp {
            set(i, dof + j, -dot_weighted(plane(i), omega(j), it));
        }
        set(i, dof + rp, -dot(plane(i), valid));
    }
    for j in 0..rp {
        for l in j..rp {
            set(dof + j, dof + l, dot_weighted(omega(j), omega(l), sq));
        }
        set(dof + j, dof + rp, dot_weighted(omega(j), it, valid));
    }
    set(dof + rp, dof + rp, valid.iter().map(|&v| v as f64).sum());
}

/// NGF's current self Hessian planes (thesis Eq. 5.100 at `(I_t, I_t)`, spec §10): for each
/// pixel-Jacobian plane `j`, `out_j = valid ⊙ A ⊙ (g_x ⊙ G_x J_j + g_y ⊙ G_y J_j)` with the
/// current patch's grid gradient `g = (gtx, gty)` and `A = η² / (‖g‖² + η²)²`, so that
/// `−H_self = 2 outᵀ out`. `src` and `out` may be the same planes (the forward methods) or not
/// (ICLK, from the template's Jacobian); `sx`, `sy` are scratch of one plane each.
#[allow(clippy::too_many_arguments)]
pub(crate) fn ngf_current_planes(
    out: &mut [f32],
    src: &[f32],
    gtx: &[f32],
    gty: &[f32],
    sx: &mut [f32],
    sy: &mut [f32],
    valid: &[f32],
    eta2: f64,
    dof: usize,
    np: usize,
    rx: usize,
    ry: usize,
) {
    for j in 0..dof {
        grid_gradient(sx, sy, &src[j * np..(j + 1) * np], rx, ry);
        let plane = &mut out[j * np..(j + 1) * np];
        for k in 0..np {
            let (ax, ay) = (gtx[k] as f64, gty[k] as f64);
            let n2 = ax * ax + ay * ay + eta2;
            let a = eta2 / (n2 * n2);
            plane[k] = if valid[k] > 0.0 { (a * (ax * sx[k] as f64 + ay * sy[k] as f64)) as f32 } else { 0.0 };
        }
    }
}

/// Warps the grid by `m` (grid → image) into `xs`, `ys` and samples every channel of the
/// current frame there into `it`, with the in-image mask in `valid` (the first steps of every
/// search method's iteration), then drops the pixels of the selective-pixel-integration
/// `mask` ([`apply_pixel_mask`]; empty for none). Returns the number of valid samples over all
/// channels, or `LeftImage` when fewer than `min_valid` points per channel are left.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sample_current(
    xs: &mut [f32],
    ys: &mut [f32],
    it: &mut [f32],
    valid: &mut [f32],
    mask: &[f32],
    layout: &Layout,
    grid: &SamplingGrid,
    imgs: &[ImageView<'_>],
    m: &DMat3,
    min_valid: usize,
) -> std::result::Result<usize, Failure> {
    let count = warp_and_sample(xs, ys, layout, grid, &imgs[0], m, min_valid, |c, seg, xs, ys, o| {
        sample_bilinear(&mut it[seg.clone()], &mut valid[seg], &o.view(&imgs[c]), xs, ys)
    })?;
    apply_pixel_mask(mask, valid, &mut [it], count, layout, min_valid)
}

/// The pixel that a patch's warped points are taken relative to: a pixel above and left of
/// every point of the patch, the top-left of the sub-image the patch is sampled in
/// (`ImageView::sub_view`). Relative points are at most the patch's size, so their `f32`
/// resolution is the patch's (3.8e-6 px at 32-64 px) instead of the image's (3.05e-5 px at
/// 256-512 px). At image resolution the Gauss-Newton fixed point is only defined to that
/// resolution, and the SIMD paths, which round differently, landed up to 6e-5 px apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PatchOrigin(pub usize, pub usize);

impl PatchOrigin {
    /// The origin of the patch that `m` (grid → image) maps the grid's unit square
    /// `[−0.5, 0.5]²` to, in an image the size of `img`: one pixel above and left of the
    /// square's image (a homography that keeps the four corners in front maps the square into
    /// the convex hull of their images), clamped to `[0, size − 2]`. `(0, 0)`, the whole image,
    /// when a corner is not in front or not finite.
    pub(crate) fn of(m: &DMat3, img: &ImageView<'_>) -> Self {
        let (mut x0, mut y0) = (f64::INFINITY, f64::INFINITY);
        for (u, v) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
            let q = *m * glam::DVec3::new(u, v, 1.0);
            if !(q.z > 0.0 && q.x.is_finite() && q.y.is_finite()) {
                return Self(0, 0);
            }
            (x0, y0) = (x0.min(q.x / q.z), y0.min(q.y / q.z));
        }
        // `as` saturates (negative → 0); the clamps keep a sub-view of at least 2×2.
        let at = |c: f64, size: usize| ((c.floor() - 1.0) as usize).min(size - 2);
        Self(at(x0, img.width()), at(y0, img.height()))
    }

    /// `m` followed by the shift to the origin: grid → points relative to the origin.
    pub(crate) fn relative(self, m: &DMat3) -> DMat3 {
        DMat3::from_translation(glam::DVec2::new(-(self.0 as f64), -(self.1 as f64))) * *m
    }

    /// Warps the grid by `m` (grid → image) into `xs`, `ys`, relative to the origin of the patch
    /// in an image the size of `img` ([`PatchOrigin::of`]), and returns that origin.
    pub(crate) fn warp(xs: &mut [f32], ys: &mut [f32], grid: &SamplingGrid, m: &DMat3, img: &ImageView<'_>) -> Self {
        let o = Self::of(m, img);
        warp_projective(xs, ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(&o.relative(m)));
        o
    }

    /// The part of `img` that starts at this origin: the view the relative points sample.
    pub(crate) fn view<'a>(self, img: &ImageView<'a>) -> ImageView<'a> {
        img.sub_view(self.0, self.1)
    }
}

/// Warps the grid by `m` (grid → image) into `xs`, `ys`, relative to the patch's
/// [`PatchOrigin`] `o` in `frame` (a channel of the current frame: its size), then runs
/// `sample(c, lanes, xs, ys, o)` for every channel `c` (it samples that channel, through the
/// sub-views at `o`, into its `lanes` of the block and returns how many points were inside the
/// image). Returns the count over all channels, or
/// `LeftImage` when fewer than `min_valid` points per channel are inside.
#[allow(clippy::too_many_arguments)]
pub(crate) fn warp_and_sample(
    xs: &mut [f32],
    ys: &mut [f32],
    layout: &Layout,
    grid: &SamplingGrid,
    frame: &ImageView<'_>,
    m: &DMat3,
    min_valid: usize,
    mut sample: impl FnMut(usize, std::ops::Range<usize>, &[f32], &[f32], PatchOrigin) -> usize,
) -> std::result::Result<usize, Failure> {
    let o = PatchOrigin::warp(xs, ys, grid, m, frame);
    let (nc, np) = (layout.channels, layout.n_pad);
    let count: usize = (0..nc).map(|c| sample(c, c * np..(c + 1) * np, xs, ys, o)).sum();
    if count < min_valid * nc {
        return Err(Failure::LeftImage);
    }
    Ok(count)
}

/// The damped step `Δp = (−Ĥ + δ diag(−Ĥ))⁻¹ Ĵᵀ` (thesis §4.1.2.1; `δ = 0` is Gauss-Newton),
/// from the row-major `P × P` matrix `neg_hess` = `−Ĥ`. `None` when the damped Hessian is
/// singular or the step is not finite.
pub(crate) fn damped_step(neg_hess: &[f64], jac: &[f64], delta: f64) -> Option<[f64; MAX_PARAMS]> {
    let p = jac.len();
    let mut h = [0.0f64; MAX_PARAMS * MAX_PARAMS];
    h[..p * p].copy_from_slice(&neg_hess[..p * p]);
    for j in 0..p {
        h[j * p + j] *= 1.0 + delta;
    }
    if !cholesky_in_place(&mut h[..p * p], p, RCOND) {
        return None;
    }
    solve_factored(&h[..p * p], jac)
}

/// The Gauss-Newton step `Δp = (−Ĥ)⁻¹ Ĵᵀ` from a factor of `−Ĥ` by
/// [`cholesky_in_place`] (the template's, factored once). `None` when the step is not finite.
pub(crate) fn solve_factored(factor: &[f64], jac: &[f64]) -> Option<[f64; MAX_PARAMS]> {
    let p = jac.len();
    let mut dp = [0.0f64; MAX_PARAMS];
    dp[..p].copy_from_slice(jac);
    cholesky_solve(factor, p, &mut dp[..p]);
    dp[..p].iter().all(|v| v.is_finite()).then_some(dp)
}

/// One Gauss-Newton ICLK iteration (evaluate, then the undamped step), for the unit tests.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn iteration(
    lanes: Lanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    imgs: &[ImageView<'_>],
    m: &DMat3,
    hess_template: &[f64],
    tstats: &TemplateStats,
    am: &Am,
    photometric: &[f64],
    min_valid: usize,
) -> std::result::Result<[f64; MAX_PARAMS], Failure> {
    let p = layout.params();
    let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
    evaluate(
        lanes,
        layout,
        grid,
        imgs,
        m,
        hess_template,
        tstats,
        am,
        photometric,
        min_valid,
        true,
        true,
        HessianKind::InitialSelf,
        &mut jac,
        &mut hess,
    )?;
    damped_step(&hess[..p * p], &jac[..p], 0.0).ok_or(Failure::LeftImage)
}

/// The inverse compositional update `W ← W · G(Δp)⁻¹` (Eq. 4.20), brought back onto the
/// SSM's group ([`Ssm::normalize`]). `None` when `G(Δp)` is singular or not finite.
pub(crate) fn update_warp(w: &DMat3, dp: &[f64], ssm: &Ssm) -> Option<DMat3> {
    // Checked here so that the error path of `matrix` (which formats a message) stays out of
    // the hot loop.
    if dp.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let g = ssm.matrix(dp).ok()?;
    if g.determinant().abs() < 1e-12 {
        return None;
    }
    ssm.normalize(&(*w * g.inverse())).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{homography_from_quads, isotropic_normalization, Quad};
    use crate::image::{BorderPolicy, Plane};
    use regtrack_kernels::{pad_to_lanes, sample::sample_bilinear_scalar, warp::warp_projective_scalar};

    /// No point of a patch inside the image is left of or above its origin (it would be outside
    /// the sub-view), for shifted, rotated, scaled and perspective boxes partly outside the
    /// image too; the origin leaves a sub-view of at least 2×2; a patch
    /// with a corner behind the camera, or not finite, takes the whole image.
    #[test]
    fn a_patch_origin_is_above_and_left_of_every_point() {
        let data = vec![0.0f32; 300 * 200];
        let img = ImageView::new(&data, 300, 200, 300);
        let grid = SamplingGrid::new(17, 13).unwrap();
        let mut checked = 0;
        for k in 0..400 {
            let t = k as f64;
            let (a, s) = (0.37 * t, 5.0 + (t * 0.71) % 60.0);
            let (c, sn) = (s * a.cos(), s * a.sin());
            let (tx, ty) = ((t * 37.3) % 360.0 - 30.0, (t * 21.7) % 260.0 - 30.0);
            let (p0, p1) = (((t * 0.013) % 0.02) - 0.01, ((t * 0.029) % 0.02) - 0.01);
            let m = crate::geometry::mat3_from_rows([c, -sn, tx, sn, c, ty, p0, p1, 1.0]);
            let o = PatchOrigin::of(&m, &img);
            assert!(o.0 <= 298 && o.1 <= 198, "{o:?}");
            let corners_in_front =
                [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)].iter().all(|&(u, v)| p0 * u + p1 * v + 1.0 > 0.0);
            if !corners_in_front {
                assert_eq!(o, PatchOrigin(0, 0));
                continue;
            }
            for j in 0..grid.len() {
                let q = crate::geometry::project(&m, glam::DVec2::new(grid.xs()[j] as f64, grid.ys()[j] as f64));
                let inside = q.x >= 0.0 && q.y >= 0.0 && q.x <= 299.0 && q.y <= 199.0;
                if inside {
                    assert!(q.x >= o.0 as f64 && q.y >= o.1 as f64, "point {q} left of or above {o:?}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000, "{checked} points checked");
        let behind = crate::geometry::mat3_from_rows([40.0, 0.0, 100.0, 0.0, 40.0, 100.0, 3.0, 0.0, 1.0]);
        assert_eq!(PatchOrigin::of(&behind, &img), PatchOrigin(0, 0));
        let nan = crate::geometry::mat3_from_rows([f64::NAN, 0.0, 100.0, 0.0, 40.0, 100.0, 0.0, 0.0, 1.0]);
        assert_eq!(PatchOrigin::of(&nan, &img), PatchOrigin(0, 0));
    }

    /// `sd = ∂I_0(N⁻¹ G(p) N B_0 n)/∂p` at p = 0, against central differences of the sampled
    /// image on a smooth analytic image (bilinear sampling and central-difference gradients
    /// are then accurate to well under 1%).
    #[test]
    fn steepest_descent_images_match_central_differences() {
        let img = Plane::from_fn(160, 140, |x, y| {
            let (x, y) = (x as f32, y as f32);
            128.0 + 60.0 * (x / 29.0).sin() * (y / 37.0).cos() + 30.0 * ((x + y) / 43.0).sin()
        });
        let frame = Frame::from_smoothed(img, BorderPolicy::Replicate);
        let quad = Quad::from_flat([40.0, 35.0, 118.0, 42.0, 112.0, 101.0, 37.0, 96.0]);
        let grid = SamplingGrid::new(12, 9).unwrap();
        for kind in crate::ssm::SsmKind::ALL {
            let layout = Layout::new(grid.len(), pad_to_lanes(grid.len()), kind.dof());
            let mut block = vec![0.0f32; layout.block_len()];
            let mut dw = vec![0.0f32; 2 * layout.dof * layout.n_pad];
            let b0 = homography_from_quads(&Quad::UNIT_SQUARE, &quad).unwrap();
            let norm = isotropic_normalization(&quad);
            let geom = TemplateGeometry { grid_to_image: b0, grid_to_frame: norm * b0, frame_scale: norm.x_axis.x };
            let ssm = Ssm::new(kind, &Quad(quad.0.map(|c| crate::geometry::project(&norm, c)))).unwrap();
            init_template(
                layout.split(&mut block),
                &layout,
                &grid,
                &frame,
                &geom,
                &ssm,
                &Am::new(AmKind::Ssd),
                None,
                &mut dw,
                &mut [0.0; MAX_PARAMS * MAX_PARAMS],
            )
            .unwrap();
            let sd = layout.split(&mut block).sd.to_vec();
            let np = layout.n_pad;
            let sample = |p: &[f64]| {
                let m = norm.inverse() * ssm.matrix(p).unwrap() * norm * b0;
                let (mut xs, mut ys, mut v, mut mask) = (vec![0.0; np], vec![0.0; np], vec![0.0; np], vec![0.0; np]);
                warp_projective_scalar(&mut xs, &mut ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(&m));
                sample_bilinear_scalar(&mut v, &mut mask, &frame.image().view(), &xs, &ys);
                v
            };
            // The step moves points by ~1-2 px: a much smaller one would measure the piecewise-
            // linear slope of a single bilinear cell instead of the image derivative.
            let h = 2e-2;
            for j in 0..ssm.dof() {
                let (mut pp, mut pm) = (vec![0.0; ssm.dof()], vec![0.0; ssm.dof()]);
                pp[j] = h;
                pm[j] = -h;
                let (vp, vm) = (sample(&pp), sample(&pm));
                let scale = (0..layout.n).map(|k| sd[j * np + k].abs()).fold(0.0f32, f32::max);
                for k in 0..layout.n {
                    let fd = (vp[k] - vm[k]) as f64 / (2.0 * h);
                    let an = sd[j * np + k] as f64;
                    assert!(
                        (fd - an).abs() < 0.01 * scale as f64,
                        "{kind} p{j} pixel {k}: fd {fd} vs analytic {an} (scale {scale})"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod damping_tests {
    use super::*;
    use crate::geometry::solve_in_place;

    /// `damped_step` solves `(H + δ diag H) Δp = J` and shortens the step as δ grows.
    #[test]
    fn damped_step_solves_the_damped_system() {
        let h = [4.0, 1.0, 0.5, 1.0, 3.0, -0.4, 0.5, -0.4, 2.0];
        let j = [1.0, -2.0, 0.7];
        let mut last = f64::INFINITY;
        for delta in [0.0, 0.01, 0.1, 1.0, 10.0] {
            let dp = damped_step(&h, &j, delta).unwrap();
            let mut a = h;
            (0..3).for_each(|i| a[i * 3 + i] *= 1.0 + delta);
            let mut b = j;
            assert!(solve_in_place(&mut a, &mut b, 3));
            (0..3).for_each(|i| assert!((dp[i] - b[i]).abs() < 1e-12, "delta {delta}: {dp:?} vs {b:?}"));
            let norm = dp[..3].iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(norm < last, "the step must shrink as the damping grows");
            last = norm;
        }
        assert!(damped_step(&[1.0, 2.0, 2.0, 4.0], &[1.0, 1.0], 0.0).is_none(), "singular");
        assert!(damped_step(&h, &[f64::NAN, 0.0, 0.0], 0.0).is_none(), "non-finite");
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::geometry::{homography_from_quads, isotropic_normalization, Quad};
    use crate::image::{BorderPolicy, Plane};
    use regtrack_kernels::pad_to_lanes;

    /// A smooth, textured 160×140 test frame.
    pub(crate) fn smooth_frame() -> Frame {
        let img = Plane::from_fn(160, 140, |x, y| {
            let (x, y) = (x as f32, y as f32);
            128.0 + 60.0 * (x / 9.0).sin() * (y / 13.0).cos() + 30.0 * ((x + 2.0 * y) / 17.0).sin()
        });
        Frame::from_smoothed(img, BorderPolicy::Replicate)
    }

    /// The frame's gray gradient planes as the three per-channel views the forward methods
    /// take.
    pub(crate) fn gradient_views(frame: &Frame) -> [(ImageView<'_>, ImageView<'_>); 3] {
        [0; 3].map(|_| {
            let (gx, gy) = frame.gradients_of(0);
            (gx.view(), gy.view())
        })
    }

    /// A tracker block with its template built on `quad`.
    pub(crate) struct Template {
        pub layout: Layout,
        pub block: Vec<f32>,
        /// `−H_self`, row-major.
        pub chol: Vec<f64>,
        pub stats: TemplateStats,
        /// Grid → image at initialisation.
        pub b0: DMat3,
        /// Image → template frame, `N`.
        pub norm: DMat3,
        /// The SSM bound to the template-frame corners.
        pub ssm: Ssm,
    }

    /// The block has the forward methods' lanes too (ICLK ignores them).
    pub(crate) fn template(
        frame: &Frame,
        grid: &SamplingGrid,
        quad: &Quad,
        kind: crate::ssm::SsmKind,
        am: &Am,
        ilm: Option<IlmKind>,
    ) -> Template {
        let mut layout = Layout::new(grid.len(), pad_to_lanes(grid.len()), kind.dof());
        layout.forward = true;
        // ESM's direct sums read the template factor (the batch gives it to ESM only).
        layout.template_factor = true;
        if let Some(i) = ilm {
            layout.photometric = i.state_size();
            layout.basis = i.regions();
        }
        let mut block = vec![0.0f32; layout.block_len()];
        let mut dw = vec![0.0f32; 2 * layout.dof * layout.n_pad];
        let b0 = homography_from_quads(&Quad::UNIT_SQUARE, quad).unwrap();
        let norm = isotropic_normalization(quad);
        let geom = TemplateGeometry { grid_to_image: b0, grid_to_frame: norm * b0, frame_scale: norm.x_axis.x };
        let ssm = Ssm::new(kind, &Quad(quad.0.map(|c| crate::geometry::project(&norm, c)))).unwrap();
        let mut chol = vec![0.0; layout.params() * layout.params()];
        let stats =
            init_template(layout.split(&mut block), &layout, grid, frame, &geom, &ssm, am, ilm, &mut dw, &mut chol)
                .unwrap();
        Template { layout, block, chol, stats, b0, norm, ssm }
    }
}

#[cfg(test)]
mod am_tests {
    use super::test_support::{smooth_frame, template, Template};
    use super::*;
    use crate::am::Am;
    use crate::geometry::{mat3_from_rows, solve_in_place, Quad};

    /// One kernel-path ICLK iteration equals the f64 reference step
    /// `Δp = (−H_self)⁻¹ (∂f/∂I_0 · sd)` of the same AM on the same sampled patches.
    #[test]
    fn kernel_path_step_matches_the_reference_am() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(20, 17).unwrap();
        for (quad, moved) in [
            // Fully inside.
            (Quad::from_rect(40.0, 35.0, 70.0, 60.0), [1.02, 0.01, 1.3, -0.01, 0.99, -0.8]),
            // Partly pushed out of the image by the current warp (masked path).
            (Quad::from_rect(85.0, 70.0, 70.0, 65.0), [1.0, 0.0, 12.0, 0.0, 1.0, 9.0]),
        ] {
            let inside = moved[2] < 5.0;
            let model = |am: AmKind| {
                let mut m = Am::with_grid(am, grid.res_x(), grid.res_y());
                m.params.regions = regtrack_kernels::histogram::Regions { ku: 2, kv: 2, spacing: 6 };
                m
            };
            let singles = [
                AmKind::Ssd,
                AmKind::Ncc,
                AmKind::Zncc,
                AmKind::Ssim,
                AmKind::Spss,
                AmKind::Riu,
                AmKind::Scv,
                AmKind::Rscv,
                AmKind::Lscv,
                AmKind::Mi,
                AmKind::Ccre,
                AmKind::Kld,
                AmKind::Lkld,
            ]
            .map(model);
            // Sums whose terms weigh alike, so that a term in the wrong units (ZNCC runs as
            // NCC, `sm::sum`) moves the step.
            let sums = [(AmKind::Zncc, AmKind::Mi), (AmKind::Ncc, AmKind::Ccre), (AmKind::Ssim, AmKind::Lkld)]
                .map(|(a, b)| Am::sum(model(a), model(b)).unwrap());
            for am_model in singles.into_iter().chain(sums) {
                let am = am_model.kind;
                let name = am_model.name();
                // LSCV's and LKLD's windows lie on the grid, so their references need all of
                // it: 2 × 2 windows of 14 × 11 on this 20 × 17 grid.
                if am_model.any_part(|k| matches!(k, AmKind::Lscv | AmKind::Lkld)) && !inside {
                    continue;
                }
                let kind = crate::ssm::SsmKind::Affine;
                let Template { layout, mut block, chol, stats: ts, b0, .. } =
                    template(&frame, &grid, &quad, kind, &am_model, None);
                let m =
                    mat3_from_rows([moved[0], moved[1], moved[2], moved[3], moved[4], moved[5], 0.0, 0.0, 1.0]) * b0;
                let dp = iteration(
                    layout.split(&mut block),
                    &layout,
                    &grid,
                    &[frame.image().view()],
                    &m,
                    &chol,
                    &ts,
                    &am_model,
                    &[],
                    10,
                )
                .unwrap_or_else(|e| panic!("{name} {quad}: {e:?}"));
                // Reference on the pixels inside the image.
                let l = layout.split(&mut block);
                let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
                let keep: Vec<usize> = (0..n).filter(|&k| l.valid[k] > 0.0).collect();
                let p = keep.len();
                let i0: Vec<f64> = keep.iter().map(|&k| l.i0[k] as f64).collect();
                let mut it = vec![0.0f32; np];
                let mut mask = vec![0.0f32; np];
                // The iteration left the points relative to the patch's origin.
                let img = PatchOrigin::of(&m, &frame.image().view()).view(&frame.image().view());
                regtrack_kernels::sample::sample_bilinear_scalar(&mut it, &mut mask, &img, l.xs, l.ys);
                let it: Vec<f64> = keep.iter().map(|&k| it[k] as f64).collect();
                let sd: Vec<f64> = (0..dof)
                    .flat_map(|j| keep.iter().map(move |&k| (j, k)))
                    .map(|(j, k)| l.sd[j * np + k] as f64)
                    .collect();
                let a = am_model;
                let mut g = vec![0.0; p];
                a.df_di0(&i0, &it, &mut g).unwrap();
                let mut jac = vec![0.0; dof];
                Am::jacobian(&g, &sd, dof, &mut jac);
                let mut h = vec![0.0; dof * dof];
                if !a.is_symmetric() {
                    // (The asymmetric models' self Hessian along the template, the side ICLK
                    // differentiates.)
                    a.init_hessian(&i0, &i0, &sd, dof, &mut h).unwrap();
                } else {
                    a.self_hessian(&i0, &sd, dof, &mut h).unwrap();
                }
                let mut neg: Vec<f64> = h.iter().map(|v| -v).collect();
                if am == AmKind::Kld {
                    // KLD's Hessian is nearly singular along the warps that keep the histogram
                    // (its weakness): the f32 rounding of the gradient (1e-7) moves the step by
                    // up to 25 %, so the kernels' step is checked through the reference system,
                    // −H dp = g, to 1e-4 of |g|.
                    let gs = jac.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for r in 0..dof {
                        let lhs: f64 = (0..dof).map(|c| neg[r * dof + c] * dp[c]).sum();
                        assert!((lhs - jac[r]).abs() < 1e-4 * gs, "kld ({p} of {n} px) row {r}: {lhs} vs {}", jac[r]);
                    }
                    continue;
                }
                assert!(solve_in_place(&mut neg, &mut jac, dof));
                let scale = jac.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for j in 0..dof {
                    assert!(
                        (dp[j] - jac[j]).abs() < 2e-3 * scale,
                        "{name} ({p} of {n} px) dp[{j}]: kernels {} vs reference {}",
                        dp[j],
                        jac[j]
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod ilm_tests {
    use super::test_support::{smooth_frame, template, Template};
    use super::*;
    use crate::geometry::{mat3_from_rows, solve_in_place, Quad};

    /// SSD + ILM: one kernel-path iteration equals the reference Gauss-Newton step
    /// `Δ = (QᵀQ)⁻¹ Qᵀ e`, `Q = [sd, −∂g/∂p_a(I_0)]`, `e = g(I_t, p_a) − I_0`.
    #[test]
    fn ilm_step_matches_the_reference() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(18, 15).unwrap();
        let quad = Quad::from_rect(40.0, 35.0, 70.0, 60.0);
        for ilm in IlmKind::ALL {
            let kind = crate::ssm::SsmKind::Homography;
            let am = Am::new(AmKind::Ssd);
            let Template { layout, mut block, chol, stats: ts, b0, .. } =
                template(&frame, &grid, &quad, kind, &am, Some(ilm));
            let pa: Vec<f64> = (0..ilm.state_size())
                .map(|j| if j + 1 < ilm.state_size() { 0.05 * (j as f64 - 3.0) } else { 7.0 })
                .collect();
            let m = mat3_from_rows([1.01, 0.01, 1.1, -0.01, 0.99, -0.7, 0.0, 0.0, 1.0]) * b0;
            let dp = iteration(
                layout.split(&mut block),
                &layout,
                &grid,
                &[frame.image().view()],
                &m,
                &chol,
                &ts,
                &am,
                &pa,
                10,
            )
            .unwrap();
            let l = layout.split(&mut block);
            let (n, np, q) = (layout.n, layout.n_pad, layout.params());
            let mut it = vec![0.0f32; np];
            let mut mask = vec![0.0f32; np];
            // The iteration left the points relative to the patch's origin.
            let img = PatchOrigin::of(&m, &frame.image().view()).view(&frame.image().view());
            regtrack_kernels::sample::sample_bilinear_scalar(&mut it, &mut mask, &img, l.xs, l.ys);
            let basis: Vec<f64> = (0..ilm.regions())
                .flat_map(|j| (0..n).map(move |k| (j, k)))
                .map(|(j, k)| l.basis[j * np + k] as f64)
                .collect();
            let itd: Vec<f64> = it[..n].iter().map(|&v| v as f64).collect();
            let mut g = vec![0.0; n];
            ilm.apply(&basis, &itd, &pa, &mut g);
            let e: Vec<f64> = (0..n).map(|k| g[k] - l.i0[k] as f64).collect();
            let i0d: Vec<f64> = l.i0[..n].iter().map(|&v| v as f64).collect();
            let mut ga = vec![0.0; ilm.state_size() * n];
            ilm.param_jacobian(&basis, &i0d, &mut ga);
            let col = |c: usize, k: usize| {
                if c < layout.dof {
                    l.sd[c * np + k] as f64
                } else {
                    -ga[(c - layout.dof) * n + k]
                }
            };
            let mut h: Vec<f64> = (0..q * q).map(|x| (0..n).map(|k| col(x / q, k) * col(x % q, k)).sum()).collect();
            let mut b: Vec<f64> = (0..q).map(|c| (0..n).map(|k| col(c, k) * e[k]).sum()).collect();
            assert!(solve_in_place(&mut h, &mut b, q));
            let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for j in 0..q {
                assert!((dp[j] - b[j]).abs() < 2e-3 * scale, "{ilm} dp[{j}]: kernels {} vs reference {}", dp[j], b[j]);
            }
        }
    }
}

#[cfg(test)]
mod ngf_tests {
    use super::test_support::{smooth_frame, template, Template};
    use super::*;
    use crate::geometry::{mat3_from_rows, Quad};

    /// The NGF kernel gradient equals the reference `∂f/∂I_0 · sd` (solved with the same
    /// Hessian factor, so the check isolates the gradient path), with the thesis's fixed η and
    /// with template-relative ones, which the template resolves as the reference does
    /// (`Am::for_template`).
    #[test]
    fn ngf_step_matches_the_reference_gradient() {
        for eta in [crate::am::NgfEta::Fixed(100.0), crate::am::NgfEta::DEFAULT, crate::am::NgfEta::Template(0.3)] {
            ngf_step_matches_the_reference_gradient_with(eta);
        }
    }

    fn ngf_step_matches_the_reference_gradient_with(eta: crate::am::NgfEta) {
        let frame = smooth_frame();
        let (rx, ry) = (14, 11);
        let grid = SamplingGrid::new(rx, ry).unwrap();
        let quad = Quad::from_rect(40.0, 35.0, 70.0, 60.0);
        let kind = crate::ssm::SsmKind::Affine;
        let mut am = Am::with_grid(AmKind::Ngf, rx, ry);
        am.params.ngf_eta = eta;
        let Template { layout, mut block, chol, stats: ts, b0, .. } = template(&frame, &grid, &quad, kind, &am, None);
        let m = mat3_from_rows([1.02, 0.01, 1.3, -0.01, 0.99, -0.8, 0.0, 0.0, 1.0]) * b0;
        let dp =
            iteration(layout.split(&mut block), &layout, &grid, &[frame.image().view()], &m, &chol, &ts, &am, &[], 10)
                .unwrap();
        let l = layout.split(&mut block);
        let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
        let mut it = vec![0.0f32; np];
        let mut mask = vec![0.0f32; np];
        let mut xs = vec![0.0f32; np];
        let mut ys = vec![0.0f32; np];
        regtrack_kernels::warp::warp_projective_scalar(&mut xs, &mut ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(&m));
        regtrack_kernels::sample::sample_bilinear_scalar(&mut it, &mut mask, &frame.image().view(), &xs, &ys);
        let i0: Vec<f64> = l.i0[..n].iter().map(|&v| v as f64).collect();
        let itd: Vec<f64> = it[..n].iter().map(|&v| v as f64).collect();
        let am = am.for_template(&i0).unwrap();
        let resolved = am.params.ngf_eta.value();
        assert!(matches!(am.params.ngf_eta, crate::am::NgfEta::Fixed(_)));
        assert!((ts.ngf_eta - resolved).abs() < 1e-5 * resolved, "{eta}: η {} vs reference {resolved}", ts.ngf_eta);
        let mut g = vec![0.0; n];
        am.df_di0(&i0, &itd, &mut g).unwrap();
        let sd: Vec<f64> =
            (0..dof).flat_map(|j| (0..n).map(move |k| (j, k))).map(|(j, k)| l.sd[j * np + k] as f64).collect();
        let mut jac = vec![0.0; dof];
        Am::jacobian(&g, &sd, dof, &mut jac);
        Cholesky::new(&chol, dof, RCOND).unwrap().solve_in_place(&mut jac);
        let scale = jac.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for j in 0..dof {
            assert!((dp[j] - jac[j]).abs() < 2e-3 * scale, "ngf dp[{j}]: kernels {} vs reference {}", dp[j], jac[j]);
        }
    }

    /// ICLK + NGF with the current and the summed self Hessian: the kernels' `−Ĥ` equals the
    /// thesis's form `2 (R_t sd)ᵀ(R_t sd)`, `R_t = A (g_x G_x + g_y G_y)`, `A = η²/(‖g‖² + η²)²`
    /// with the current patch's grid gradient `g` (Eq. 5.100 at `(I_t, I_t)`), computed here in
    /// `f64` (plus the template's for the sum), to 1e-3 relative.
    #[test]
    fn ngf_current_self_hessian_matches_the_reference() {
        let frame = smooth_frame();
        let (rx, ry) = (14, 11);
        let grid = SamplingGrid::new(rx, ry).unwrap();
        let quad = Quad::from_rect(40.0, 35.0, 70.0, 60.0);
        let am = Am::with_grid(AmKind::Ngf, rx, ry);
        let Template { layout, mut block, chol, stats: ts, b0, .. } =
            template(&frame, &grid, &quad, crate::ssm::SsmKind::Affine, &am, None);
        let m = mat3_from_rows([1.02, 0.01, 1.3, -0.01, 0.99, -0.8, 0.0, 0.0, 1.0]) * b0;
        let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
        for hessian in [HessianKind::CurrentSelf, HessianKind::SumOfSelf] {
            let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
            let imgs = [frame.image().view()];
            evaluate(
                layout.split(&mut block),
                &layout,
                &grid,
                &imgs,
                &m,
                &chol,
                &ts,
                &am,
                &[],
                10,
                false,
                true,
                hessian,
                &mut jac,
                &mut hess,
            )
            .unwrap();
            let l = layout.split(&mut block);
            let (mut it, mut mask, mut xs, mut ys) =
                (vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np]);
            regtrack_kernels::warp::warp_projective_scalar(
                &mut xs,
                &mut ys,
                grid.xs(),
                grid.ys(),
                &mat3_to_rows_f32(&m),
            );
            regtrack_kernels::sample::sample_bilinear_scalar(&mut it, &mut mask, &imgs[0], &xs, &ys);
            let itd: Vec<f64> = it[..n].iter().map(|&v| v as f64).collect();
            let sd: Vec<f64> =
                (0..dof).flat_map(|j| (0..n).map(move |k| (j, k))).map(|(j, k)| l.sd[j * np + k] as f64).collect();
            let st: Vec<[(usize, usize); 2]> = (0..n).map(|k| stencil(k, rx, ry)).collect();
            let grad = |v: &dyn Fn(usize) -> f64, k: usize| {
                let [(a, b), (c, d)] = st[k];
                [0.5 * (v(a) - v(b)), 0.5 * (v(c) - v(d))]
            };
            let eta2 = am.params.ngf_eta.value().powi(2);
            let rt: Vec<Vec<f64>> = (0..dof)
                .map(|j| {
                    (0..n)
                        .map(|k| {
                            let g = grad(&|x| itd[x], k);
                            let gs = grad(&|x| sd[j * n + x], k);
                            let n2 = g[0] * g[0] + g[1] * g[1] + eta2;
                            eta2 / (n2 * n2) * (g[0] * gs[0] + g[1] * gs[1])
                        })
                        .collect()
                })
                .collect();
            let mut want = vec![0.0; dof * dof];
            for a in 0..dof {
                for b in 0..dof {
                    let h: f64 = (0..n).map(|k| rt[a][k] * rt[b][k]).sum();
                    want[a * dof + b] =
                        2.0 * h + if hessian == HessianKind::SumOfSelf { chol[a * dof + b] } else { 0.0 };
                }
            }
            let scale = want.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for e in 0..dof * dof {
                assert!(
                    (hess[e] - want[e]).abs() < 1e-3 * scale,
                    "{hessian} h[{e}]: kernels {} vs reference {}",
                    hess[e],
                    want[e]
                );
            }
        }
    }
}

#[cfg(test)]
mod ilm_hessian_tests {
    use super::test_support::{smooth_frame, template, Template};
    use super::*;
    use crate::geometry::{mat3_from_rows, Quad};

    /// ICLK + SSD + ILM with the current and the summed self Hessian: `−Ĥ = JᵀJ` with
    /// `J = [sd_s, −ω_j ⊙ I_t, −1]` over the pixels inside the image (plus the template's `sdᵀsd`
    /// over the same pixels for the sum), computed here in `f64`, with part of the grid outside
    /// the image.
    #[test]
    fn ilm_current_self_hessian_is_the_current_gauss_newton_one() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(18, 15).unwrap();
        let quad = Quad::from_rect(40.0, 35.0, 70.0, 60.0);
        let ilm = IlmKind::Rbf;
        let am = Am::new(AmKind::Ssd);
        let Template { layout, mut block, chol, stats: ts, b0, .. } =
            template(&frame, &grid, &quad, crate::ssm::SsmKind::Homography, &am, Some(ilm));
        let pa: Vec<f64> = (0..ilm.state_size()).map(|j| if j + 1 < ilm.state_size() { 0.03 } else { 5.0 }).collect();
        // Shifted so that the left columns of the grid leave the image.
        let m = mat3_from_rows([1.0, 0.0, -55.0, 0.0, 1.0, 2.0, 0.0, 0.0, 1.0]) * b0;
        let (np, dof, p) = (layout.n_pad, layout.dof, layout.params());
        for hessian in [HessianKind::CurrentSelf, HessianKind::SumOfSelf] {
            let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
            let imgs = [frame.image().view()];
            evaluate(
                layout.split(&mut block),
                &layout,
                &grid,
                &imgs,
                &m,
                &chol,
                &ts,
                &am,
                &pa,
                10,
                false,
                true,
                hessian,
                &mut jac,
                &mut hess,
            )
            .unwrap();
            let l = layout.split(&mut block);
            let (mut it, mut mask, mut xs, mut ys) =
                (vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np]);
            regtrack_kernels::warp::warp_projective_scalar(
                &mut xs,
                &mut ys,
                grid.xs(),
                grid.ys(),
                &mat3_to_rows_f32(&m),
            );
            let count = regtrack_kernels::sample::sample_bilinear_scalar(&mut it, &mut mask, &imgs[0], &xs, &ys);
            assert!(count > 10 && count < layout.n, "part of the grid must be outside: {count}");
            let rp = layout.basis;
            let plane = |j: usize, k: usize| -> f64 {
                if j < dof {
                    l.sd[j * np + k] as f64
                } else if j < dof + rp {
                    -(l.basis[(j - dof) * np + k] as f64) * it[k] as f64
                } else {
                    -1.0
                }
            };
            // The template's planes (the sum adds their Hessian over the same pixels).
            let plane0 = |j: usize, k: usize| -> f64 { l.sd[j * np + k] as f64 };
            let sum = hessian == HessianKind::SumOfSelf;
            let mut want = vec![0.0; p * p];
            for a in 0..p {
                for b in 0..p {
                    let v: f64 = (0..np)
                        .filter(|&k| mask[k] > 0.0)
                        .map(|k| plane(a, k) * plane(b, k) + if sum { plane0(a, k) * plane0(b, k) } else { 0.0 })
                        .sum();
                    want[a * p + b] = v;
                }
            }
            let scale = want.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for e in 0..p * p {
                assert!(
                    (hess[e] - want[e]).abs() < 1e-4 * scale,
                    "{hessian} h[{e}]: kernels {} vs {}",
                    hess[e],
                    want[e]
                );
            }
        }
    }
}
