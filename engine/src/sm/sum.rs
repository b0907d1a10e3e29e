//! A sum of two models (SumOfAMs, `am::sum`) in the batch: each term's pixel gradient and
//! self Hessian through the single models' paths (`sm::gradient`, `sm::iclk`, `sm::mutual`),
//! brought to the reference's units and added, `∂f/∂I = ∂f_1/∂I + ∂f_2/∂I` and
//! `H = H_1 + H_2`.
//!
//! The single models may run up to a positive factor, which cancels in a Gauss-Newton step but
//! not in a sum: ZNCC runs as NCC, and `f_ZNCC = W (NCC − 1)` over the `W` valid pixels, so its
//! derivatives are scaled by `W` here; SSD reports `f / W`. The terms (`AmKind::SUMMABLE`)
//! need no lane of their own: the second term's gradient goes into a thread-local lane
//! (allocated for the largest patch seen, then reused).
use std::cell::RefCell;

use regtrack_kernels::{lincomb::axpy, stats::patch_stats};

use super::failure::Failure;
use super::gradient::{pixel_gradient, reference_f, PairStats, Role};
use super::iclk::{neg_self_hessian as term_neg_self_hessian, TemplateStats};
use crate::am::{Am, AmKind};
use crate::geometry::MAX_PARAMS;

thread_local! {
    static TERM: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// The factor from a term's batch derivatives to the reference's, over `w` valid pixels.
fn scale(am: &Am, w: f64) -> f64 {
    if am.kind == AmKind::Zncc {
        w
    } else {
        1.0
    }
}

/// The terms of the sum `am` (validated with the configuration).
fn terms(am: &Am) -> [Am; 2] {
    let [a, b] = am.terms.expect("a sum has its terms (TrackerConfig::validate)");
    [a.am(), b.am()]
}

/// `∂f/∂x` of the sum `am` into `out` (`sm::gradient::pixel_gradient`'s arguments), and
/// `f / W` when `want_f` (else 0).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gradient(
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
    let w = patch_stats(valid, valid).weight;
    // One term's ∂f/∂x in the reference's units into `o`; its f in those units.
    let term = |t: &Am, o: &mut [f32], scratch: &mut [f32]| -> Result<f64, Failure> {
        let f = pixel_gradient(t, role, o, scratch, x, y, valid, inv_c0, want_f, stats)?;
        let k = scale(t, w);
        if k != 1.0 {
            o.iter_mut().for_each(|v| *v *= k as f32);
        }
        Ok(reference_f(t.kind, f, w))
    };
    let [a, b] = terms(am);
    let fa = term(&a, out, scratch)?;
    let fb = TERM.with(|lane| -> Result<f64, Failure> {
        let mut lane = lane.borrow_mut();
        if lane.len() < out.len() {
            lane.resize(out.len(), 0.0);
        }
        let second = &mut lane[..out.len()];
        let f = term(&b, second, scratch)?;
        axpy(out, 1.0, second);
        Ok(f)
    })?;
    Ok(if want_f { (fa + fb) / w } else { 0.0 })
}

/// `−H_self` of the sum `am` into `h` (`sm::iclk::neg_self_hessian`'s arguments): the terms'
/// added.
#[allow(clippy::too_many_arguments)]
pub(crate) fn neg_self_hessian(
    h: &mut [f64],
    am: &Am,
    role: Role,
    sd: &[f32],
    x: &[f32],
    valid: &[f32],
    weights: &[f32],
    scratch: &mut [f32],
    dof: usize,
    t: &TemplateStats,
) {
    let w = patch_stats(valid, valid).weight;
    let h = &mut h[..dof * dof];
    h.fill(0.0);
    let mut term = [0.0f64; MAX_PARAMS * MAX_PARAMS];
    for a in terms(am) {
        let ht = &mut term[..dof * dof];
        term_neg_self_hessian(ht, &a, role, sd, x, valid, weights, scratch, dof, t);
        let k = scale(&a, w);
        h.iter_mut().zip(ht.iter()).for_each(|(o, v)| *o += k * v);
    }
}
