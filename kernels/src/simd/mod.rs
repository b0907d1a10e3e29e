//! The vector operations the kernel bodies are written in, once, generic over the path.
//!
//! A kernel body is an `#[inline(always)] fn body<S: Simd>(s: S, ...)`. The [`dispatch!`]
//! macro compiles it once per path inside a `#[target_feature]` trampoline and emits the
//! public `op_on(isa, ...)`, one `match` per call. The vector types of the x86 paths
//! ([`avx2`], [`avx512`]) can only be made through their zero-sized token, and a token only
//! exists once the CPU has been checked (or inside a trampoline compiled for its features),
//! which is what makes their safe operators sound (the argument `pulp` makes).
//!
//! Lane masks are the [`Simd::M`] type; reductions sum lanes in a fixed order per path, so a
//! path is deterministic, and paths agree to rounding.
use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Sub};

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;
pub(crate) mod baseline;

/// One SIMD path: vector types and the operations on them.
pub(crate) trait Simd: Copy {
    /// `f32` lanes per vector.
    const LANES: usize;
    /// Vector accumulators a kernel can keep in registers next to its loads: 4 on the baseline
    /// (an 8-lane vector takes two of its sixteen 128-bit registers), 8 on AVX2 (sixteen
    /// 256-bit registers), 16 on AVX-512 (thirty-two 512-bit registers).
    const ACCUMULATORS: usize;
    /// A vector of `f32`.
    type F: Copy
        + Add<Output = Self::F>
        + Sub<Output = Self::F>
        + Mul<Output = Self::F>
        + Div<Output = Self::F>
        + AddAssign;
    /// A lane mask.
    type M: Copy + BitAnd<Output = Self::M> + BitOr<Output = Self::M>;
    /// A vector of `i32`.
    type I: Copy;

    /// Every lane `v`.
    fn splat(self, v: f32) -> Self::F;
    /// `[0, 1, ..., LANES - 1]`.
    fn iota(self) -> Self::F;
    /// The first `LANES` values of `s` (panics if `s` is shorter).
    fn load(self, s: &[f32]) -> Self::F;
    /// Stores into the first `LANES` values of `s` (panics if `s` is shorter).
    fn store(self, s: &mut [f32], v: Self::F);
    /// `LANES` values from `p`: [`Simd::load`] without the bounds check, for kernels that check
    /// a whole region once.
    ///
    /// # Safety
    /// `p..p + LANES` must be readable.
    unsafe fn load_ptr(self, p: *const f32) -> Self::F;
    /// Stores `LANES` values at `p`.
    ///
    /// # Safety
    /// `p..p + LANES` must be writable.
    unsafe fn store_ptr(self, p: *mut f32, v: Self::F);
    /// `a * b + c`, fused where the path has FMA.
    fn mul_add(self, a: Self::F, b: Self::F, c: Self::F) -> Self::F;
    /// `1 / a` to about an ulp: the approximate reciprocal and Newton steps on AVX2 (two) and
    /// AVX-512 (one, from its 14-bit estimate; a division costs 16 cycles per 16 lanes there),
    /// an exact division on the baseline. `a = 0` or `±∞` may give NaN instead of `±∞` or `0`.
    fn recip(self, a: Self::F) -> Self::F;
    /// `|a|`.
    fn abs(self, a: Self::F) -> Self::F;
    /// Lane-wise square root.
    fn sqrt(self, a: Self::F) -> Self::F;
    /// `a < b` (false for NaN).
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a <= b` (false for NaN).
    fn le(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a > b` (false for NaN).
    fn gt(self, a: Self::F, b: Self::F) -> Self::M {
        self.lt(b, a)
    }
    /// `a >= b` (false for NaN).
    fn ge(self, a: Self::F, b: Self::F) -> Self::M {
        self.le(b, a)
    }
    /// `m ? t : f` lane by lane.
    fn select(self, m: Self::M, t: Self::F, f: Self::F) -> Self::F;
    /// The number of set lanes.
    fn count(self, m: Self::M) -> u32;
    /// The sum of the lanes.
    fn reduce_add(self, v: Self::F) -> f32;
    /// Truncation towards zero (lanes must be in `i32` range).
    fn trunc(self, v: Self::F) -> Self::I;
    /// `i32` lanes to `f32`.
    fn to_float(self, i: Self::I) -> Self::F;
    /// Every lane `v`.
    fn splat_i(self, v: i32) -> Self::I;
    /// Lane-wise minimum.
    fn min_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a * b + c` (wrapping).
    fn mul_add_i(self, a: Self::I, b: Self::I, c: Self::I) -> Self::I;
    /// `base[idx[l]]` per lane.
    ///
    /// # Safety
    /// Every `base + idx[l]` must be in bounds of one allocation.
    unsafe fn gather(self, base: *const f32, idx: Self::I) -> Self::F;
    /// `(base[idx[l]], base[idx[l] + 1])` per lane: the two horizontally adjacent taps.
    ///
    /// # Safety
    /// Every `base + idx[l] + 1` must be in bounds of one allocation.
    #[inline(always)]
    unsafe fn gather_pair(self, base: *const f32, idx: Self::I) -> (Self::F, Self::F) {
        unsafe { (self.gather(base, idx), self.gather(base.add(1), idx)) }
    }
    /// The even lanes of `a`, then those of `b` (lanes 0, 2, 4, … of the pair `a ‖ b`): one
    /// vector of every other value of two consecutive ones.
    #[inline(always)]
    fn even_lanes(self, a: Self::F, b: Self::F) -> Self::F {
        let (mut pair, mut even) = ([0.0f32; 32], [0.0f32; 16]);
        self.store(&mut pair[..Self::LANES], a);
        self.store(&mut pair[Self::LANES..2 * Self::LANES], b);
        even.iter_mut().zip(pair.iter().step_by(2)).for_each(|(e, p)| *e = *p);
        self.load(&even)
    }
}

/// Emits, for a kernel whose generic body is `$body` and scalar reference `$scalar`, the public
/// `$on(isa, args) -> ret` that runs the path `isa` and the `$name(args)` that runs
/// [`crate::isa::active`]. Each x86 path is a `#[target_feature]` trampoline around the body.
///
/// # Panics
/// `$on` panics if `isa` is not supported by this CPU.
///
/// With `avx512 runs avx2;` after the names, the `avx512` path runs the 8-lane body (compiled
/// with the AVX-512 features, so with 32 registers): for kernels whose rows are too short for
/// 16 lanes, measured slower at 16 (the window kernels).
macro_rules! dispatch {
    (
        $(#[$doc:meta])*
        pub fn $name:ident / $on:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)?
            = $body:ident, $scalar:ident;
    ) => {
        $crate::simd::dispatch! { @emit [$crate::simd::avx512::Avx512]
            $(#[$doc])* pub fn $name / $on ( $($arg : $ty),* ) $(-> $ret)? = $body, $scalar;
        }
    };
    (
        $(#[$doc:meta])*
        pub fn $name:ident / $on:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)?
            = $body:ident, $scalar:ident; avx512 runs avx2;
    ) => {
        $crate::simd::dispatch! { @emit [$crate::simd::avx2::Avx2]
            $(#[$doc])* pub fn $name / $on ( $($arg : $ty),* ) $(-> $ret)? = $body, $scalar;
        }
    };
    (
        @emit [$wide:path]
        $(#[$doc:meta])*
        pub fn $name:ident / $on:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)?
            = $body:ident, $scalar:ident;
    ) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            $on($crate::isa::active(), $($arg),*)
        }

        /// The same kernel on the path `isa` (tests, benchmarks).
        ///
        /// # Panics
        /// If this CPU does not support `isa`, and as the kernel does.
        #[allow(clippy::too_many_arguments)]
        pub fn $on(isa: $crate::isa::Isa, $($arg: $ty),*) $(-> $ret)? {
            use $crate::isa::Isa;
            match isa {
                Isa::Scalar => $scalar($($arg),*),
                Isa::Baseline => $body($crate::simd::baseline::Baseline, $($arg),*),
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 => {
                    #[target_feature(enable = "avx2,fma")]
                    #[allow(clippy::too_many_arguments)]
                    fn avx2($($arg: $ty),*) $(-> $ret)? {
                        // SAFETY: this function only runs on CPUs with AVX2 and FMA (checked below).
                        $body(unsafe { $crate::simd::avx2::Avx2::new_unchecked() }, $($arg),*)
                    }
                    assert!(isa.is_supported(), "{isa} is not supported by this CPU");
                    // SAFETY: the CPU supports AVX2 and FMA (asserted).
                    unsafe { avx2($($arg),*) }
                }
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 => {
                    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx2,fma")]
                    #[allow(clippy::too_many_arguments)]
                    fn avx512($($arg: $ty),*) $(-> $ret)? {
                        // SAFETY: this function only runs on CPUs with AVX-512, AVX2 and FMA (checked below),
                        // which is what either token (`Avx512`, or `Avx2` for the 8-lane kernels) needs.
                        $body(unsafe { <$wide>::new_unchecked() }, $($arg),*)
                    }
                    assert!(isa.is_supported(), "{isa} is not supported by this CPU");
                    // SAFETY: the CPU supports AVX-512 F, BW, VL, DQ, AVX2 and FMA (asserted).
                    unsafe { avx512($($arg),*) }
                }
                #[cfg(not(target_arch = "x86_64"))]
                Isa::Avx2 | Isa::Avx512 => panic!("{isa} is not supported by this CPU"),
            }
        }
    };
}
pub(crate) use dispatch;
