//! MI, CCRE, KLD and LKLD in the batch (thesis §5.2.2-5.2.3, spec §6-7, §15): the search
//! methods' pixel gradients and self Hessians from `kernels::mutual` (LKLD's from
//! `kernels::local_kld`, on the model's grid), with one scratch per thread (allocated for the
//! largest patch and bin count seen, then reused without allocation).
//!
//! MI is symmetric: the patch differentiated goes first. CCRE and KLD are not: their histogram
//! is always the current patch's (CCRE's cumulative) against the template's, and the
//! template's gradient is the kernel's `template_gradient`. Its self Hessians are exact along the side differentiated:
//! the template's for ICLK (and ESM's template term), the current patch's for the forward
//! methods (MTF takes the current side's for both).
use std::cell::RefCell;

use regtrack_kernels::local_kld::{LocalScratch, Side};
use regtrack_kernels::mutual::{JointScratch, Model};

use super::failure::Failure;
use super::gradient::Role;
use crate::am::{Am, AmKind};

thread_local! {
    static SCRATCH: RefCell<JointScratch> = RefCell::new(JointScratch::default());
    static LOCAL: RefCell<LocalScratch> = RefCell::new(LocalScratch::default());
}

/// LKLD's windows of the patch `x` against `u` (`kernels::local_kld`); `None` where the
/// configuration would have refused the model (validated with it).
fn local_histogram(s: &mut LocalScratch, am: &Am, x: &[f32], u: &[f32], valid: &[f32]) -> Option<f64> {
    let p = &am.params;
    s.histogram(x, u, valid, p.grid, p.regions, p.bins, p.preseed)
}

fn side(role: Role) -> Side {
    match role {
        Role::Current => Side::Current,
        Role::Template => Side::Template,
    }
}

fn model(am: &Am) -> Model {
    match am.kind {
        AmKind::Ccre => Model::Ccre,
        AmKind::Kld => Model::Kld,
        _ => Model::Mi,
    }
}

/// `∂f/∂I` of `f(I_0, I_t)` with respect to the patch of `role` into `out`, over the pixels
/// `valid` keeps; returns `f`.
pub(crate) fn gradient(
    am: &Am,
    role: Role,
    out: &mut [f32],
    it: &[f32],
    i0: &[f32],
    valid: &[f32],
) -> Result<f64, Failure> {
    if am.kind == AmKind::Lkld {
        return LOCAL.with(|s| {
            let mut s = s.borrow_mut();
            let f = local_histogram(&mut s, am, it, i0, valid).ok_or(Failure::Flat)?;
            s.gradient(side(role), out);
            Ok(f)
        });
    }
    let (bins, seed, m) = (am.params.bins, am.params.preseed, model(am));
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        match (m, role) {
            (Model::Mi, Role::Template) => {
                let f = s.histogram(m, i0, it, valid, bins, seed).ok_or(Failure::Flat)?;
                s.gradient(out);
                Ok(f)
            }
            (_, Role::Current) => {
                let f = s.histogram(m, it, i0, valid, bins, seed).ok_or(Failure::Flat)?;
                s.gradient(out);
                Ok(f)
            }
            (Model::Ccre | Model::Kld, Role::Template) => {
                let f = s.histogram(m, it, i0, valid, bins, seed).ok_or(Failure::Flat)?;
                s.template_gradient(out);
                Ok(f)
            }
        }
    })
}

/// `−H_self`: minus the self Hessian of the patch `x` with the pixel Jacobian `planes` (`dof`
/// planes of `valid.len()` values), over the pixels `valid` keeps, into `h`: MI's (symmetric),
/// or CCRE's along the side of `role` at `I_t = I_0 = x` (the template's for ICLK and ESM's
/// template term, the current one's for the forward methods).
pub(crate) fn neg_self_hessian(
    am: &Am,
    role: Role,
    h: &mut [f64],
    planes: &[f32],
    x: &[f32],
    valid: &[f32],
    dof: usize,
) {
    if am.kind == AmKind::Lkld {
        LOCAL.with(|s| {
            let mut s = s.borrow_mut();
            if local_histogram(&mut s, am, x, x, valid).is_none() {
                h[..dof * dof].fill(f64::NAN);
                return;
            }
            s.hessian(side(role), planes, valid.len(), dof, h);
            h[..dof * dof].iter_mut().for_each(|v| *v = -*v);
        });
        return;
    }
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let m = model(am);
        if s.histogram(m, x, x, valid, am.params.bins, am.params.preseed).is_none() {
            // (Bins and pre-seed are validated with the configuration; NaN here fails the
            // Cholesky factorisation or the step's finiteness check.)
            h[..dof * dof].fill(f64::NAN);
            return;
        }
        if m != Model::Mi && role == Role::Template {
            s.template_hessian(planes, valid.len(), dof, h);
        } else {
            s.hessian(planes, valid.len(), dof, h);
        }
        h[..dof * dof].iter_mut().for_each(|v| *v = -*v);
    })
}
