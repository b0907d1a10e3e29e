//! Per-pixel nonlinear gradients of appearance models that are sums over pixels.
//!
//! SPSS (thesis §5.2.5): `f_k = (2 a b + C1)/(a² + b² + C1)`; the gradient with respect to the
//! first argument is `∂f_k/∂a = 2 (b − a f_k)/(a² + b² + C1)`.
use crate::simd::{dispatch, Simd};

fn check(out: &[f32], a: &[f32], b: &[f32], mask: &[f32]) -> usize {
    let n = out.len();
    assert!(a.len() == n && b.len() == n && mask.len() == n, "pixelwise: slice lengths differ");
    n
}

/// `out[k] = mask[k] · ∂f_k/∂a_k` of SPSS, `∂f_k/∂a = 2 (b − a f_k)/den`,
/// `f_k = (2ab + c1)/den`, `den = a² + b² + c1` (scalar reference). Call it with
/// `(a, b) = (I_0, I_t)` for `∂f/∂I_0`. Returns the masked similarity `Σ_k mask_k f_k`.
///
/// # Panics
/// If the slices differ in length.
pub fn spss_grad_scalar(out: &mut [f32], a: &[f32], b: &[f32], c1: f32, mask: &[f32]) -> f64 {
    let n = check(out, a, b, mask);
    let mut f = 0.0f64;
    for k in 0..n {
        let (x, y) = (a[k], b[k]);
        let den = x * x + y * y + c1;
        let fk = (2.0 * x * y + c1) / den;
        out[k] = mask[k] * 2.0 * (y - x * fk) / den;
        f += (mask[k] * fk) as f64;
    }
    f
}

dispatch! {
    /// SPSS gradient (SIMD); same contract as [`spss_grad_scalar`].
    pub fn spss_grad / spss_grad_on(out: &mut [f32], a: &[f32], b: &[f32], c1: f32, mask: &[f32]) -> f64
        = spss_grad_body, spss_grad_scalar;
}

#[inline(always)]
fn spss_grad_body<S: Simd>(s: S, out: &mut [f32], a: &[f32], b: &[f32], c1: f32, mask: &[f32]) -> f64 {
    let n = check(out, a, b, mask);
    let body = n - n % S::LANES;
    let (c, two) = (s.splat(c1), s.splat(2.0));
    let mut acc = s.splat(0.0);
    for k in (0..body).step_by(S::LANES) {
        let (x, y, m) = (s.load(&a[k..]), s.load(&b[k..]), s.load(&mask[k..]));
        let den = s.mul_add(x, x, s.mul_add(y, y, c));
        let fk = s.mul_add(two * x, y, c) / den;
        let v = m * two * (y - x * fk) / den;
        s.store(&mut out[k..], v);
        acc = s.mul_add(m, fk, acc);
    }
    s.reduce_add(acc) as f64 + spss_grad_scalar(&mut out[body..], &a[body..], &b[body..], c1, &mask[body..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn spss_grad_matches_scalar_reference() {
        let mut rng = rng(70);
        for (isa, &n) in paths_and_lengths() {
            let a = uniform_vec(&mut rng, n, 0.0, 255.0);
            let b = uniform_vec(&mut rng, n, 0.0, 255.0);
            let m: Vec<f32> = (0..n).map(|k| (k % 3 != 1) as u8 as f32).collect();
            let (mut o1, mut o2) = (vec![9.0; n], vec![9.0; n]);
            let f1 = spss_grad_on(isa, &mut o1, &a, &b, 6.5025, &m);
            let f2 = spss_grad_scalar(&mut o2, &a, &b, 6.5025, &m);
            assert_close_reduction(f1, f2, n as f64, 1e-5, "spss f");
            // Values are O(1/255); compare relative to the gradient scale 2/den.
            for k in 0..n {
                let scale = 2.0 / (a[k] * a[k] + b[k] * b[k] + 6.5025) * (a[k].abs() + b[k].abs() + 1.0);
                assert!((o1[k] - o2[k]).abs() <= 1e-5 * scale, "spss_grad[{k}]: {} vs {}", o1[k], o2[k]);
            }
        }
    }
}
