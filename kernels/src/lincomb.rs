//! Masked affine combination of two pixel vectors, `out = m ⊙ (a·x + b·y + c)`: the pixel
//! gradients `∂f/∂I` of the L2 and correlation appearance models (thesis §5.1, §5.2.1) are all
//! of this form once the patch statistics are known (SSD: `a = 1, b = −1, c = 0`).
use crate::simd::{dispatch, Simd};

fn check(out: &[f32], x: &[f32], y: &[f32], mask: &[f32]) -> usize {
    let n = out.len();
    assert!(x.len() == n && y.len() == n && mask.len() == n, "lincomb: slice lengths differ");
    n
}

/// `out[k] = mask[k] * (a x[k] + b y[k] + c)`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
#[allow(clippy::too_many_arguments)]
pub fn lincomb_scalar(out: &mut [f32], a: f32, x: &[f32], b: f32, y: &[f32], c: f32, mask: &[f32]) {
    let n = check(out, x, y, mask);
    for k in 0..n {
        out[k] = mask[k] * (a * x[k] + b * y[k] + c);
    }
}

dispatch! {
    /// `out = mask ⊙ (a x + b y + c)` (SIMD); same contract as [`lincomb_scalar`].
    pub fn lincomb / lincomb_on(out: &mut [f32], a: f32, x: &[f32], b: f32, y: &[f32], c: f32, mask: &[f32])
        = lincomb_body, lincomb_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lincomb_body<S: Simd>(s: S, out: &mut [f32], a: f32, x: &[f32], b: f32, y: &[f32], c: f32, mask: &[f32]) {
    let n = check(out, x, y, mask);
    let body = n - n % S::LANES;
    let (av, bv, cv) = (s.splat(a), s.splat(b), s.splat(c));
    for k in (0..body).step_by(S::LANES) {
        let v = s.mul_add(av, s.load(&x[k..]), s.mul_add(bv, s.load(&y[k..]), cv));
        s.store(&mut out[k..], s.load(&mask[k..]) * v);
    }
    lincomb_scalar(&mut out[body..], a, &x[body..], b, &y[body..], c, &mask[body..]);
}

/// `y[k] += a * x[k]`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn axpy_scalar(y: &mut [f32], a: f32, x: &[f32]) {
    assert_eq!(x.len(), y.len(), "axpy: slice lengths differ");
    y.iter_mut().zip(x).for_each(|(b, v)| *b += a * v);
}

dispatch! {
    /// `y += a x` (SIMD); same contract as [`axpy_scalar`].
    pub fn axpy / axpy_on(y: &mut [f32], a: f32, x: &[f32]) = axpy_body, axpy_scalar;
}

#[inline(always)]
fn axpy_body<S: Simd>(s: S, y: &mut [f32], a: f32, x: &[f32]) {
    assert_eq!(x.len(), y.len(), "axpy: slice lengths differ");
    let n = y.len();
    let body = n - n % S::LANES;
    let av = s.splat(a);
    for k in (0..body).step_by(S::LANES) {
        let v = s.mul_add(av, s.load(&x[k..]), s.load(&y[k..]));
        s.store(&mut y[k..], v);
    }
    axpy_scalar(&mut y[body..], a, &x[body..]);
}

/// `y[k] = a * x[k] + b * y[k]`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn axpby_scalar(y: &mut [f32], a: f32, x: &[f32], b: f32) {
    assert_eq!(x.len(), y.len(), "axpby: slice lengths differ");
    y.iter_mut().zip(x).for_each(|(v, u)| *v = a * u + b * *v);
}

dispatch! {
    /// `y = a x + b y` (SIMD), in one pass (ESM's mean Jacobian, `(J_t + J_0)/2`); same contract
    /// as [`axpby_scalar`].
    pub fn axpby / axpby_on(y: &mut [f32], a: f32, x: &[f32], b: f32) = axpby_body, axpby_scalar;
}

#[inline(always)]
fn axpby_body<S: Simd>(s: S, y: &mut [f32], a: f32, x: &[f32], b: f32) {
    assert_eq!(x.len(), y.len(), "axpby: slice lengths differ");
    let n = y.len();
    let body = n - n % S::LANES;
    let (av, bv) = (s.splat(a), s.splat(b));
    for k in (0..body).step_by(S::LANES) {
        let v = s.mul_add(av, s.load(&x[k..]), bv * s.load(&y[k..]));
        s.store(&mut y[k..], v);
    }
    axpby_scalar(&mut y[body..], a, &x[body..], b);
}

/// `x[k] *= scale * y[k]`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn mul_in_place_scalar(x: &mut [f32], y: &[f32], scale: f32) {
    assert_eq!(x.len(), y.len(), "mul_in_place: slice lengths differ");
    x.iter_mut().zip(y).for_each(|(a, b)| *a *= scale * b);
}

dispatch! {
    /// `x ⊙= scale · y` (SIMD); same contract as [`mul_in_place_scalar`].
    pub fn mul_in_place / mul_in_place_on(x: &mut [f32], y: &[f32], scale: f32) = mul_in_place_body, mul_in_place_scalar;
}

#[inline(always)]
fn mul_in_place_body<S: Simd>(s: S, x: &mut [f32], y: &[f32], scale: f32) {
    assert_eq!(x.len(), y.len(), "mul_in_place: slice lengths differ");
    let n = x.len();
    let body = n - n % S::LANES;
    let sv = s.splat(scale);
    for k in (0..body).step_by(S::LANES) {
        let v = s.load(&x[k..]) * (sv * s.load(&y[k..]));
        s.store(&mut x[k..], v);
    }
    mul_in_place_scalar(&mut x[body..], &y[body..], scale);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn axpy_matches_scalar_reference() {
        let mut rng = rng(62);
        for (isa, &n) in paths_and_lengths() {
            let x = uniform_vec(&mut rng, n, -100.0, 100.0);
            let y = uniform_vec(&mut rng, n, -100.0, 100.0);
            let (mut a, mut b) = (y.clone(), y.clone());
            axpy_on(isa, &mut a, 0.37, &x);
            axpy_scalar(&mut b, 0.37, &x);
            // Relative to the terms: the sum can cancel (and FMA rounds once, the reference twice).
            for k in 0..n {
                let scale = (0.37 * x[k]).abs() + y[k].abs() + 1.0;
                assert!((a[k] - b[k]).abs() <= 1e-6 * scale, "axpy ({isa})[{k}]: {} vs {}", a[k], b[k]);
            }
        }
    }

    #[test]
    fn axpby_matches_scalar_reference() {
        let mut rng = rng(63);
        for (isa, &n) in paths_and_lengths() {
            let x = uniform_vec(&mut rng, n, -100.0, 100.0);
            let y = uniform_vec(&mut rng, n, -100.0, 100.0);
            let (mut a, mut b) = (y.clone(), y.clone());
            axpby_on(isa, &mut a, 0.5, &x, -0.75);
            axpby_scalar(&mut b, 0.5, &x, -0.75);
            for k in 0..n {
                let scale = (0.5 * x[k]).abs() + (0.75 * y[k]).abs() + 1.0;
                assert!((a[k] - b[k]).abs() <= 1e-6 * scale, "axpby ({isa})[{k}]: {} vs {}", a[k], b[k]);
            }
        }
    }

    #[test]
    fn mul_in_place_matches_scalar_reference() {
        let mut rng = rng(61);
        for (isa, &n) in paths_and_lengths() {
            let x = uniform_vec(&mut rng, n, -100.0, 100.0);
            let y = uniform_vec(&mut rng, n, -3.0, 3.0);
            let (mut a, mut b) = (x.clone(), x.clone());
            mul_in_place_on(isa, &mut a, &y, -0.7);
            mul_in_place_scalar(&mut b, &y, -0.7);
            assert_close_slices(&a, &b, 1e-6, "mul_in_place");
        }
    }

    #[test]
    fn lincomb_matches_scalar_reference() {
        let mut rng = rng(60);
        for (isa, &n) in paths_and_lengths() {
            let x = uniform_vec(&mut rng, n, 0.0, 255.0);
            let y = uniform_vec(&mut rng, n, 0.0, 255.0);
            let m: Vec<f32> = (0..n).map(|k| (k % 5 != 2) as u8 as f32).collect();
            let (a, b, c) =
                (uniform(&mut rng, -2.0, 2.0), uniform(&mut rng, -2.0, 2.0), uniform(&mut rng, -50.0, 50.0));
            let (mut o1, mut o2) = (vec![9.0; n], vec![9.0; n]);
            lincomb_on(isa, &mut o1, a, &x, b, &y, c, &m);
            lincomb_scalar(&mut o2, a, &x, b, &y, c, &m);
            // Cancellation between a·x and b·y: compare relative to the size of the terms.
            for k in 0..n {
                let scale = (a * x[k]).abs() + (b * y[k]).abs() + c.abs() + 1.0;
                assert!((o1[k] - o2[k]).abs() <= 1e-5 * scale, "lincomb[{k}]: {} vs {}", o1[k], o2[k]);
            }
            for k in (2..n).step_by(5) {
                assert_eq!(o1[k], 0.0);
            }
        }
    }
}
