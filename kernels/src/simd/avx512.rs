//! The AVX-512 path: 16 lanes in `__m512`, `__mmask16` lane masks, 16-lane gathers.
//!
//! [`V`], [`Mask`] and [`Vi`] can only be made through an [`Avx512`] token, and the token
//! only through [`Avx512::new_unchecked`], which the dispatch trampolines call after checking
//! the CPU. So every `unsafe` intrinsic call below runs on a CPU with AVX-512 F, BW, VL, DQ.
use core::arch::x86_64::*;
use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Sub};

use super::Simd;

/// The AVX-512 path's token.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512(());

impl Avx512 {
    /// # Safety
    /// The CPU must support AVX-512 F, BW, VL and DQ, AVX2 and FMA.
    #[inline(always)]
    pub(crate) unsafe fn new_unchecked() -> Self {
        Avx512(())
    }
}

/// Sixteen `f32` lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct V(__m512);
/// A lane mask.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Mask(__mmask16);
/// Sixteen `i32` lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Vi(__m512i);

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binop!(Add, add, _mm512_add_ps);
binop!(Sub, sub, _mm512_sub_ps);
binop!(Mul, mul, _mm512_mul_ps);
binop!(Div, div, _mm512_div_ps);

impl BitAnd for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitand(self, o: Mask) -> Mask {
        Mask(self.0 & o.0)
    }
}
impl BitOr for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitor(self, o: Mask) -> Mask {
        Mask(self.0 | o.0)
    }
}
impl AddAssign for V {
    #[inline(always)]
    fn add_assign(&mut self, o: V) {
        *self = *self + o;
    }
}

impl Simd for Avx512 {
    const LANES: usize = 16;
    const ACCUMULATORS: usize = 16;
    type F = V;
    type M = Mask;
    type I = Vi;

    #[inline(always)]
    fn splat(self, v: f32) -> V {
        V(unsafe { _mm512_set1_ps(v) })
    }
    #[inline(always)]
    fn iota(self) -> V {
        V(unsafe {
            _mm512_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0)
        })
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> V {
        let s = &s[..16];
        // SAFETY: 16 values in bounds (sliced above), unaligned load.
        V(unsafe { _mm512_loadu_ps(s.as_ptr()) })
    }
    #[inline(always)]
    fn store(self, s: &mut [f32], v: V) {
        let s = &mut s[..16];
        // SAFETY: 16 values in bounds (sliced above), unaligned store.
        unsafe { _mm512_storeu_ps(s.as_mut_ptr(), v.0) }
    }
    #[inline(always)]
    unsafe fn load_ptr(self, p: *const f32) -> V {
        // SAFETY: 16 readable values (the caller's contract), unaligned load.
        V(unsafe { _mm512_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store_ptr(self, p: *mut f32, v: V) {
        // SAFETY: 16 writable values (the caller's contract), unaligned store.
        unsafe { _mm512_storeu_ps(p, v.0) }
    }
    #[inline(always)]
    fn mul_add(self, a: V, b: V, c: V) -> V {
        V(unsafe { _mm512_fmadd_ps(a.0, b.0, c.0) })
    }
    #[inline(always)]
    fn recip(self, a: V) -> V {
        unsafe {
            let x = _mm512_rcp14_ps(a.0);
            V(_mm512_mul_ps(x, _mm512_fnmadd_ps(a.0, x, _mm512_set1_ps(2.0))))
        }
    }
    #[inline(always)]
    fn abs(self, a: V) -> V {
        V(unsafe { _mm512_abs_ps(a.0) })
    }
    #[inline(always)]
    fn sqrt(self, a: V) -> V {
        V(unsafe { _mm512_sqrt_ps(a.0) })
    }
    #[inline(always)]
    fn lt(self, a: V, b: V) -> Mask {
        Mask(unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a.0, b.0) })
    }
    #[inline(always)]
    fn le(self, a: V, b: V) -> Mask {
        Mask(unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a.0, b.0) })
    }
    #[inline(always)]
    fn select(self, m: Mask, t: V, f: V) -> V {
        V(unsafe { _mm512_mask_blend_ps(m.0, f.0, t.0) })
    }
    #[inline(always)]
    fn count(self, m: Mask) -> u32 {
        m.0.count_ones()
    }
    #[inline(always)]
    fn reduce_add(self, v: V) -> f32 {
        unsafe {
            let h = _mm256_add_ps(_mm512_castps512_ps256(v.0), _mm512_extractf32x8_ps::<1>(v.0));
            let s = _mm_add_ps(_mm256_castps256_ps128(h), _mm256_extractf128_ps::<1>(h));
            let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
            _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<0b01>(s, s)))
        }
    }
    #[inline(always)]
    fn trunc(self, v: V) -> Vi {
        Vi(unsafe { _mm512_cvttps_epi32(v.0) })
    }
    #[inline(always)]
    fn to_float(self, i: Vi) -> V {
        V(unsafe { _mm512_cvtepi32_ps(i.0) })
    }
    #[inline(always)]
    fn splat_i(self, v: i32) -> Vi {
        Vi(unsafe { _mm512_set1_epi32(v) })
    }
    #[inline(always)]
    fn min_i(self, a: Vi, b: Vi) -> Vi {
        Vi(unsafe { _mm512_min_epi32(a.0, b.0) })
    }
    #[inline(always)]
    fn mul_add_i(self, a: Vi, b: Vi, c: Vi) -> Vi {
        Vi(unsafe { _mm512_add_epi32(_mm512_mullo_epi32(a.0, b.0), c.0) })
    }
    #[inline(always)]
    unsafe fn gather(self, base: *const f32, idx: Vi) -> V {
        // SAFETY: every lane's address is in bounds (the caller's contract).
        V(unsafe { _mm512_i32gather_ps::<4>(idx.0, base) })
    }

    /// Each pair is one 8-byte load, two pairs per 128-bit quarter, de-interleaved with one
    /// `vshufps` per output: no `vgatherdps` (slow on CPUs with the gather-data-sampling
    /// microcode mitigation).
    #[inline(always)]
    unsafe fn gather_pair(self, base: *const f32, idx: Vi) -> (V, V) {
        let mut ix = [0i32; 16];
        // SAFETY: `ix` holds 16 i32; every pair read starts at an index in bounds with its
        // successor (the caller's contract), and the loads are unaligned ones.
        unsafe {
            _mm512_storeu_si512(ix.as_mut_ptr().cast(), idx.0);
            let pair = |i: usize, j: usize| -> __m128 {
                let lo = _mm_load_sd(base.add(ix[i] as usize).cast::<f64>());
                _mm_castpd_ps(_mm_loadh_pd(lo, base.add(ix[j] as usize).cast::<f64>()))
            };
            let quad = |a: __m128, b: __m128, c: __m128, d: __m128| -> __m512 {
                let lo = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(a), b);
                let hi = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(c), d);
                _mm512_insertf32x8::<1>(_mm512_castps256_ps512(lo), hi)
            };
            // Quarter q of z0 holds lanes 4q, 4q+1, of z1 lanes 4q+2, 4q+3 (value, successor).
            let z0 = quad(pair(0, 1), pair(4, 5), pair(8, 9), pair(12, 13));
            let z1 = quad(pair(2, 3), pair(6, 7), pair(10, 11), pair(14, 15));
            (V(_mm512_shuffle_ps::<0b10_00_10_00>(z0, z1)), V(_mm512_shuffle_ps::<0b11_01_11_01>(z0, z1)))
        }
    }
}
