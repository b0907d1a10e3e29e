//! The baseline path: `wide::f32x8`, which is two SSE2 halves on x86-64 and `wide`'s portable
//! code (NEON, simd128 or arrays) elsewhere. No FMA, no gather.
use wide::{f32x8, i32x8};

use super::Simd;

/// The baseline path's token (always available).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Baseline;

impl Simd for Baseline {
    const LANES: usize = 8;
    const ACCUMULATORS: usize = 4;
    type F = f32x8;
    type M = f32x8;
    type I = i32x8;

    #[inline(always)]
    fn splat(self, v: f32) -> f32x8 {
        f32x8::splat(v)
    }
    #[inline(always)]
    fn iota(self) -> f32x8 {
        f32x8::from([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> f32x8 {
        f32x8::from(&s[..8])
    }
    #[inline(always)]
    fn store(self, s: &mut [f32], v: f32x8) {
        s[..8].copy_from_slice(v.as_array());
    }
    #[inline(always)]
    unsafe fn load_ptr(self, p: *const f32) -> f32x8 {
        // SAFETY: 8 readable values (the caller's contract); `[f32; 8]` has no alignment beyond f32's.
        f32x8::from(unsafe { p.cast::<[f32; 8]>().read_unaligned() })
    }
    #[inline(always)]
    unsafe fn store_ptr(self, p: *mut f32, v: f32x8) {
        // SAFETY: 8 writable values (the caller's contract).
        unsafe { p.cast::<[f32; 8]>().write_unaligned(*v.as_array()) }
    }
    #[inline(always)]
    fn mul_add(self, a: f32x8, b: f32x8, c: f32x8) -> f32x8 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn recip(self, a: f32x8) -> f32x8 {
        f32x8::ONE / a
    }
    #[inline(always)]
    fn abs(self, a: f32x8) -> f32x8 {
        a.abs()
    }
    #[inline(always)]
    fn sqrt(self, a: f32x8) -> f32x8 {
        a.sqrt()
    }
    #[inline(always)]
    fn lt(self, a: f32x8, b: f32x8) -> f32x8 {
        a.simd_lt(b)
    }
    #[inline(always)]
    fn le(self, a: f32x8, b: f32x8) -> f32x8 {
        a.simd_le(b)
    }
    #[inline(always)]
    fn select(self, m: f32x8, t: f32x8, f: f32x8) -> f32x8 {
        m.select(t, f)
    }
    #[inline(always)]
    fn count(self, m: f32x8) -> u32 {
        m.to_bitmask().count_ones()
    }
    #[inline(always)]
    fn reduce_add(self, v: f32x8) -> f32 {
        v.reduce_add()
    }
    #[inline(always)]
    fn trunc(self, v: f32x8) -> i32x8 {
        v.fast_trunc_int()
    }
    #[inline(always)]
    fn to_float(self, i: i32x8) -> f32x8 {
        f32x8::from_i32x8(i)
    }
    #[inline(always)]
    fn splat_i(self, v: i32) -> i32x8 {
        i32x8::splat(v)
    }
    #[inline(always)]
    fn min_i(self, a: i32x8, b: i32x8) -> i32x8 {
        a.min(b)
    }
    #[inline(always)]
    fn mul_add_i(self, a: i32x8, b: i32x8, c: i32x8) -> i32x8 {
        a * b + c
    }
    #[inline(always)]
    unsafe fn gather(self, base: *const f32, idx: i32x8) -> f32x8 {
        let idx = idx.to_array();
        // SAFETY: every index is in bounds (the caller's contract).
        f32x8::from(core::array::from_fn::<f32, 8, _>(|l| unsafe { *base.add(idx[l] as usize) }))
    }

    /// Each pair is one 8-byte load (`movsd`/`movhpd`), de-interleaved with `shufps` (measured
    /// 5.25 µs for 2504 samples against 6.4 µs with four scalar loads per sample).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn gather_pair(self, base: *const f32, idx: i32x8) -> (f32x8, f32x8) {
        use core::arch::x86_64::{__m128, _mm_castpd_ps, _mm_load_sd, _mm_loadh_pd, _mm_shuffle_ps, _mm_storeu_ps};
        let idx = idx.to_array().map(|i| i as usize);
        // SAFETY: SSE2 is part of x86-64; every pair read starts at an index in bounds with its
        // successor (the caller's contract), and the loads are unaligned ones.
        unsafe {
            // [v(i), v(i+1), v(j), v(j+1)].
            let pairs = |i: usize, j: usize| -> __m128 {
                let lo = _mm_load_sd(base.add(i).cast::<f64>());
                _mm_castpd_ps(_mm_loadh_pd(lo, base.add(j).cast::<f64>()))
            };
            let q: [__m128; 4] = core::array::from_fn(|h| pairs(idx[2 * h], idx[2 * h + 1]));
            let (mut left, mut right) = ([0.0f32; 8], [0.0f32; 8]);
            for h in 0..2 {
                let (x, y) = (q[2 * h], q[2 * h + 1]);
                _mm_storeu_ps(left.as_mut_ptr().add(4 * h), _mm_shuffle_ps::<0b10_00_10_00>(x, y));
                _mm_storeu_ps(right.as_mut_ptr().add(4 * h), _mm_shuffle_ps::<0b11_01_11_01>(x, y));
            }
            (f32x8::from(left), f32x8::from(right))
        }
    }
}
