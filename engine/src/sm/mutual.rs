//! MI in the batch (thesis §5.2.2, spec §6): the search methods' pixel gradient and self
//! Hessians from `kernels::mutual`, with one scratch per thread (allocated for the largest
//! patch and bin count seen, then reused without allocation).
use std::cell::RefCell;

use regtrack_kernels::mutual::MiScratch;

use super::failure::Failure;
use crate::am::Am;

thread_local! {
    static SCRATCH: RefCell<MiScratch> = RefCell::new(MiScratch::default());
}

/// `∂f/∂x` of `f = MI(x, u)` into `out` over the pixels `valid` keeps; returns `f`. MI is
/// symmetric, so `x` is the patch differentiated: `I_0` for ICLK, `I_t` for the forward
/// methods.
pub(crate) fn gradient(am: &Am, out: &mut [f32], x: &[f32], u: &[f32], valid: &[f32]) -> Result<f64, Failure> {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let f = s.histogram(x, u, valid, am.params.bins, am.params.preseed).ok_or(Failure::Flat)?;
        s.gradient(out);
        Ok(f)
    })
}

/// `−H_self`: minus the Hessian of `MI(x(p), x)` at `x` along the pixel Jacobian `planes`
/// (`dof` planes of `valid.len()` values), over the pixels `valid` keeps, into `h`.
pub(crate) fn neg_self_hessian(am: &Am, h: &mut [f64], planes: &[f32], x: &[f32], valid: &[f32], dof: usize) {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        if s.histogram(x, x, valid, am.params.bins, am.params.preseed).is_none() {
            // (Bins and pre-seed are validated with the configuration; NaN here fails the
            // Cholesky factorisation or the step's finiteness check.)
            h[..dof * dof].fill(f64::NAN);
            return;
        }
        s.hessian(planes, valid.len(), dof, h);
        h[..dof * dof].iter_mut().for_each(|v| *v = -*v);
    })
}
