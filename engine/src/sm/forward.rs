//! The search methods that differentiate the current patch (thesis §4.1.1-4.1.3; Algs. 2-5):
//! FALK (Eq. 4.4, additive), IALK (Eq. 4.8-4.9, additive), FCLK (Eq. 4.5-4.6, compositional)
//! and ESM (Eq. 4.10, 4.18, compositional), with the default Hessians of spec §3.4: the current
//! self Hessian for FALK, IALK and FCLK; for ESM the self Hessian of the mean of the two pixel
//! Jacobians (the sum of the initial and current self Hessians, Eq. 4.18, is an option).
//!
//! Each iteration, per tracker block (every step a batched kernel):
//! ```text
//! x   = h⁻¹(T_s h(n))                         warp the grid (T_s = N⁻¹ W N B_0)
//! I_t = I_t(x), mask                           bilinear
//! ∇   = ∇I_t(x)                                FALK, FCLK, ESM: sampled image gradient
//!     = ∇_u I_0 (∂w/∂u)⁻¹                      IALK: the template's, through the warp (Eq. 4.9)
//! sdt_j = ∇ · ∂h⁻¹(T h(n))/∂p_j                all planes in one pass (sd_planes), T and ∂T/∂p_j per SM:
//!     FCLK, ESM: T = N⁻¹ W B,  ∂T/∂p_j = N⁻¹ W ∂G/∂p_j(0) B   (B = N B_0)
//!     FALK:      T = N⁻¹ G(p) B, ∂T/∂p_j = N⁻¹ ∂G/∂p_j(p) B
//!     IALK:      T = G(p) B,   ∂T/∂p_j = ∂G/∂p_j(p) B        (template-frame units)
//!     ESM, mean of Jacobians: the same pass writes m_j = ½ (sdt_j + sd_j) instead
//! Ĵᵀ  = sdtᵀ ∂f/∂I_t                           ESM: − sdᵀ ∂f/∂I_0 (difference of Jacobians)
//!                                              ESM, mean: ½ of it, = mᵀg_t − ½ sdᵀ(g_t + g_0)
//! −Ĥ  = −H_self(I_t, sdt)                      ESM: + the template's −H_self(I_0, sd)
//!                                              ESM, mean: −H_self(I_t, m)
//! ```
//! The step `Δp = (−Ĥ)⁻¹ Ĵᵀ` (damped with LM) is applied by the batch: `p ← p + Δp` for FALK
//! and IALK, `W ← W G(Δp)` for FCLK and ESM.
use glam::DMat3;
use regtrack_kernels::{
    grid::{grid_adjoint, grid_gradient, ngf_weights, stencil},
    lincomb::{axpby, axpy, lincomb, mul_in_place},
    moments::{gn_moments, GnMoments, Residual},
    projective::{inverse_warp_gradient, sd_planes},
    reduce::{jtj, jtj_unweighted, jtr},
    sample::sample_with_gradient,
    Accum, ImageView,
};

use super::conditional;
use super::failure::Failure;
use super::gradient::{pixel_gradient, PairStats, Role};
use super::iclk::{neg_self_hessian, ngf_current_planes, sample_current, warp_and_sample, TemplateStats};
use super::layout::{Lanes, Layout, AUX_LANES};
use super::spi::apply_pixel_mask;
use crate::am::{Am, AmKind};
use crate::config::{HessianKind, SmKind};
use crate::geometry::{mat3_to_rows_f32, mat3_to_rows_f32_unscaled, MAX_PARAMS};
use crate::grid::SamplingGrid;
use crate::ssm::{Ssm, MAX_DOF};

/// The matrices the current pixel Jacobian is built from (module docs): the warp
/// `T = L · G_c · B` of the grid into the coordinates the gradient is expressed in, and its
/// derivatives `∂T/∂p_j = L · ∂G/∂p_j · B` (`kernels::projective::sd_planes`).
pub(crate) struct ForwardWarp {
    /// Grid → the coordinates the gradient is expressed in: `T`.
    pub t: DMat3,
    /// The left factor `L` of `∂T/∂p_j`.
    pub l: DMat3,
    /// The right factor `B` of `∂T/∂p_j` (grid → template frame).
    pub b: DMat3,
    /// The generators `∂G/∂p_j`, at the identity (FCLK, ESM) or at `p` (FALK, IALK).
    pub gens: [DMat3; MAX_DOF],
    /// IALK: the warp `G(p)` (its template gradient goes through `G` and `B`).
    pub ialk: Option<DMat3>,
}

impl ForwardWarp {
    /// The matrices of `sm` (FALK, IALK, FCLK, ESM; `None` for ICLK or when `∂G/∂p` cannot be
    /// evaluated) at the warp `w = G(p)`, with `b = N B_0` (grid → template frame) and
    /// `n_inv = N⁻¹` (template frame → image).
    pub fn new(sm: SmKind, ssm: &Ssm, p: &[f64], w: &DMat3, b: &DMat3, n_inv: &DMat3) -> Option<Self> {
        let (dof, (b, n_inv, w)) = (ssm.dof(), (*b, *n_inv, *w));
        let mut gens = [DMat3::ZERO; MAX_DOF];
        let identity = ssm.identity();
        let at: &[f64] = if matches!(sm, SmKind::Fclk | SmKind::Esm) { &identity } else { p };
        let dg = ssm.matrix_jacobian(&at[..dof]).ok()?;
        gens[..dof].copy_from_slice(&dg[..dof]);
        let (t, l, ialk) = match sm {
            // ∂T/∂p_j = N⁻¹ W ∂G/∂p_j(0) B.
            SmKind::Fclk | SmKind::Esm => (n_inv * w * b, n_inv * w, None),
            // ∂T/∂p_j = N⁻¹ ∂G/∂p_j(p) B.
            SmKind::Falk => (n_inv * w * b, n_inv, None),
            // ∂T/∂p_j = ∂G/∂p_j(p) B, in template-frame units.
            SmKind::Ialk => (w * b, DMat3::IDENTITY, Some(w)),
            SmKind::Iclk => return None,
        };
        Some(Self { t, l, b, gens, ialk })
    }
}

/// Evaluates one tracker block for `sm` (FALK, IALK, FCLK or ESM) with the sampling matrix
/// `m` (grid → image): writes `Ĵᵀ` into `jac`, `−Ĥ` into `hess` and returns `f / W` (0 unless
/// `want_f`). `grads` are the frame's gradient planes per channel; `first` is true on the
/// frame's first iteration (LSCV fits its maps then: `sm::conditional`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate(
    sm: SmKind,
    hessian: HessianKind,
    lanes: Lanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    imgs: &[ImageView<'_>],
    grads: &[(ImageView<'_>, ImageView<'_>)],
    m: &DMat3,
    fw: &ForwardWarp,
    hess_template: &[f64],
    tstats: &TemplateStats,
    am: &Am,
    photometric: &[f64],
    min_valid: usize,
    want_f: bool,
    first: bool,
    jac: &mut [f64],
    hess: &mut [f64],
) -> Result<f64, Failure> {
    let Lanes { xs, ys, it, valid, i0, gx, gy, r, sd, sdt, aux, basis, mask, .. } = lanes;
    let (np, dof, nc, lane) = (layout.n_pad, layout.dof, layout.channels, layout.lane());
    let mut lanes_aux = aux.chunks_exact_mut(lane);
    let mut next = || lanes_aux.next().expect("AUX_LANES lanes");
    let (ax, ay, gt, wt, tx, ty, inv_c0) = (next(), next(), next(), next(), next(), next(), next());
    debug_assert_eq!(AUX_LANES, 7);
    let gt0 = layout.template_factor.then(|| [next(), next(), next()].map(|g| &*g));
    let count = if sm == SmKind::Ialk {
        sample_current(xs, ys, it, valid, mask, layout, grid, imgs, m, min_valid)?
    } else {
        // The current patch and its image gradient in one pass over the points.
        let count = warp_and_sample(xs, ys, layout, grid, &imgs[0], m, min_valid, |c, seg, xs, ys, o| {
            let (gx, gy) = &grads[c];
            sample_with_gradient(
                &mut it[seg.clone()],
                &mut valid[seg.clone()],
                &mut ax[seg.clone()],
                &mut ay[seg],
                &o.view(&imgs[c]),
                &o.view(gx),
                &o.view(gy),
                xs,
                ys,
            )
        })?;
        apply_pixel_mask(mask, valid, &mut [&mut *it, &mut *ax, &mut *ay], count, layout, min_valid)?
    };
    let full = count == layout.pixels();
    // The SCV family runs SSD on the corrected current patch (`sm::conditional`).
    conditional::correct_current(am, layout, grid, it, i0, valid, gy, first);
    let run = conditional::as_run(am);
    let am = &run;
    // T and ∂T/∂p_j = L ∂G/∂p_j B share one scale: the derivative (P − x R)/Z is not scale
    // invariant.
    let (t, l, b) =
        (mat3_to_rows_f32_unscaled(&fw.t), mat3_to_rows_f32_unscaled(&fw.l), mat3_to_rows_f32_unscaled(&fw.b));
    let gens: [[f32; 9]; MAX_DOF] = fw.gens.map(|d| mat3_to_rows_f32_unscaled(&d));
    // ESM with the self Hessian of the mean Jacobian (its default), pixel-wise: the planes are
    // written as that mean, `m_j = ½ (sdt_j + sd_j)`, in the same pass.
    let mean_planes = sm == SmKind::Esm
        && hessian == HessianKind::MeanOfJacobians
        && am.kind != AmKind::Ngf
        && layout.photometric == 0;
    // (ESM's needs the template factor in the block: `Layout::template_factor`.)
    let direct = direct_sums(sm, hessian, am.kind, layout) && (sm != SmKind::Esm || gt0.is_some());
    for c in 0..nc {
        let seg = c * np..(c + 1) * np;
        if let (SmKind::Ialk, Some(g)) = (sm, fw.ialk) {
            inverse_warp_gradient(
                &mut ax[seg.clone()],
                &mut ay[seg.clone()],
                &tx[seg.clone()],
                &ty[seg.clone()],
                grid.xs(),
                grid.ys(),
                &mat3_to_rows_f32(&fw.b),
                &mat3_to_rows_f32(&g),
                &valid[seg.clone()],
            );
        }
        if direct {
            continue;
        }
        sd_planes(
            &mut sdt[c * np..],
            lane,
            &ax[seg.clone()],
            &ay[seg.clone()],
            grid.xs(),
            grid.ys(),
            &t,
            &l,
            &b,
            &gens[..dof],
            &valid[seg.clone()],
            mean_planes.then(|| &sd[c * np..]),
        );
    }
    if am.kind == AmKind::Ngf {
        let lanes = NgfLanes { xs, ys, it, valid, g0x: gx, g0y: gy, r, sd, sdt, wt, gt };
        return ngf(sm, hessian, lanes, layout, grid, tstats.ngf_eta, full, hess_template, jac, hess);
    }
    if layout.photometric > 0 {
        let lanes = IlmLanes { it, valid, i0, r, sd, sdt, basis, gain: wt, g: gt };
        let template_h = full.then_some(hess_template);
        return ssd_ilm(sm, hessian, lanes, layout, photometric, template_h, want_f, jac, hess);
    }
    if direct {
        // SSD's ∂f/∂I_t = I_0 − I_t, in the moments' pass unless f is wanted too.
        let (f, e) = if want_f {
            (pixel_gradient(am, Role::Current, gt, r, it, i0, valid, inv_c0, true, None)?, Residual::Given(&*gt))
        } else {
            (0.0, Residual::Difference(i0, it))
        };
        // ESM: the mean with the template's planes, whose factor the last aux lanes keep
        // (`iclk::init_template`).
        let template = if mean_planes { gt0 } else { None };
        ssd_direct(layout, grid, (ax, ay), valid, e, template, fw, &t, &l, &mut jac[..dof], &mut hess[..dof * dof]);
        return finite(&jac[..dof], &hess[..dof * dof], f);
    }
    let stats = PairStats::of(am, it, i0, valid);
    let f = pixel_gradient(am, Role::Current, gt, r, it, i0, valid, inv_c0, want_f, stats.as_ref())?;
    jtr(&mut jac[..dof], sdt, gt, Accum::Replace);
    if mean_planes {
        // sdt holds m = ½ (sdt + sd), so Ĵ_fc = 2 mᵀg_t − sdᵀg_t and the halved ESM Jacobian
        // ½ (Ĵ_fc − Ĵ_ic) is mᵀg_t − ½ sdᵀ(g_t + g_0); for SSD g_0 = −g_t exactly.
        if am.kind != AmKind::Ssd {
            pixel_gradient(am, Role::Template, ax, r, i0, it, valid, inv_c0, false, stats.as_ref())?;
            axpby(ax, 1.0, gt, 1.0);
            let mut both = [0.0f64; MAX_PARAMS];
            jtr(&mut both[..dof], sd, ax, Accum::Replace);
            jac.iter_mut().zip(&both[..dof]).for_each(|(a, b)| *a -= 0.5 * b);
        }
    }
    // The current self Hessian: the AM's self Hessian at (I_t, I_t) with the current pixel
    // Jacobian; the pixel-wise models' weights from I_t.
    // The current patch's statistics, for the models whose self Hessian uses them.
    let stats_t = stats.map_or(TemplateStats::default(), |st| st.current.into());
    match am.kind {
        AmKind::Spss => {
            for k in 0..lane {
                let v = it[k] as f64;
                wt[k] = valid[k] * (2.0 / (2.0 * v * v + am.params.c1)) as f32;
            }
        }
        AmKind::Riu => {
            for k in 0..lane {
                let v = it[k] as f64 + am.params.riu_c;
                if valid[k] > 0.0 && v <= 0.0 {
                    return Err(Failure::Flat);
                }
                wt[k] = if valid[k] > 0.0 { (1.0 / v) as f32 } else { 0.0 };
            }
        }
        _ => {}
    }
    if am.any_part(|k| matches!(k, AmKind::Ncc | AmKind::Zncc))
        && (stats_t.norm.is_nan() || stats_t.norm <= 1e-6 * (1.0 + stats_t.mean.abs()))
    {
        return Err(Failure::Flat);
    }
    let h = &mut hess[..dof * dof];
    // (With the std Hessian the batch replaces `h`, `sm::newton`.)
    if matches!(hessian, HessianKind::InitialSelf | HessianKind::Std | HessianKind::MeanOfJacobians) {
        h.fill(0.0);
    } else if am.kind == AmKind::Ssd {
        // SSD's −H_self = sdtᵀ diag(valid) sdt, and the current planes are already 0 where a
        // pixel dropped out (`sd_planes` masks them): no weights to load and multiply.
        jtj_unweighted(h, dof, &sdt[..dof * lane], Accum::Replace);
    } else {
        neg_self_hessian(h, am, Role::Current, sdt, it, valid, wt, r, dof, &stats_t);
    }
    if mean_planes {
        // The self Hessian of the mean Jacobian m.
        neg_self_hessian(h, am, Role::Current, sdt, it, valid, wt, r, dof, &stats_t);
    } else if sm == SmKind::Esm {
        // Ĵ_esm = Ĵ_fc − Ĵ_ic (Eq. 4.10).
        pixel_gradient(am, Role::Template, gt, r, i0, it, valid, inv_c0, false, stats.as_ref())?;
        esm_jacobian(&mut jac[..dof], sd, gt, hessian);
    }
    if matches!(hessian, HessianKind::InitialSelf | HessianKind::SumOfSelf) {
        // The template's self Hessian over the pixels still inside the image (Eq. 4.18 adds it).
        let mut h0 = [0.0f64; MAX_PARAMS * MAX_PARAMS];
        if full {
            h0[..dof * dof].copy_from_slice(&hess_template[..dof * dof]);
        } else {
            // Over those pixels for the models that use the statistics (computed above), the
            // template's own for the others.
            let t0 = stats.map_or(*tstats, |st| st.template.into());
            neg_self_hessian(&mut h0[..dof * dof], am, Role::Template, sd, i0, valid, gy, r, dof, &t0);
        }
        h.iter_mut().zip(&h0).for_each(|(a, b)| *a += b);
    }
    finite(&jac[..dof], h, f)
}

/// `f`, or the failure of a non-finite Jacobian, Hessian or `f`.
fn finite(jac: &[f64], hess: &[f64], f: f64) -> Result<f64, Failure> {
    if jac.iter().all(|v| v.is_finite()) && hess.iter().all(|v| v.is_finite()) && f.is_finite() {
        Ok(f)
    } else {
        Err(Failure::NonFinite)
    }
}

/// Whether [`evaluate`] takes `Jᵀe` and `JᵀJ` straight from the pixels (`ssd_direct`,
/// `kernels::moments`) instead of through the planes: SSD (and the SCV family, which runs as
/// SSD: `sm::conditional`) without an illumination model, with
/// the current self Hessian (FALK, IALK, FCLK) or ESM's mean of the Jacobians (ESM when the
/// block carries the template factor too, which the batch gives it exactly then).
pub(crate) fn direct_sums(sm: SmKind, hessian: HessianKind, am: AmKind, layout: &Layout) -> bool {
    (am == AmKind::Ssd || am.is_conditional())
        && layout.photometric == 0
        && match sm {
            SmKind::Esm => hessian == HessianKind::MeanOfJacobians,
            _ => hessian == HessianKind::CurrentSelf,
        }
}

/// SSD's `Ĵᵀ = Jᵀ ∂f/∂I_t` and `−Ĥ = JᵀJ` from the moments of the pixel factors over every
/// channel (`kernels::moments`), for the current pixel Jacobian or, with `template` (the
/// template's plane factor, from `iclk::init_template`), ESM's mean of the current and the
/// template's: the planes `sd_planes` would write, contracted without writing them. `e` is
/// `∂f/∂I_t` (read where `valid`); `t`, `l` are `fw`'s matrices as `sd_planes` takes them.
#[allow(clippy::too_many_arguments)]
fn ssd_direct(
    layout: &Layout,
    grid: &SamplingGrid,
    (gx, gy): (&[f32], &[f32]),
    valid: &[f32],
    e: Residual<'_>,
    template: Option<[&[f32]; 3]>,
    fw: &ForwardWarp,
    t: &[f32; 9],
    l: &[f32; 9],
    jac: &mut [f64],
    hess: &mut [f64],
) {
    let (np, dof) = (layout.n_pad, layout.dof);
    let axes = grid.axes();
    let mut sums = GnMoments::default();
    for c in 0..layout.channels {
        let seg = c * np..(c + 1) * np;
        let tpl = template.map(|g| g.map(|g| &g[seg.clone()]));
        let acc = if c == 0 { Accum::Replace } else { Accum::Add };
        let e = match e {
            Residual::Given(g) => Residual::Given(&g[seg.clone()]),
            Residual::Difference(a, b) => Residual::Difference(&a[seg.clone()], &b[seg.clone()]),
        };
        let (gx, gy, valid) = (&gx[seg.clone()], &gy[seg.clone()], &valid[seg]);
        gn_moments(&mut sums, &axes, gx, gy, valid, e, t, l, tpl, acc);
    }
    // The contraction in f64 with the same (unscaled) matrices as the pixels' factors.
    let rows = |m: &DMat3| -> [f64; 9] { m.transpose().to_cols_array() };
    let gens: [[f64; 9]; MAX_DOF] = fw.gens.map(|d| rows(&d));
    let b = rows(&fw.b);
    sums.gradient(&b, &gens[..dof], jac);
    sums.hessian(&b, &gens[..dof], hess);
}

/// ESM's Jacobian from the forward one in `jac` (FCLK's, `Ĵ_fc`): `Ĵ_fc − Ĵ_ic` (Eq. 4.10), with
/// `Ĵ_ic = g_0ᵀ sd` from the template's planes `sd` and the template-side `∂f/∂I_0` in `g0`.
/// The difference is about twice either Jacobian and pairs with the sum of the two self
/// Hessians; with any other Hessian it is halved (the mean of the two Jacobians, the original
/// ESM form), or the step would be twice too long.
fn esm_jacobian(jac: &mut [f64], sd: &[f32], g0: &[f32], hessian: HessianKind) {
    let mut jic = [0.0f64; MAX_PARAMS];
    jtr(&mut jic[..jac.len()], sd, g0, Accum::Replace);
    let scale = if hessian == HessianKind::SumOfSelf { 1.0 } else { 0.5 };
    jac.iter_mut().zip(&jic).for_each(|(a, b)| *a = (*a - b) * scale);
}

/// ESM's mean pixel Jacobian `(J_0 + J_t)/2` over the current planes `sdt` (`dof` planes of
/// `lane` values, every channel), from the template's `sd`.
fn mean_of_jacobians(sdt: &mut [f32], sd: &[f32], lane: usize, dof: usize) {
    // The planes are contiguous: one pass over all of them.
    axpby(&mut sdt[..dof * lane], 0.5, &sd[..dof * lane], 0.5);
}

/// The lanes SSD with an illumination model works on.
struct IlmLanes<'a> {
    it: &'a [f32],
    valid: &'a [f32],
    i0: &'a [f32],
    r: &'a mut [f32],
    /// The template's steepest-descent planes (ESM).
    sd: &'a [f32],
    sdt: &'a mut [f32],
    basis: &'a [f32],
    gain: &'a mut [f32],
    g: &'a mut [f32],
}

/// SSD with an illumination model `g(I_t, p_a) = (1 + Σ α_j ω_j) ⊙ I_t + β` for the forward
/// methods (thesis §5.3, Eq. 5.103-5.108; spec §3.7): `e = g − I_0`, `f = −½‖e‖²`, and the
/// pixel Jacobian of `g` with respect to `p = [p_s; p_a]`: `gain ⊙ ∂I_t/∂p_s`, then `ω_j ⊙ I_t`
/// and `1`. The Hessian is Gauss-Newton, `−H = JᵀJ` (SSD's current self Hessian).
///
/// ESM uses the mean of the two pixel Jacobians for the SSM part (the spec's `Original` ESM
/// form, Benhimane and Malis): `J̄_s = ½ (gain ⊙ ∂I_t/∂p_s + ∂I_0/∂p_s)`, so its gradient is
/// `½ (Ĵ_fc − Ĵ_ic)` over `p_s` and the current one over `p_a`, with `−H = J̄ᵀJ̄`. Without the
/// photometric part this is half of the difference of Jacobians and, to first order, half of
/// the sum of the two self Hessians (Eq. 4.10, 4.18): the same step.
///
/// FALK, IALK and FCLK also take the initial self Hessian or the sum (Eq. 4.18): the template's
/// `J_0ᵀJ_0` with `J_0 = [∂I_0/∂p_s, ω_j ⊙ I_0, 1]`, which is the ICLK template Hessian with
/// the sign of its photometric planes flipped (ICLK's planes are `−∂g/∂p_a`), over the pixels
/// still inside the image (`template_h` when all are).
#[allow(clippy::too_many_arguments)]
fn ssd_ilm(
    sm: SmKind,
    hessian: HessianKind,
    l: IlmLanes<'_>,
    layout: &Layout,
    pa: &[f64],
    template_h: Option<&[f64]>,
    want_f: bool,
    jac: &mut [f64],
    hess: &mut [f64],
) -> Result<f64, Failure> {
    let IlmLanes { it, valid, i0, r, sd, sdt, basis, gain, g } = l;
    let (np, dof, rp, p) = (layout.n_pad, layout.dof, layout.basis, layout.params());
    // gain = 1 + Σ α_j ω_j (masked), r = gain ⊙ I_t, g = ∂f/∂g = −e = I_0 − r − β.
    lincomb(gain, pa[0] as f32, &basis[..np], 0.0, i0, 1.0, valid);
    for j in 1..rp {
        axpy(gain, pa[j] as f32, &basis[j * np..(j + 1) * np]);
    }
    lincomb(r, 1.0, it, 0.0, it, 0.0, gain);
    lincomb(g, -1.0, r, 1.0, i0, -pa[rp] as f32, valid);
    let esm = sm == SmKind::Esm;
    for j in 0..dof {
        let plane = &mut sdt[j * np..(j + 1) * np];
        mul_in_place(plane, gain, if esm { 0.5 } else { 1.0 });
        if esm {
            axpy(plane, 0.5, &sd[j * np..(j + 1) * np]);
        }
    }
    for j in 0..rp {
        let plane = &mut sdt[(dof + j) * np..(dof + j + 1) * np];
        lincomb(plane, 1.0, it, 0.0, it, 0.0, valid);
        mul_in_place(plane, &basis[j * np..(j + 1) * np], 1.0);
    }
    sdt[(dof + rp) * np..(dof + rp + 1) * np].copy_from_slice(valid);
    // Pixels outside the image drop out: `g` and the jtj weights are masked.
    jtr(&mut jac[..p], sdt, g, Accum::Replace);
    let h = &mut hess[..p * p];
    if hessian == HessianKind::InitialSelf {
        h.fill(0.0);
    } else {
        jtj(h, p, sdt, valid, Accum::Replace);
    }
    if esm || hessian == HessianKind::CurrentSelf {
        // (ESM's mean Jacobian already carries the template's half.)
    } else {
        let mut h0 = [0.0f64; MAX_PARAMS * MAX_PARAMS];
        match template_h {
            Some(t) => h0[..p * p].copy_from_slice(&t[..p * p]),
            None => jtj(&mut h0[..p * p], p, sd, valid, Accum::Replace),
        }
        for a in 0..p {
            for b in 0..p {
                let flip = if (a < dof) != (b < dof) { -1.0 } else { 1.0 };
                h[a * p + b] += flip * h0[a * p + b];
            }
        }
    }
    let w = valid.iter().map(|&v| v as f64).sum::<f64>();
    let f = if want_f { -0.5 * regtrack_kernels::reduce::dot(g, g) / w } else { 0.0 };
    if jac[..p].iter().all(|v| v.is_finite()) && h.iter().all(|v| v.is_finite()) && f.is_finite() {
        Ok(f)
    } else {
        Err(Failure::NonFinite)
    }
}

/// The lanes NGF works on.
struct NgfLanes<'a> {
    xs: &'a mut [f32],
    ys: &'a mut [f32],
    it: &'a [f32],
    valid: &'a mut [f32],
    /// The template's grid gradient `g_0` (written at template time).
    g0x: &'a [f32],
    g0y: &'a [f32],
    r: &'a mut [f32],
    sd: &'a [f32],
    sdt: &'a mut [f32],
    wt: &'a mut [f32],
    gt: &'a mut [f32],
}

/// NGF for the forward methods (gray): `∂f/∂I_t = G_xᵀ w_x + G_yᵀ w_y` through the grid
/// differences (spec §10), and the thesis's Gauss-Newton-like current self Hessian
/// `−2 (R_t J_t)ᵀ(R_t J_t)` with `R_t = diag(A_x) G_x + diag(A_y) G_y`, `A = g_t η²/n_t⁴`
/// (Eq. 5.100 at `(I_t, I_t)`); ESM subtracts the template's Jacobian and adds its Hessian.
#[allow(clippy::too_many_arguments)]
fn ngf(
    sm: SmKind,
    hessian: HessianKind,
    l: NgfLanes<'_>,
    layout: &Layout,
    grid: &SamplingGrid,
    eta: f64,
    full: bool,
    hess_template: &[f64],
    jac: &mut [f64],
    hess: &mut [f64],
) -> Result<f64, Failure> {
    let NgfLanes { xs, ys, it, valid, g0x, g0y, r, sd, sdt, wt, gt } = l;
    let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
    let (rx, ry) = (grid.res_x(), grid.res_y());
    if !full {
        // A grid difference is usable only where both of its points are inside the image.
        for k in 0..n {
            let [(a, b), (c, d)] = stencil(k, rx, ry);
            r[k] = valid[k] * valid[a] * valid[b] * valid[c] * valid[d];
        }
        valid[..n].copy_from_slice(&r[..n]);
    }
    let eta2 = eta * eta;
    // g_t into xs, ys (free once the pixel Jacobian is built).
    grid_gradient(xs, ys, it, rx, ry);
    let f = ngf_weights(r, wt, xs, ys, g0x, g0y, eta2 as f32, valid);
    grid_adjoint(gt, r, wt, rx, ry);
    jtr(&mut jac[..dof], sdt, gt, Accum::Replace);
    if sm == SmKind::Esm {
        ngf_weights(r, wt, g0x, g0y, xs, ys, eta2 as f32, valid);
        grid_adjoint(gt, r, wt, rx, ry);
        esm_jacobian(&mut jac[..dof], sd, gt, hessian);
    }
    let h = &mut hess[..dof * dof];
    // (With the std Hessian the batch replaces `h`, `sm::newton`, from the intact `sdt`.)
    if matches!(hessian, HessianKind::InitialSelf | HessianKind::Std) {
        h.copy_from_slice(&hess_template[..dof * dof]);
        return finish(jac, h, f, valid, n);
    }
    if hessian == HessianKind::MeanOfJacobians {
        // The self Hessian of the mean pixel Jacobian, with the current weights R_t (whose grid
        // differences read neighbours: the planes are masked as `sdt` is).
        mean_of_jacobians(sdt, sd, np, dof);
        sdt.chunks_exact_mut(np).take(dof).for_each(|plane| mul_in_place(plane, &valid[..np], 1.0));
    }
    // R_t sdt_j, written over sdt_j one plane at a time (its Jᵀ is taken above).
    for j in 0..dof {
        let plane = &mut sdt[j * np..(j + 1) * np];
        gt[..np].copy_from_slice(plane);
        ngf_current_planes(plane, &gt[..np], xs, ys, r, wt, valid, eta2, 1, np, rx, ry);
    }
    jtj(h, dof, sdt, valid, Accum::Replace);
    h.iter_mut().for_each(|v| *v *= 2.0);
    if hessian == HessianKind::SumOfSelf {
        h.iter_mut().zip(&hess_template[..dof * dof]).for_each(|(a, b)| *a += b);
    }
    finish(jac, h, f, valid, n)
}

/// NGF's `f / W` after the finiteness checks.
fn finish(jac: &[f64], h: &[f64], f: f64, valid: &[f32], n: usize) -> Result<f64, Failure> {
    let dof = (h.len() as f64).sqrt() as usize;
    let w = valid[..n].iter().map(|&v| v as f64).sum::<f64>();
    if jac[..dof].iter().all(|v| v.is_finite()) && h.iter().all(|v| v.is_finite()) && f.is_finite() && w > 0.0 {
        Ok(f / w)
    } else {
        Err(Failure::NonFinite)
    }
}

#[cfg(test)]
mod tests {
    use super::super::iclk::test_support::{gradient_views, smooth_frame, template, Template};
    use super::*;
    use crate::geometry::{mat3_from_rows, Quad};
    use crate::image::Frame;
    use crate::ssm::{Ssm, SsmKind};
    use regtrack_kernels::sample::sample_bilinear_scalar;
    use regtrack_kernels::warp::warp_projective_scalar;

    /// The frame sampled (scalar reference) on the grid warped by `m` (grid → image), in f64.
    fn sample(frame: &Frame, grid: &SamplingGrid, m: &DMat3) -> Vec<f64> {
        let np = grid.padded_len();
        let (mut xs, mut ys, mut v, mut mask) = (vec![0.0; np], vec![0.0; np], vec![0.0; np], vec![0.0; np]);
        warp_projective_scalar(&mut xs, &mut ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(m));
        sample_bilinear_scalar(&mut v, &mut mask, &frame.image().view(), &xs, &ys);
        v[..grid.len()].iter().map(|&x| x as f64).collect()
    }

    /// `f(I_0, I_t(x))` in f64 for the grid warped by `m`.
    fn f_at(am: &Am, frame: &Frame, grid: &SamplingGrid, i0: &[f64], m: &DMat3) -> f64 {
        am.similarity(i0, &sample(frame, grid, m)).unwrap()
    }

    /// Spec §10: FALK's Jacobian against `f(I_0, I_t(w(p̂ + h e_j)))`, FCLK's against
    /// `f(I_0, I_t(w(p̂ ∘ h e_j)))`, at a state 1-2 px away from alignment, for SSD, NCC and
    /// NGF and the translation, affine and homography SSMs (2 % of the gradient's norm). ESM's
    /// difference of Jacobians is checked at the same state against the difference of FCLK's
    /// differences and ICLK's, `f(I_0(w(x_0, h e_j)), I_t(w(p̂)))`. IALK is checked near
    /// alignment (a tenth of that state), where its approximation holds, against FALK's
    /// differences, to 10 %. (At alignment itself the gradient vanishes, and central differences
    /// of bilinearly sampled patches measure only the kinks of the interpolation.)
    #[test]
    fn jacobians_match_central_differences() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(30, 25).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        for kind in [SsmKind::Translation, SsmKind::Affine, SsmKind::Homography] {
            let model = |k: AmKind| Am::with_grid(k, grid.res_x(), grid.res_y());
            let singles =
                [AmKind::Ssd, AmKind::Ncc, AmKind::Ngf, AmKind::Mi, AmKind::Ccre, AmKind::Kld, AmKind::Lkld].map(model);
            // Sums (`sm::sum`): ZNCC runs as NCC, so zncc+ncc is wrong unless ZNCC's terms are
            // scaled to its own units.
            let sums = [(AmKind::Zncc, AmKind::Ncc), (AmKind::Ssim, AmKind::Mi), (AmKind::Ncc, AmKind::Lkld)]
                .map(|(a, b)| Am::sum(model(a), model(b)).unwrap());
            for am in singles.into_iter().chain(sums) {
                let amk = am.kind;
                let name = am.name();
                let Template { layout, mut block, chol, stats, b0, norm, ssm } =
                    template(&frame, &grid, &quad, kind, &am, None);
                let i0: Vec<f64> = layout.split(&mut block).i0[..layout.n].iter().map(|&v| v as f64).collect();
                let b = norm * b0;
                let n_inv = norm.inverse();
                let dof = ssm.dof();
                // p̂: a small generic state of this SSM.
                let target = mat3_from_rows([1.01, 0.02, 0.03, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
                let p_hat: Vec<f64> = fit(&ssm, &target);
                let w = ssm.matrix(&p_hat).unwrap();
                let near: Vec<f64> = p_hat.iter().zip(&ssm.identity()).map(|(a, i)| i + 0.1 * (a - i)).collect();
                let w_near = ssm.matrix(&near).unwrap();
                // ESM with the sum of self Hessians returns Ĵ_fc − Ĵ_ic itself (Eq. 4.10); with
                // its default, the mean of Jacobians (taken over the mean planes), half of it.
                let esm_mean = (SmKind::Esm, false, HessianKind::MeanOfJacobians);
                for (sm, at_alignment, hessian) in [
                    (SmKind::Falk, false, SmKind::Falk.default_hessian()),
                    (SmKind::Fclk, false, SmKind::Fclk.default_hessian()),
                    (SmKind::Ialk, true, SmKind::Ialk.default_hessian()),
                    (SmKind::Esm, false, HessianKind::SumOfSelf),
                    esm_mean,
                ] {
                    if (sm, amk) == (SmKind::Ialk, AmKind::Ngf) {
                        // IALK's pixel Jacobian is not accurate enough for NGF's grid differences
                        // even near alignment (measured: 20 % off at 0.16 px; the thesis finds that
                        // IALK "does not work at all" with NGF, §9.2). Not claimed, so not tested.
                        continue;
                    }
                    let (w, p) = if at_alignment { (w_near, near.clone()) } else { (w, p_hat.clone()) };
                    let fw = ForwardWarp::new(sm, &ssm, &p, &w, &b, &n_inv).unwrap();
                    let m = n_inv * w * b;
                    let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
                    let f = evaluate(
                        sm,
                        hessian,
                        layout.split(&mut block),
                        &layout,
                        &grid,
                        &[frame.image().view()],
                        &grads,
                        &m,
                        &fw,
                        &chol,
                        &stats,
                        &am,
                        &[],
                        10,
                        true,
                        true,
                        &mut jac,
                        &mut hess,
                    )
                    .unwrap();
                    if (sm, at_alignment, hessian) == esm_mean {
                        jac.iter_mut().for_each(|v| *v *= 2.0);
                    }
                    if amk == AmKind::Sum {
                        // A sum's f per valid pixel (all of them here) in its terms' units.
                        let want = f_at(&am, &frame, &grid, &i0, &m);
                        let got = f * layout.n as f64;
                        assert!((got - want).abs() < 1e-4 * want.abs(), "{sm} {kind} {name}: f {got} vs {want}");
                    }
                    let fd: Vec<f64> = (0..dof)
                        .map(|j| {
                            let h = 1e-4;
                            let moved = |s: f64| -> DMat3 {
                                let mut q = vec![0.0; dof];
                                q[j] = s * h;
                                match sm {
                                    SmKind::Falk | SmKind::Ialk => {
                                        let mut pp = p.clone();
                                        pp[j] += s * h;
                                        n_inv * ssm.matrix(&pp).unwrap() * b
                                    }
                                    _ => n_inv * w * ssm.matrix(&q).unwrap() * b,
                                }
                            };
                            let (fp, fm) = (
                                f_at(&am, &frame, &grid, &i0, &moved(1.0)),
                                f_at(&am, &frame, &grid, &i0, &moved(-1.0)),
                            );
                            let fd_fc = (fp - fm) / (2.0 * h);
                            if sm != SmKind::Esm {
                                return fd_fc;
                            }
                            // ESM: Ĵ_fc − Ĵ_ic, Ĵ_ic by moving the template instead:
                            // f(I_0(w(x_0, h e_j)), I_t(w(p̂))).
                            let it = sample(&frame, &grid, &m);
                            let moved_template = |s: f64| {
                                let mut q = vec![0.0; dof];
                                q[j] = s * h;
                                let t = sample(&frame, &grid, &(n_inv * ssm.matrix(&q).unwrap() * b));
                                am.similarity(&t, &it).unwrap()
                            };
                            fd_fc - (moved_template(1.0) - moved_template(-1.0)) / (2.0 * h)
                        })
                        .collect();
                    let norm_fd = fd.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
                    let worst = (0..dof).map(|j| (jac[j] - fd[j]).abs() / norm_fd).fold(0.0, f64::max);
                    println!("{sm} ({hessian:?}) {kind} {name}: worst error {:.2} % of |fd|", 100.0 * worst);
                    for j in 0..dof {
                        let an = jac[j];
                        // NGF differentiates grid differences of the steepest-descent images, which
                        // amplify the error of the central-difference image gradients (about 1 %,
                        // `iclk::tests`): 5 % for it.
                        // CCRE is not symmetric: ESM's two Jacobians do not add up as they do for
                        // the other models but partly cancel, so the difference carries their
                        // errors against a smaller norm (measured 1.5-2.3 %: 3 %); IALK's
                        // approximation of the current gradient meets CCRE's gradient at
                        // alignment, which does not vanish (`am::ccre`; measured 9.3-10.9 %: 12 %).
                        // KLD's gradient is a small sum of large cancelling terms (Σ_b ∂ψ_b = 0),
                        // so the image gradients' error weighs more: 3 % (measured up to 2.3 %).
                        let tol = match (at_alignment, amk) {
                            (true, AmKind::Ccre) => 0.12,
                            (true, _) => 0.1,
                            (false, AmKind::Ngf) => 0.05,
                            (false, AmKind::Ccre) if sm == SmKind::Esm => 0.03,
                            (false, AmKind::Kld) => 0.03,
                            (false, _) => 0.02,
                        };
                        assert!(
                            (an - fd[j]).abs() < tol * norm_fd,
                            "{sm} {kind} {name} at_alignment={at_alignment} p{j}: analytic {an:.5e} vs fd {:.5e} (|fd| {norm_fd:.3e})",
                            fd[j]
                        );
                    }
                }
            }
        }
    }

    /// SSD with an illumination model in FALK, FCLK and ESM: the Jacobian over `[p_s; p_a]`
    /// against central differences of `f = −½‖g(I_t(w(p_s)), p_a) − I_0‖²` (ESM: the mean of
    /// moving the current patch and, negated, the template, over `p_s`) at a state away from
    /// alignment with non-zero photometric parameters (2 % of the gradient's norm).
    #[test]
    fn ilm_jacobians_match_central_differences() {
        use crate::am::IlmKind;
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        for ilm in [IlmKind::Gb, IlmKind::Rbf] {
            let am = Am::new(AmKind::Ssd);
            let Template { layout, mut block, chol, stats, b0, norm, ssm } =
                template(&frame, &grid, &quad, SsmKind::Homography, &am, Some(ilm));
            let (n, np, dof, a) = (layout.n, layout.n_pad, layout.dof, layout.photometric);
            let l = layout.split(&mut block);
            let i0: Vec<f64> = l.i0[..n].iter().map(|&v| v as f64).collect();
            let basis: Vec<f64> = (0..ilm.regions())
                .flat_map(|j| (0..n).map(move |k| (j, k)))
                .map(|(j, k)| l.basis[j * np + k] as f64)
                .collect();
            let (b, n_inv) = (norm * b0, norm.inverse());
            let target = mat3_from_rows([1.01, 0.02, 0.03, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
            let p_hat = fit(&ssm, &target);
            let w = ssm.matrix(&p_hat).unwrap();
            let pa: Vec<f64> = (0..a).map(|j| if j + 1 < a { 0.03 * (j as f64 - 2.0) } else { 4.0 }).collect();
            let f = |m: &DMat3, pa: &[f64]| {
                let it = sample(&frame, &grid, m);
                let mut g = vec![0.0; n];
                ilm.apply(&basis, &it, pa, &mut g);
                -0.5 * g.iter().zip(&i0).map(|(x, y)| (x - y) * (x - y)).sum::<f64>()
            };
            for sm in [SmKind::Falk, SmKind::Fclk, SmKind::Esm] {
                let fw = ForwardWarp::new(sm, &ssm, &p_hat, &w, &b, &n_inv).unwrap();
                let m = n_inv * w * b;
                let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
                evaluate(
                    sm,
                    sm.default_hessian(),
                    layout.split(&mut block),
                    &layout,
                    &grid,
                    &[frame.image().view()],
                    &grads,
                    &m,
                    &fw,
                    &chol,
                    &stats,
                    &am,
                    &pa,
                    10,
                    true,
                    true,
                    &mut jac,
                    &mut hess,
                )
                .unwrap();
                let h = 1e-4;
                let fd: Vec<f64> = (0..dof + a)
                    .map(|j| {
                        let at = |s: f64| {
                            if j < dof {
                                let m = match sm {
                                    SmKind::Falk => {
                                        let mut pp = p_hat.clone();
                                        pp[j] += s * h;
                                        n_inv * ssm.matrix(&pp).unwrap() * b
                                    }
                                    _ => {
                                        let mut q = vec![0.0; dof];
                                        q[j] = s * h;
                                        n_inv * w * ssm.matrix(&q).unwrap() * b
                                    }
                                };
                                f(&m, &pa)
                            } else {
                                let mut pp = pa.clone();
                                pp[j - dof] += s * h;
                                f(&m, &pp)
                            }
                        };
                        let fd_fc = (at(1.0) - at(-1.0)) / (2.0 * h);
                        if sm != SmKind::Esm || j >= dof {
                            return fd_fc;
                        }
                        // ESM over p_s: ½ (Ĵ_fc − Ĵ_ic), Ĵ_ic by moving the template instead.
                        let it = sample(&frame, &grid, &m);
                        let mut g = vec![0.0; n];
                        ilm.apply(&basis, &it, &pa, &mut g);
                        let moved_template = |s: f64| {
                            let mut q = vec![0.0; dof];
                            q[j] = s * h;
                            let t = sample(&frame, &grid, &(n_inv * ssm.matrix(&q).unwrap() * b));
                            -0.5 * g.iter().zip(&t).map(|(x, y)| (x - y) * (x - y)).sum::<f64>()
                        };
                        0.5 * (fd_fc - (moved_template(1.0) - moved_template(-1.0)) / (2.0 * h))
                    })
                    .collect();
                let norm_fd = fd.iter().map(|v| v * v).sum::<f64>().sqrt();
                for j in 0..dof + a {
                    assert!(
                        (jac[j] - fd[j]).abs() < 0.02 * norm_fd,
                        "{sm} {ilm} p{j}: analytic {:.5e} vs fd {:.5e} (|fd| {norm_fd:.3e})",
                        jac[j],
                        fd[j]
                    );
                }
            }
        }
    }

    /// SSD with an illumination model and the initial or summed self Hessian (FALK, FCLK): `−Ĥ`
    /// is `J_0ᵀJ_0` (plus `J_tᵀJ_t` for the sum) with `J_0 = [sd_s, ω_j ⊙ I_0, 1]` the template's
    /// pixel Jacobian and `J_t` the current one, computed here in `f64` from the lanes.
    #[test]
    fn ilm_initial_and_summed_hessians_are_the_template_and_current_gauss_newton_ones() {
        use crate::am::IlmKind;
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        let am = Am::new(AmKind::Ssd);
        let ilm = IlmKind::Gb;
        let Template { layout, mut block, chol, stats, b0, norm, ssm } =
            template(&frame, &grid, &quad, SsmKind::Homography, &am, Some(ilm));
        let (n, np, dof, p) = (layout.n, layout.n_pad, layout.dof, layout.params());
        let (b, n_inv) = (norm * b0, norm.inverse());
        let target = mat3_from_rows([1.01, 0.02, 0.03, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
        let p_hat = fit(&ssm, &target);
        let w = ssm.matrix(&p_hat).unwrap();
        let pa: Vec<f64> = (0..p - dof).map(|j| if j + 1 < p - dof { 0.02 } else { 3.0 }).collect();
        let gram = |planes: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
            (0..p * p).map(|e| (0..n).map(|k| planes(e / p, k) * planes(e % p, k)).sum()).collect()
        };
        for sm in [SmKind::Falk, SmKind::Fclk] {
            let fw = ForwardWarp::new(sm, &ssm, &p_hat, &w, &b, &n_inv).unwrap();
            let m = n_inv * w * b;
            let mut run = |hessian| {
                let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
                evaluate(
                    sm,
                    hessian,
                    layout.split(&mut block),
                    &layout,
                    &grid,
                    &[frame.image().view()],
                    &grads,
                    &m,
                    &fw,
                    &chol,
                    &stats,
                    &am,
                    &pa,
                    10,
                    false,
                    true,
                    &mut jac,
                    &mut hess,
                )
                .unwrap();
                hess
            };
            let (h_init, h_cur, h_sum) =
                (run(HessianKind::InitialSelf), run(HessianKind::CurrentSelf), run(HessianKind::SumOfSelf));
            let l = layout.split(&mut block);
            // J_0: ICLK's template planes, photometric ones negated back to +∂g/∂p_a.
            let j0 = gram(&|j, k| if j < dof { l.sd[j * np + k] as f64 } else { -(l.sd[j * np + k] as f64) });
            let jt = gram(&|j, k| l.sdt[j * np + k] as f64);
            let scale = j0.iter().chain(&jt).fold(0.0f64, |s, v| s.max(v.abs()));
            for e in 0..p * p {
                assert!((h_init[e] - j0[e]).abs() < 1e-4 * scale, "{sm} initial h[{e}]: {} vs {}", h_init[e], j0[e]);
                assert!((h_cur[e] - jt[e]).abs() < 1e-4 * scale, "{sm} current h[{e}]: {} vs {}", h_cur[e], jt[e]);
                let sum = j0[e] + jt[e];
                assert!((h_sum[e] - sum).abs() < 1e-4 * scale, "{sm} sum h[{e}]: {} vs {sum}", h_sum[e]);
            }
        }
    }

    /// ESM + SSD's mean-of-Jacobians Hessian is the Gram matrix of `(J_0 + J_t)/2`, and half
    /// the sum of the self Hessians exceeds it by exactly `(J_0 − J_t)ᵀ(J_0 − J_t)/4`: the
    /// damping of the default, larger the further the patch is from alignment. `J_0` are
    /// ICLK's template planes, `J_t` the current ones, taken from the lanes in `f64`.
    #[test]
    fn esm_mean_of_jacobians_hessian_is_the_gram_of_the_mean_and_the_sum_is_damped() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        let am = Am::new(AmKind::Ssd);
        let Template { layout, mut block, chol, stats, b0, norm, ssm } =
            template(&frame, &grid, &quad, SsmKind::Homography, &am, None);
        let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
        let (b, n_inv) = (norm * b0, norm.inverse());
        let gram = |x: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
            (0..dof * dof).map(|e| (0..n).map(|k| x(e / dof, k) * x(e % dof, k)).sum()).collect()
        };
        // Near alignment, then about 2 px away (the normalised frame's unit is 28 px here): the
        // damping is small, then large.
        let mut damping = vec![];
        for target in [
            mat3_from_rows([1.001, 0.0005, 0.003, -0.0005, 0.999, -0.002, 0.0001, 0.0, 1.0]),
            mat3_from_rows([1.02, 0.02, 0.07, -0.02, 0.98, -0.06, 0.002, -0.001, 1.0]),
        ] {
            let p_hat = fit(&ssm, &target);
            let w = ssm.matrix(&p_hat).unwrap();
            let fw = ForwardWarp::new(SmKind::Esm, &ssm, &p_hat, &w, &b, &n_inv).unwrap();
            let m = n_inv * w * b;
            let run = |hessian, block: &mut [f32]| {
                let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
                let (lanes, imgs) = (layout.split(block), [frame.image().view()]);
                evaluate(
                    SmKind::Esm,
                    hessian,
                    lanes,
                    &layout,
                    &grid,
                    &imgs,
                    &grads,
                    &m,
                    &fw,
                    &chol,
                    &stats,
                    &am,
                    &[],
                    10,
                    false,
                    true,
                    &mut jac,
                    &mut hess,
                )
                .unwrap();
                (jac, hess)
            };
            let (jac_sum, h_sum) = run(HessianKind::SumOfSelf, &mut block);
            let l = layout.split(&mut block);
            let (j0, jt): (Vec<f64>, Vec<f64>) = (
                l.sd[..dof * np].iter().map(|&v| v as f64).collect(),
                l.sdt[..dof * np].iter().map(|&v| v as f64).collect(),
            );
            let valid: Vec<f64> = l.valid[..n].iter().map(|&v| v as f64).collect();
            let (jac_mean, h_mean) = run(HessianKind::MeanOfJacobians, &mut block);
            let mean = gram(&|j, k| valid[k] * 0.5 * (j0[j * np + k] + jt[j * np + k]));
            let diff = gram(&|j, k| valid[k] * 0.5 * (j0[j * np + k] - jt[j * np + k]));
            let scale = mean.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for e in 0..dof * dof {
                assert!((h_mean[e] - mean[e]).abs() < 1e-4 * scale, "mean h[{e}]: {} vs {}", h_mean[e], mean[e]);
                let damped = mean[e] + diff[e];
                assert!((0.5 * h_sum[e] - damped).abs() < 1e-4 * scale, "sum/2 h[{e}]: {} vs {damped}", 0.5 * h_sum[e]);
            }
            // Both pair their Hessian with ESM's Jacobian on the same scale (the sum with
            // the difference of Jacobians, the mean with half of it). The mean's Jacobian is
            // taken over the mean planes, rounded to f32 (ε = 6e-8): it agrees to rounding.
            let top = jac_sum[..dof].iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for j in 0..dof {
                assert!(
                    (jac_mean[j] - 0.5 * jac_sum[j]).abs() <= 1e-6 * top,
                    "jac[{j}]: {} vs {}",
                    jac_mean[j],
                    0.5 * jac_sum[j]
                );
            }
            damping.push(
                (0..dof).map(|j| diff[j * dof + j]).sum::<f64>() / (0..dof).map(|j| mean[j * dof + j]).sum::<f64>(),
            );
        }
        assert!(damping[1] > 4.0 * damping[0], "trace(damping)/trace(mean): {damping:?}");
    }

    /// SSD's Jacobian and current self Hessian straight from the pixels (`ssd_direct`: FALK,
    /// IALK, FCLK) are the planes' ones: the summed and initial self Hessians still build the
    /// planes, so `h_sum − h_init` is the planes' `JᵀJ` and their Jacobian is the planes' `Jᵀe`.
    /// ESM's mean of the Jacobians against the Gram matrix of `(J_0 + J_t)/2` from the planes
    /// of the summed run. Every SSM, at a state 1-2 px from alignment with the patch inside the
    /// image and with a third of it outside.
    #[test]
    fn direct_gauss_newton_sums_equal_the_planes() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(21, 18).unwrap();
        let grads = gradient_views(&frame);
        let am = Am::new(AmKind::Ssd);
        let (n, imgs) = (grid.len(), [frame.image().view()]);
        for kind in SsmKind::ALL {
            for (quad, shift) in
                [(Quad::from_rect(45.0, 40.0, 60.0, 50.0), 0.0), (Quad::from_rect(2.0, 40.0, 60.0, 50.0), -0.7)]
            {
                let Template { layout, mut block, chol, stats, b0, norm, ssm } =
                    template(&frame, &grid, &quad, kind, &am, None);
                let (np, dof) = (layout.n_pad, layout.dof);
                let (b, n_inv) = (norm * b0, norm.inverse());
                let target = mat3_from_rows([1.01, 0.02, 0.03 + shift, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
                let p_hat = fit(&ssm, &target);
                let w = ssm.matrix(&p_hat).unwrap();
                let m = n_inv * w * b;
                for sm in [SmKind::Falk, SmKind::Ialk, SmKind::Fclk, SmKind::Esm] {
                    let fw = ForwardWarp::new(sm, &ssm, &p_hat, &w, &b, &n_inv).unwrap();
                    let run = |hessian, block: &mut [f32]| {
                        let (mut jac, mut hess) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
                        let lanes = layout.split(block);
                        evaluate(
                            sm,
                            hessian,
                            lanes,
                            &layout,
                            &grid,
                            &imgs,
                            &grads,
                            &m,
                            &fw,
                            &chol,
                            &stats,
                            &am,
                            &[],
                            10,
                            false,
                            true,
                            &mut jac,
                            &mut hess,
                        )
                        .unwrap();
                        (jac, hess)
                    };
                    let (jac_sum, h_sum) = run(HessianKind::SumOfSelf, &mut block);
                    let l = layout.split(&mut block);
                    let valid: Vec<f64> = l.valid[..n].iter().map(|&v| v as f64).collect();
                    let (j0, jt): (Vec<f64>, Vec<f64>) = (
                        l.sd[..dof * np].iter().map(|&v| v as f64).collect(),
                        l.sdt[..dof * np].iter().map(|&v| v as f64).collect(),
                    );
                    let outside = valid.iter().filter(|&&v| v == 0.0).count();
                    assert_eq!(outside > n / 4, shift != 0.0, "{kind} {sm}: {outside} of {n} points outside");
                    let what = format!("{kind} {sm} shift {shift}");
                    let (want_jac, want_h): (Vec<f64>, Vec<f64>) = if sm == SmKind::Esm {
                        let mean = |j: usize, k: usize| valid[k] * 0.5 * (j0[j * np + k] + jt[j * np + k]);
                        let gram =
                            (0..dof * dof).map(|e| (0..n).map(|k| mean(e / dof, k) * mean(e % dof, k)).sum()).collect();
                        // The mean's Jacobian is half the difference of Jacobians (Eq. 4.10).
                        (jac_sum[..dof].iter().map(|v| 0.5 * v).collect(), gram)
                    } else {
                        let (_, h_init) = run(HessianKind::InitialSelf, &mut block);
                        (jac_sum[..dof].to_vec(), (0..dof * dof).map(|e| h_sum[e] - h_init[e]).collect())
                    };
                    let hessian =
                        if sm == SmKind::Esm { HessianKind::MeanOfJacobians } else { HessianKind::CurrentSelf };
                    let (jac, h) = run(hessian, &mut block);
                    let scale = want_h.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                    for e in 0..dof * dof {
                        assert!((h[e] - want_h[e]).abs() <= 1e-4 * scale, "{what} h[{e}]: {} vs {}", h[e], want_h[e]);
                    }
                    let top = want_jac.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                    for j in 0..dof {
                        assert!(
                            (jac[j] - want_jac[j]).abs() <= 1e-4 * top,
                            "{what} jac[{j}]: {} vs {}",
                            jac[j],
                            want_jac[j]
                        );
                    }
                }
            }
        }
    }

    /// Least-squares SSM parameters closest to the matrix `g` (by the corners).
    fn fit(ssm: &Ssm, g: &DMat3) -> Vec<f64> {
        let q = Quad(ssm.corners_ref().0.map(|c| crate::geometry::project(g, c)));
        ssm.params_from_corners(&q).unwrap()[..ssm.dof()].to_vec()
    }
}
