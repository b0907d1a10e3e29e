//! Seeded random inputs and tolerance checks shared by the kernel tests.
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

pub type Rng = rand_xoshiro::Xoshiro256PlusPlus;

/// Lengths that exercise empty input, a pure tail, exact lane multiples and body + tail.
pub const TEST_LENGTHS: &[usize] = &[0, 1, 7, 8, 9, 15, 16, 17, 31, 33, 63, 64, 65, 1023, 2500];

pub fn rng(seed: u64) -> Rng {
    Rng::seed_from_u64(0x5eed_0000_0000_0000 ^ seed)
}

pub fn uniform(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    let u = (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
    lo + (hi - lo) * u
}

pub fn uniform_vec(rng: &mut Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| uniform(rng, lo, hi)).collect()
}

/// A random 3×3 matrix near the identity (row-major): entries perturbed by up to ±0.3, the
/// projective row's first two by up to ±`perspective`.
pub fn near_identity(rng: &mut Rng, perspective: f32) -> [f32; 9] {
    let mut m = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    for (i, v) in m.iter_mut().enumerate() {
        let s = if (6..8).contains(&i) { perspective } else { 0.3 };
        *v += uniform(rng, -s, s);
    }
    m
}

/// Asserts `|a - b| <= tol * max(1, |b|)` element-wise.
pub fn assert_close_slices(a: &[f32], b: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    for (k, (&x, &y)) in a.iter().zip(b).enumerate() {
        let err = (x - y).abs();
        assert!(
            err <= tol * y.abs().max(1.0) || (x.is_nan() && y.is_nan()),
            "{what}[{k}] of {}: simd {x} vs scalar {y} (error {err})",
            a.len()
        );
    }
}

/// Asserts a reduction agrees to `tol` relative to the sum of absolute terms.
pub fn assert_close_reduction(a: f64, b: f64, abs_terms: f64, tol: f64, what: &str) {
    let err = (a - b).abs();
    assert!(
        err <= tol * abs_terms.max(f64::MIN_POSITIVE),
        "{what}: simd {a} vs scalar {b} (error {err}, scale {abs_terms})"
    );
}

pub use crate::isa::Isa;

/// Every SIMD path this CPU supports (not the scalar reference itself).
pub fn simd_paths() -> Vec<Isa> {
    Isa::supported().into_iter().filter(|&i| i != Isa::Scalar).collect()
}

/// Every supported SIMD path crossed with [`TEST_LENGTHS`].
pub fn paths_and_lengths() -> Vec<(Isa, &'static usize)> {
    simd_paths().into_iter().flat_map(|i| TEST_LENGTHS.iter().map(move |n| (i, n))).collect()
}
