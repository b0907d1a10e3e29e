//! Reductions: dot products and the Gauss-Newton normal equations `Jᵀr`, `JᵀWJ`
//! (thesis §4.1, Eq. 4.2, 4.11).
//!
//! The steepest-descent images `sd` (`∂I/∂p`, N×S) are stored plane by plane:
//! `sd[j*n + k]` is `∂I_k/∂p_j`. The scalar references accumulate in `f64` and are the
//! specification; the SIMD versions accumulate in `f32x8` registers (`dot`: four, 32 partial
//! sums; `jtr`: one per plane) and return `f64`.
use wide::f32x8;

use crate::{Accum, LANES};

const BLOCK: usize = 4 * LANES;

/// `Σ_k a[k] b[k]`, scalar reference (accumulated in `f64`).
///
/// # Panics
/// If the slices differ in length.
pub fn dot_scalar(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: slice lengths differ");
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

/// `Σ_k a[k] b[k]` (SIMD); same contract as [`dot_scalar`].
pub fn dot(a: &[f32], b: &[f32]) -> f64 {
    if crate::FORCE_SCALAR {
        return dot_scalar(a, b);
    }
    assert_eq!(a.len(), b.len(), "dot: slice lengths differ");
    let n = a.len();
    let blocks = n - n % BLOCK;
    let mut acc = [f32x8::ZERO; 4];
    for k in (0..blocks).step_by(BLOCK) {
        for (i, acc) in acc.iter_mut().enumerate() {
            let o = k + i * LANES;
            *acc = f32x8::from(&a[o..o + LANES]).mul_add(f32x8::from(&b[o..o + LANES]), *acc);
        }
    }
    let body = n - n % LANES;
    for k in (blocks..body).step_by(LANES) {
        acc[0] = f32x8::from(&a[k..k + LANES]).mul_add(f32x8::from(&b[k..k + LANES]), acc[0]);
    }
    let simd = ((acc[0] + acc[1]) + (acc[2] + acc[3])).reduce_add() as f64;
    simd + dot_scalar(&a[body..], &b[body..])
}

/// `Σ_k a[k] b[k] w[k]`, scalar reference (accumulated in `f64`).
///
/// # Panics
/// If the slices differ in length.
pub fn dot_weighted_scalar(a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    assert!(a.len() == b.len() && a.len() == w.len(), "dot_weighted: slice lengths differ");
    (0..a.len()).map(|k| a[k] as f64 * b[k] as f64 * w[k] as f64).sum()
}

/// `Σ_k a[k] b[k] w[k]` (SIMD); same contract as [`dot_weighted_scalar`].
pub fn dot_weighted(a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    if crate::FORCE_SCALAR {
        return dot_weighted_scalar(a, b, w);
    }
    assert!(a.len() == b.len() && a.len() == w.len(), "dot_weighted: slice lengths differ");
    let n = a.len();
    let blocks = n - n % BLOCK;
    let mut acc = [f32x8::ZERO; 4];
    let load3 =
        |o: usize| f32x8::from(&a[o..o + LANES]) * f32x8::from(&b[o..o + LANES]) * f32x8::from(&w[o..o + LANES]);
    for k in (0..blocks).step_by(BLOCK) {
        for (i, acc) in acc.iter_mut().enumerate() {
            *acc += load3(k + i * LANES);
        }
    }
    let body = n - n % LANES;
    for k in (blocks..body).step_by(LANES) {
        acc[0] += load3(k);
    }
    let simd = ((acc[0] + acc[1]) + (acc[2] + acc[3])).reduce_add() as f64;
    simd + dot_weighted_scalar(&a[body..], &b[body..], &w[body..])
}

fn check_jtr(out: &[f64], sd: &[f32], r: &[f32]) -> (usize, usize) {
    let (s, n) = (out.len(), r.len());
    assert_eq!(sd.len(), s * n, "jtr: sd must hold out.len() planes of r.len() values");
    (s, n)
}

/// `out[j] (+)= Σ_k sd[j*n + k] r[k]` for `j < out.len()`, `n = r.len()`: the Jacobian-
/// transpose-residual product `Jᵀr`, scalar reference.
///
/// # Panics
/// If `sd.len() != out.len() * r.len()`.
pub fn jtr_scalar(out: &mut [f64], sd: &[f32], r: &[f32], acc: Accum) {
    let (_, n) = check_jtr(out, sd, r);
    for (j, o) in out.iter_mut().enumerate() {
        let v = dot_scalar(&sd[j * n..(j + 1) * n], r);
        *o = if acc == Accum::Add { *o + v } else { v };
    }
}

/// `Jᵀr` (SIMD); same contract as [`jtr_scalar`].
///
/// The planes are taken [`JTR_GROUP`] at a time with one accumulator each, so that each load
/// of `r` serves that many products.
pub fn jtr(out: &mut [f64], sd: &[f32], r: &[f32], acc: Accum) {
    if crate::FORCE_SCALAR {
        return jtr_scalar(out, sd, r, acc);
    }
    let (s, n) = check_jtr(out, sd, r);
    let mut j = 0;
    while j < s {
        let g = (s - j).min(JTR_GROUP);
        let sums = match g {
            8 => jtr_planes::<8>(sd, n, j, r),
            7 => jtr_planes::<7>(sd, n, j, r),
            6 => jtr_planes::<6>(sd, n, j, r),
            5 => jtr_planes::<5>(sd, n, j, r),
            4 => jtr_planes::<4>(sd, n, j, r),
            3 => jtr_planes::<3>(sd, n, j, r),
            2 => jtr_planes::<2>(sd, n, j, r),
            _ => jtr_planes::<1>(sd, n, j, r),
        };
        for (o, v) in out[j..j + g].iter_mut().zip(sums) {
            *o = if acc == Accum::Add { *o + v } else { v };
        }
        j += g;
    }
}

/// Planes per pass of [`jtr`]: eight with AVX (sixteen 256-bit registers hold the eight
/// accumulators), four with SSE2 (an `f32x8` takes two of its sixteen 128-bit registers).
/// Measured at 2504 pixels and eight planes: x86-64-v3 0.77 µs (0.81 with four planes, 1.32
/// plane by plane), SSE2 1.14 µs (1.18 with eight planes, 1.56 plane by plane).
pub const JTR_GROUP: usize = if cfg!(target_feature = "avx") { 8 } else { 4 };

/// `Σ_k sd[(j0 + g) n + k] r[k]` for the `G` planes from `j0` (the body of [`jtr`]).
#[inline(always)]
fn jtr_planes<const G: usize>(sd: &[f32], n: usize, j0: usize, r: &[f32]) -> [f64; 8] {
    let body = n - n % LANES;
    let planes: [&[f32]; G] = core::array::from_fn(|g| &sd[(j0 + g) * n..(j0 + g + 1) * n]);
    let mut acc = [f32x8::ZERO; G];
    for k in (0..body).step_by(LANES) {
        let rv = f32x8::from(&r[k..k + LANES]);
        for (a, p) in acc.iter_mut().zip(&planes) {
            *a = f32x8::from(&p[k..k + LANES]).mul_add(rv, *a);
        }
    }
    let mut out = [0.0f64; 8];
    for g in 0..G {
        out[g] = acc[g].reduce_add() as f64 + dot_scalar(&planes[g][body..], &r[body..]);
    }
    out
}

fn check_jtj(out: &[f64], dof: usize, sd: &[f32], w: &[f32]) -> usize {
    let n = w.len();
    assert_eq!(out.len(), dof * dof, "jtj: out must be dof x dof");
    assert_eq!(sd.len(), dof * n, "jtj: sd must hold dof planes of w.len() values");
    n
}

/// `out[a*dof + b] (+)= Σ_k w[k] sd[a*n + k] sd[b*n + k]`: the weighted Gauss-Newton Hessian
/// `JᵀWJ` (row-major, symmetric), scalar reference.
///
/// # Panics
/// If `out.len() != dof²` or `sd.len() != dof * w.len()`.
pub fn jtj_scalar(out: &mut [f64], dof: usize, sd: &[f32], w: &[f32], acc: Accum) {
    let n = check_jtj(out, dof, sd, w);
    jtj_with(out, dof, acc, |a, b| dot_weighted_scalar(&sd[a * n..(a + 1) * n], &sd[b * n..(b + 1) * n], w));
}

/// `JᵀWJ` (SIMD); same contract as [`jtj_scalar`].
pub fn jtj(out: &mut [f64], dof: usize, sd: &[f32], w: &[f32], acc: Accum) {
    let n = check_jtj(out, dof, sd, w);
    jtj_with(out, dof, acc, |a, b| dot_weighted(&sd[a * n..(a + 1) * n], &sd[b * n..(b + 1) * n], w));
}

fn jtj_with(out: &mut [f64], dof: usize, acc: Accum, entry: impl Fn(usize, usize) -> f64) {
    for a in 0..dof {
        for b in a..dof {
            let v = entry(a, b);
            for (i, j) in [(a, b), (b, a)] {
                let o = &mut out[i * dof + j];
                *o = if acc == Accum::Add { *o + v } else { v };
                if a == b {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn dot_matches_scalar_reference_over_magnitudes() {
        let mut rng = rng(20);
        for &n in TEST_LENGTHS {
            for scale in [1e-30f32, 1e-3, 1.0, 1e3, 1e15] {
                let a: Vec<f32> = uniform_vec(&mut rng, n, -1.0, 1.0).iter().map(|v| v * scale).collect();
                let b = uniform_vec(&mut rng, n, -255.0, 255.0);
                let w = uniform_vec(&mut rng, n, 0.0, 1.0);
                let abs: f64 = a.iter().zip(&b).map(|(&x, &y)| (x as f64 * y as f64).abs()).sum();
                assert_close_reduction(dot(&a, &b), dot_scalar(&a, &b), abs, 1e-5, "dot");
                let absw: f64 = (0..n).map(|k| (a[k] as f64 * b[k] as f64 * w[k] as f64).abs()).sum();
                assert_close_reduction(
                    dot_weighted(&a, &b, &w),
                    dot_weighted_scalar(&a, &b, &w),
                    absw,
                    1e-5,
                    "dot_weighted",
                );
            }
        }
    }

    #[test]
    fn jtr_and_jtj_match_scalar_reference() {
        let mut rng = rng(21);
        for dof in 2..=8 {
            for &n in TEST_LENGTHS {
                let sd = uniform_vec(&mut rng, dof * n, -500.0, 500.0);
                let r = uniform_vec(&mut rng, n, -50.0, 50.0);
                let w: Vec<f32> = (0..n).map(|k| if k % 11 == 3 { 0.0 } else { 1.0 }).collect();
                let (mut a, mut b) = (vec![1.0; dof], vec![1.0; dof]);
                jtr(&mut a, &sd, &r, Accum::Add);
                jtr_scalar(&mut b, &sd, &r, Accum::Add);
                for j in 0..dof {
                    let abs: f64 = (0..n).map(|k| (sd[j * n + k] as f64 * r[k] as f64).abs()).sum::<f64>() + 1.0;
                    assert_close_reduction(a[j], b[j], abs, 1e-5, "jtr");
                }
                let (mut ha, mut hb) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
                jtj(&mut ha, dof, &sd, &w, Accum::Replace);
                jtj_scalar(&mut hb, dof, &sd, &w, Accum::Replace);
                for i in 0..dof {
                    for j in 0..dof {
                        let abs: f64 = (0..n).map(|k| (sd[i * n + k] as f64 * sd[j * n + k] as f64).abs()).sum();
                        assert_close_reduction(ha[i * dof + j], hb[i * dof + j], abs, 1e-5, "jtj");
                        assert_eq!(ha[i * dof + j], ha[j * dof + i], "jtj not symmetric");
                    }
                }
            }
        }
    }

    #[test]
    fn accum_replace_and_add() {
        let sd = [1.0, 2.0, 3.0, 4.0];
        let r = [10.0, 1.0];
        let mut out = [100.0, 100.0];
        jtr_scalar(&mut out, &sd, &r, Accum::Replace);
        assert_eq!(out, [12.0, 34.0]);
        jtr(&mut out, &sd, &r, Accum::Add);
        assert_eq!(out, [24.0, 68.0]);
        let mut h = [0.0; 4];
        jtj_scalar(&mut h, 2, &sd, &[1.0, 0.5], Accum::Replace);
        assert_eq!(h, [1.0 + 2.0, 3.0 + 4.0, 3.0 + 4.0, 9.0 + 8.0]);
    }
}
