//! The AVX2 + FMA path: 8 lanes in `__m256`, gathers with `vgatherdps`.
//!
//! [`V`] and [`Vi`] can only be made through an [`Avx2`] token, and the token only through
//! [`Avx2::new_unchecked`], which the dispatch trampolines call after checking the CPU. So an
//! operator on them only ever runs on a CPU with AVX2 and FMA.
use core::arch::x86_64::*;
use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Sub};

use super::Simd;

/// The AVX2 + FMA path's token.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline(always)]
    pub(crate) unsafe fn new_unchecked() -> Self {
        Avx2(())
    }
}

/// Eight `f32` lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct V(__m256);
/// A lane mask (all-ones lanes).
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Mask(__m256);
/// Eight `i32` lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct Vi(__m256i);

macro_rules! binop {
    ($t:ident, $tr:ident, $f:ident, $intr:ident) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                // SAFETY: a value of this type exists only on a CPU with AVX2 (module docs).
                $t(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binop!(V, Add, add, _mm256_add_ps);
binop!(V, Sub, sub, _mm256_sub_ps);
binop!(V, Mul, mul, _mm256_mul_ps);
binop!(V, Div, div, _mm256_div_ps);
binop!(Mask, BitAnd, bitand, _mm256_and_ps);
binop!(Mask, BitOr, bitor, _mm256_or_ps);

impl AddAssign for V {
    #[inline(always)]
    fn add_assign(&mut self, o: V) {
        *self = *self + o;
    }
}

impl Simd for Avx2 {
    const LANES: usize = 8;
    const ACCUMULATORS: usize = 8;
    type F = V;
    type M = Mask;
    type I = Vi;

    #[inline(always)]
    fn splat(self, v: f32) -> V {
        V(unsafe { _mm256_set1_ps(v) })
    }
    #[inline(always)]
    fn iota(self) -> V {
        V(unsafe { _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0) })
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> V {
        let s = &s[..8];
        // SAFETY: 8 values in bounds (sliced above), unaligned load.
        V(unsafe { _mm256_loadu_ps(s.as_ptr()) })
    }
    #[inline(always)]
    fn store(self, s: &mut [f32], v: V) {
        let s = &mut s[..8];
        // SAFETY: 8 values in bounds (sliced above), unaligned store.
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), v.0) }
    }
    #[inline(always)]
    unsafe fn load_ptr(self, p: *const f32) -> V {
        // SAFETY: 8 readable values (the caller's contract), unaligned load.
        V(unsafe { _mm256_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store_ptr(self, p: *mut f32, v: V) {
        // SAFETY: 8 writable values (the caller's contract), unaligned store.
        unsafe { _mm256_storeu_ps(p, v.0) }
    }
    #[inline(always)]
    fn mul_add(self, a: V, b: V, c: V) -> V {
        V(unsafe { _mm256_fmadd_ps(a.0, b.0, c.0) })
    }
    #[inline(always)]
    /// `vrcpps` is good to 12 bits, so one Newton step leaves a one-sided error of up to
    /// 1.4e-7 (the square of 3.7e-4): in the warps a systematic shrink of the points by that
    /// factor. Two steps, each `x + x (1 − a x)` with FMA, give about half an ulp (measured:
    /// ESM + NCC trackers' corners then agree with the scalar path's to 8e-6 px instead of
    /// 5e-5).
    fn recip(self, a: V) -> V {
        unsafe {
            let one = _mm256_set1_ps(1.0);
            let x = _mm256_rcp_ps(a.0);
            let x = _mm256_fmadd_ps(x, _mm256_fnmadd_ps(a.0, x, one), x);
            V(_mm256_fmadd_ps(x, _mm256_fnmadd_ps(a.0, x, one), x))
        }
    }
    #[inline(always)]
    fn abs(self, a: V) -> V {
        V(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), a.0) })
    }
    #[inline(always)]
    fn sqrt(self, a: V) -> V {
        V(unsafe { _mm256_sqrt_ps(a.0) })
    }
    #[inline(always)]
    fn lt(self, a: V, b: V) -> Mask {
        Mask(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(a.0, b.0) })
    }
    #[inline(always)]
    fn le(self, a: V, b: V) -> Mask {
        Mask(unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(a.0, b.0) })
    }
    #[inline(always)]
    fn select(self, m: Mask, t: V, f: V) -> V {
        V(unsafe { _mm256_blendv_ps(f.0, t.0, m.0) })
    }
    #[inline(always)]
    fn count(self, m: Mask) -> u32 {
        (unsafe { _mm256_movemask_ps(m.0) } as u32).count_ones()
    }
    /// `vshufps` picks lanes 0 and 2 of each 128-bit half of `a` and `b` (`a0 a2 b0 b2 | a4 a6
    /// b4 b6`), and `vpermpd` puts the 64-bit pairs in order.
    #[inline(always)]
    fn even_lanes(self, a: V, b: V) -> V {
        unsafe {
            let s = _mm256_shuffle_ps::<0b10_00_10_00>(a.0, b.0);
            V(_mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(s))))
        }
    }
    #[inline(always)]
    fn reduce_add(self, v: V) -> f32 {
        unsafe {
            let s = _mm_add_ps(_mm256_castps256_ps128(v.0), _mm256_extractf128_ps::<1>(v.0));
            let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
            _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<0b01>(s, s)))
        }
    }
    #[inline(always)]
    fn trunc(self, v: V) -> Vi {
        Vi(unsafe { _mm256_cvttps_epi32(v.0) })
    }
    #[inline(always)]
    fn to_float(self, i: Vi) -> V {
        V(unsafe { _mm256_cvtepi32_ps(i.0) })
    }
    #[inline(always)]
    fn splat_i(self, v: i32) -> Vi {
        Vi(unsafe { _mm256_set1_epi32(v) })
    }
    #[inline(always)]
    fn min_i(self, a: Vi, b: Vi) -> Vi {
        Vi(unsafe { _mm256_min_epi32(a.0, b.0) })
    }
    #[inline(always)]
    fn mul_add_i(self, a: Vi, b: Vi, c: Vi) -> Vi {
        Vi(unsafe { _mm256_add_epi32(_mm256_mullo_epi32(a.0, b.0), c.0) })
    }
    #[inline(always)]
    unsafe fn gather(self, base: *const f32, idx: Vi) -> V {
        // SAFETY: every lane's address is in bounds (the caller's contract).
        V(unsafe { _mm256_i32gather_ps::<4>(base, idx.0) })
    }

    /// Each pair is one 8-byte load, two pairs per 128-bit half, de-interleaved with one
    /// `vshufps` per output: no `vgatherdps` (slow on CPUs with the gather-data-sampling
    /// microcode mitigation).
    #[inline(always)]
    unsafe fn gather_pair(self, base: *const f32, idx: Vi) -> (V, V) {
        let mut ix = [0i32; 8];
        // SAFETY: `ix` holds 8 i32; every pair read starts at an index in bounds with its
        // successor (the caller's contract), and the loads are unaligned ones.
        unsafe {
            _mm256_storeu_si256(ix.as_mut_ptr().cast(), idx.0);
            let pair = |i: usize, j: usize| -> __m128 {
                let lo = _mm_load_sd(base.add(ix[i] as usize).cast::<f64>());
                _mm_castpd_ps(_mm_loadh_pd(lo, base.add(ix[j] as usize).cast::<f64>()))
            };
            // [a0 b0 a1 b1 | a4 b4 a5 b5] and [a2 b2 a3 b3 | a6 b6 a7 b7].
            let y0 = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(pair(0, 1)), pair(4, 5));
            let y1 = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(pair(2, 3)), pair(6, 7));
            (V(_mm256_shuffle_ps::<0b10_00_10_00>(y0, y1)), V(_mm256_shuffle_ps::<0b11_01_11_01>(y0, y1)))
        }
    }
}
