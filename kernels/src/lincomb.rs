//! Masked affine combination of two pixel vectors, `out = m ⊙ (a·x + b·y + c)`: the pixel
//! gradients `∂f/∂I` of the L2 and correlation appearance models (thesis §5.1, §5.2.1) are all
//! of this form once the patch statistics are known (SSD: `a = 1, b = −1, c = 0`).
use wide::f32x8;

use crate::LANES;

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

/// `out = mask ⊙ (a x + b y + c)` (SIMD); same contract as [`lincomb_scalar`].
#[allow(clippy::too_many_arguments)]
pub fn lincomb(out: &mut [f32], a: f32, x: &[f32], b: f32, y: &[f32], c: f32, mask: &[f32]) {
    if crate::FORCE_SCALAR {
        return lincomb_scalar(out, a, x, b, y, c, mask);
    }
    let n = check(out, x, y, mask);
    let body = n - n % LANES;
    let (av, bv, cv) = (f32x8::splat(a), f32x8::splat(b), f32x8::splat(c));
    for k in (0..body).step_by(LANES) {
        let v = f32x8::from(&mask[k..k + LANES])
            * (av * f32x8::from(&x[k..k + LANES]) + bv * f32x8::from(&y[k..k + LANES]) + cv);
        out[k..k + LANES].copy_from_slice(v.as_array());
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

/// `y += a x` (SIMD); same contract as [`axpy_scalar`].
pub fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    if crate::FORCE_SCALAR {
        return axpy_scalar(y, a, x);
    }
    assert_eq!(x.len(), y.len(), "axpy: slice lengths differ");
    let n = y.len();
    let body = n - n % LANES;
    let av = f32x8::splat(a);
    for k in (0..body).step_by(LANES) {
        let v = f32x8::from(&y[k..k + LANES]) + av * f32x8::from(&x[k..k + LANES]);
        y[k..k + LANES].copy_from_slice(v.as_array());
    }
    axpy_scalar(&mut y[body..], a, &x[body..]);
}

/// `x[k] *= scale * y[k]`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn mul_in_place_scalar(x: &mut [f32], y: &[f32], scale: f32) {
    assert_eq!(x.len(), y.len(), "mul_in_place: slice lengths differ");
    x.iter_mut().zip(y).for_each(|(a, b)| *a *= scale * b);
}

/// `x ⊙= scale · y` (SIMD); same contract as [`mul_in_place_scalar`].
pub fn mul_in_place(x: &mut [f32], y: &[f32], scale: f32) {
    if crate::FORCE_SCALAR {
        return mul_in_place_scalar(x, y, scale);
    }
    assert_eq!(x.len(), y.len(), "mul_in_place: slice lengths differ");
    let n = x.len();
    let body = n - n % LANES;
    let s = f32x8::splat(scale);
    for k in (0..body).step_by(LANES) {
        let v = f32x8::from(&x[k..k + LANES]) * (s * f32x8::from(&y[k..k + LANES]));
        x[k..k + LANES].copy_from_slice(v.as_array());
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
        for &n in TEST_LENGTHS {
            let x = uniform_vec(&mut rng, n, -100.0, 100.0);
            let y = uniform_vec(&mut rng, n, -100.0, 100.0);
            let (mut a, mut b) = (y.clone(), y.clone());
            axpy(&mut a, 0.37, &x);
            axpy_scalar(&mut b, 0.37, &x);
            assert_close_slices(&a, &b, 1e-6, "axpy");
        }
    }

    #[test]
    fn mul_in_place_matches_scalar_reference() {
        let mut rng = rng(61);
        for &n in TEST_LENGTHS {
            let x = uniform_vec(&mut rng, n, -100.0, 100.0);
            let y = uniform_vec(&mut rng, n, -3.0, 3.0);
            let (mut a, mut b) = (x.clone(), x.clone());
            mul_in_place(&mut a, &y, -0.7);
            mul_in_place_scalar(&mut b, &y, -0.7);
            assert_close_slices(&a, &b, 1e-6, "mul_in_place");
        }
    }

    #[test]
    fn lincomb_matches_scalar_reference() {
        let mut rng = rng(60);
        for &n in TEST_LENGTHS {
            let x = uniform_vec(&mut rng, n, 0.0, 255.0);
            let y = uniform_vec(&mut rng, n, 0.0, 255.0);
            let m: Vec<f32> = (0..n).map(|k| (k % 5 != 2) as u8 as f32).collect();
            let (a, b, c) =
                (uniform(&mut rng, -2.0, 2.0), uniform(&mut rng, -2.0, 2.0), uniform(&mut rng, -50.0, 50.0));
            let (mut o1, mut o2) = (vec![9.0; n], vec![9.0; n]);
            lincomb(&mut o1, a, &x, b, &y, c, &m);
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
