//! `∂f/∂I` of the pixel-wise appearance models with respect to either argument, through the
//! batched kernels (thesis §5.1-5.2; spec `appearance-models.md` §1-§9), for the search methods
//! that differentiate with respect to the current patch (FALK, IALK, FCLK: Eq. 4.4-4.8) and
//! for ESM's difference of Jacobians (Eq. 4.10).
//!
//! `x` is the patch the derivative is taken with respect to, `y` the other one. SSD, NCC,
//! ZNCC, SSIM and SPSS are symmetric, so one formula serves both roles; RIU is not, and is told
//! which role `x` plays. All outputs are masked by `valid`.
use regtrack_kernels::{
    lincomb::{lincomb, mul_in_place},
    pixelwise::spss_grad,
    reduce::dot,
    stats::{patch_stats, PatchStats},
};

use super::failure::Failure;
use crate::am::{Am, AmKind};

/// Which argument of `f(I_0, I_t)` the derivative is taken with respect to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Role {
    /// `∂f/∂I_0`.
    Template,
    /// `∂f/∂I_t`.
    Current,
}

/// The statistics of both patches over the valid pixels, for the models whose derivative uses
/// them (NCC, ZNCC, SSIM): computed once per evaluation and shared by both roles and the self
/// Hessian.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairStats {
    /// Of the current patch `I_t`.
    pub current: PatchStats,
    /// Of the template `I_0`.
    pub template: PatchStats,
}

impl PairStats {
    /// The statistics `am` needs, `None` for the models that use none.
    pub(crate) fn of(am: &Am, it: &[f32], i0: &[f32], valid: &[f32]) -> Option<Self> {
        am.any_part(|k| matches!(k, AmKind::Ncc | AmKind::Zncc | AmKind::Ssim))
            .then(|| Self { current: patch_stats(it, valid), template: patch_stats(i0, valid) })
    }

    /// `(stats of x, stats of y)` for the derivative with respect to the patch of `role`.
    fn for_role(&self, role: Role) -> (PatchStats, PatchStats) {
        match role {
            Role::Current => (self.current, self.template),
            Role::Template => (self.template, self.current),
        }
    }
}

/// `f` in the units of the reference model (`am::Am::similarity`) from the value
/// [`pixel_gradient`] returns for `kind` over `w` valid pixels: SSD and SPSS report `f / W`,
/// ZNCC its correlation coefficient (`f = W (NCC − 1)`), the others `f` itself.
pub(crate) fn reference_f(kind: AmKind, f: f64, w: f64) -> f64 {
    match kind {
        AmKind::Ssd | AmKind::Spss => f * w,
        AmKind::Zncc => w * (f - 1.0),
        _ => f,
    }
}

/// Writes `∂f/∂x` into `out` and returns `f / W` (the similarity per valid pixel, `W` the
/// valid count) when `want_f`, else 0. `scratch` is a free lane; `inv_c0` holds
/// `1/(I_0 + C)` (RIU only; any lane otherwise); `stats` are [`PairStats::of`] the two
/// patches (computed here when `None`). A sum of models adds its terms' (`sm::sum`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn pixel_gradient(
    am: &Am,
    role: Role,
    out: &mut [f32],
    scratch: &mut [f32],
    x: &[f32],
    y: &[f32],
    valid: &[f32],
    inv_c0: &[f32],
    want_f: bool,
    stats: Option<&PairStats>,
) -> Result<f64, Failure> {
    let pair = || stats.map_or_else(|| (patch_stats(x, valid), patch_stats(y, valid)), |st| st.for_role(role));
    match am.kind {
        AmKind::Ssd => {
            // f = −½‖x − y‖², ∂f/∂x = y − x.
            lincomb(out, -1.0, x, 1.0, y, 0.0, valid);
            Ok(if want_f { -0.5 * dot(out, out) / patch_stats(valid, valid).weight } else { 0.0 })
        }
        AmKind::Ncc | AmKind::Zncc => {
            let (sx, sy) = pair();
            let (bx, by) = ((sx.variance * sx.weight).sqrt(), (sy.variance * sy.weight).sqrt());
            if !(bx > 1e-6 * (1.0 + sx.mean.abs()) && by > 1e-6 * (1.0 + sy.mean.abs())) {
                return Err(Failure::Flat);
            }
            // ȳ into scratch; f = x̄·ȳ / (|x̄| |ȳ|); ∂f/∂x = ȳ/(|x̄||ȳ|) − f x̄/|x̄|².
            lincomb(scratch, 0.0, x, 1.0, y, -sy.mean as f32, valid);
            let f = (dot(scratch, x) - sx.mean * dot(scratch, valid)) / (bx * by);
            let (ka, kb) = (1.0 / (bx * by), -f / (bx * bx));
            lincomb(out, ka as f32, scratch, kb as f32, x, (-kb * sx.mean) as f32, valid);
            Ok(f)
        }
        AmKind::Ssim => {
            let (sx, sy) = pair();
            let w = sx.weight;
            lincomb(scratch, 0.0, x, 1.0, y, -sy.mean as f32, valid);
            let cov = (dot(scratch, x) - sx.mean * dot(scratch, valid)) / (w - 1.0);
            let (mx, my) = (sx.mean, sy.mean);
            let (vx, vy) = (sx.variance * w / (w - 1.0), sy.variance * w / (w - 1.0));
            let (c1, c2) = (am.params.c1, am.params.c2);
            let (a, b) = (2.0 * mx * my + c1, 2.0 * cov + c2);
            let (c, d) = (mx * mx + my * my + c1, vx + vy + c2);
            let (f, k) = (a * b / (c * d), 2.0 / (c * d));
            // ∂f/∂x = k [ (μ_y b − f μ_x d)/W + (a ȳ − f c x̄)/(W−1) ].
            let k1 = k * (my * b - f * mx * d) / w + k * f * c * mx / (w - 1.0);
            lincomb(out, (k * a / (w - 1.0)) as f32, scratch, (-k * f * c / (w - 1.0)) as f32, x, k1 as f32, valid);
            Ok(f)
        }
        AmKind::Spss => {
            let f = spss_grad(out, x, y, am.params.c1 as f32, valid);
            Ok(f / patch_stats(valid, valid).weight)
        }
        AmKind::Riu => {
            // R = (I_t + C)/(I_0 + C); f = −Var(R)/mean(R); g_R = ∂f/∂R.
            let it = if role == Role::Current { x } else { y };
            lincomb(scratch, 1.0, it, 0.0, it, am.params.riu_c as f32, inv_c0);
            mul_in_place(scratch, valid, 1.0);
            let st = patch_stats(scratch, valid);
            let (w, m) = (st.weight, st.mean);
            if m.is_nan() || m <= 0.0 {
                return Err(Failure::Flat);
            }
            let f = -st.variance / m;
            lincomb(out, (-2.0 / (w * m)) as f32, scratch, 0.0, scratch, ((2.0 * m - f) / (w * m)) as f32, valid);
            // ∂f/∂I_t = g_R/(I_0 + C); ∂f/∂I_0 = −g_R R/(I_0 + C).
            if role == Role::Template {
                mul_in_place(out, scratch, -1.0);
            }
            mul_in_place(out, inv_c0, 1.0);
            Ok(f)
        }
        AmKind::Mi | AmKind::Ccre | AmKind::Kld | AmKind::Lkld => {
            let (it, i0) = if role == Role::Current { (x, y) } else { (y, x) };
            super::mutual::gradient(am, role, out, it, i0, valid)
        }
        AmKind::Sum => super::sum::gradient(am, role, out, scratch, x, y, valid, inv_c0, want_f, stats),
        AmKind::Ngf | AmKind::Sad | AmKind::Scv | AmKind::Rscv | AmKind::Lscv => {
            unreachable!("rejected when the batch is built, or run as SSD (sm::conditional)")
        }
    }
}
